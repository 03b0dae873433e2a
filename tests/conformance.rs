//! Conformance with the authors' code on the shipped reference scene (`tests/data/refscene`,
//! its README describes every array): with the
//! reference settings, every unweighted term at the initial parameters matches the reference's
//! float64 value within 1e-4 relative, and its gradient with respect to the 6D rotations and the
//! translations within 1e-3 relative.

use bundle::npy::Npz;
use optim::rotation6d;
use optim::{IndexSettings, Objective, ObjectiveSettings, Poses, Problem};
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/refscene")
        .join(name)
}

fn reference_problem() -> (Problem, Poses) {
    let exact = IndexSettings::exact();
    optim::refscene::load(&data(""), exact).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn every_term_matches_the_reference_in_value_and_gradient() {
    let (problem, poses) = reference_problem();
    let values: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("reference_values.json")).unwrap())
            .unwrap();
    let arrays = Npz::read(&data("reference_arrays.npz")).unwrap();
    let objective = Objective::standard(ObjectiveSettings::reference());
    let t = problem.frame_count;
    let r6: Vec<[f64; 6]> = poses[0]
        .iter()
        .map(|p| rotation6d::from_matrix(p.rotation))
        .collect();
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (term, _) in &objective.terms {
        let name = term.name();
        let want = values["float64"]["initial"]["terms"][name]["unweighted"]
            .as_f64()
            .unwrap_or_else(|| panic!("no reference value for {name}"));
        let (value, grad) = objective.evaluate_term(name, &problem, &poses).unwrap();
        // Our tangent gradient, carried to the reference's 6D parameters.
        let g6: Vec<f64> = (0..t)
            .flat_map(|f| rotation6d::tangent_to_6d_gradient(r6[f], grad.rotation[0][f]))
            .collect();
        let gt: Vec<f64> = grad.translation[0]
            .iter()
            .flat_map(|v| v.to_array())
            .collect();
        let (_, w6) = arrays
            .f64(
                &format!("f64_grad_{name}_rotations_6d"),
                &[Some(t), Some(6)],
            )
            .unwrap();
        let (_, wt) = arrays
            .f64(
                &format!("f64_grad_{name}_translations"),
                &[Some(t), Some(3)],
            )
            .unwrap();
        let diff = |a: &[f64], b: &[f64]| {
            let d: f64 = a
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt();
            let n: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
            if n == 0.0 { d } else { d / n }
        };
        let (e6, et) = (diff(&g6, &w6), diff(&gt, &wt));
        let ev = if want == 0.0 {
            value.abs()
        } else {
            rel(value, want)
        };
        report.push(format!("{name:18} value {value:.9e} (ref {want:.9e}, rel {ev:.1e}); grad rel err 6D {e6:.1e}, translation {et:.1e}"));
        if ev > 1e-4 || e6 > 1e-3 || et > 1e-3 {
            failures.push(name);
        }
    }
    println!("{}", report.join("\n"));
    assert!(
        failures.is_empty(),
        "terms off the reference: {failures:?}\n{}",
        report.join("\n")
    );
}

#[test]
fn the_weighted_total_matches_the_reference_at_step_zero() {
    let (problem, poses) = reference_problem();
    let values: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("reference_values.json")).unwrap())
            .unwrap();
    let objective = Objective::standard(ObjectiveSettings::reference());
    let mut grad = optim::PoseGradient::zeros_like(&poses);
    let eval = objective.evaluate(&problem, &poses, 0, 600, &mut grad);
    let want: f64 = objective
        .terms
        .iter()
        .map(|(t, _)| {
            values["float64"]["initial"]["terms"][t.name()]["weighted"]
                .as_f64()
                .unwrap()
        })
        .sum();
    assert!(rel(eval.total, want) < 1e-4, "{} vs {want}", eval.total);
}
