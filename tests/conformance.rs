//! Conformance with the authors' code on the shipped reference scene (`tests/data/refscene`,
//! copied from `shared/conformance/refscene`; its README describes every array): with the
//! reference settings, every unweighted term at the initial parameters matches the reference's
//! float64 value within 1e-4 relative, and its gradient with respect to the 6D rotations and the
//! translations within 1e-3 relative.

use bundle::npy::Npz;
use geom::{DistanceGrid, PinholeCamera};
use glam::{DMat3, DVec2, DVec3};
use optim::rotation6d;
use optim::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Objective,
    ObjectiveSettings, Pose, Poses, Problem, Similarity,
};
use pag::BodyPart;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/refscene")
        .join(name)
}

fn vec3s(v: &[f64]) -> Vec<DVec3> {
    v.chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

fn vec2s(v: &[f64]) -> Vec<DVec2> {
    v.chunks_exact(2).map(|c| DVec2::new(c[0], c[1])).collect()
}

/// Builds the problem from the scene's arrays, exactly as the reference sees it.
fn reference_problem() -> (Problem, Poses) {
    let z = Npz::read(&data("scene.npz")).unwrap();
    let t = z.i64("num_frames", &[]).unwrap().1[0] as usize;
    let (_, pcd) = z.f64("object_pcd_canonical", &[None, Some(3)]).unwrap();
    let (_, labels) = z.i64("object_pcd_part_label", &[None]).unwrap();
    let parts = vec![
        "body".to_string(),
        "handle".to_string(),
        "wheels".to_string(),
    ];
    let point_part: Vec<i32> = labels
        .iter()
        .map(|&l| if l == 3 { -1 } else { l as i32 })
        .collect();
    let (shape, sdf) = z.f64("object_sdf_grid", &[None, None, None]).unwrap();
    let (_, lo) = z.f64("object_sdf_min", &[Some(3)]).unwrap();
    let (_, hi) = z.f64("object_sdf_max", &[Some(3)]).unwrap();
    let grid = DistanceGrid::from_values(
        DVec3::from_slice(&lo),
        DVec3::from_slice(&hi),
        [shape[0], shape[1], shape[2]],
        sdf.iter().map(|&v| v as f32).collect(),
    )
    .unwrap();
    let (_, obs_pts) = z
        .f64("obs_object_points", &[Some(t), None, Some(3)])
        .unwrap();
    let (_, obs_pix) = z
        .f64("obs_object_pixels", &[Some(t), None, Some(2)])
        .unwrap();
    let (ps, part_pts) = z
        .f64("obs_part_points", &[Some(3), Some(t), None, Some(3)])
        .unwrap();
    let (pxs, part_pix) = z
        .f64("obs_part_pixels", &[Some(3), Some(t), None, Some(2)])
        .unwrap();
    let n_obj = obs_pts.len() / t / 3;
    let n_pix = obs_pix.len() / t / 2;
    let frames: Vec<ObjectFrame> = (0..t)
        .map(|f| ObjectFrame {
            points: vec3s(&obs_pts[f * n_obj * 3..(f + 1) * n_obj * 3]),
            pixels: vec2s(&obs_pix[f * n_pix * 2..(f + 1) * n_pix * 2]),
            part_points: (0..3)
                .map(|p| {
                    let n = ps[2];
                    let s = (p * t + f) * n * 3;
                    vec3s(&part_pts[s..s + n * 3])
                })
                .collect(),
            part_pixels: (0..3)
                .map(|p| {
                    let n = pxs[2];
                    let s = (p * t + f) * n * 2;
                    vec2s(&part_pix[s..s + n * 2])
                })
                .collect(),
        })
        .collect();
    let index = IndexSettings {
        distance_grid_nodes: 0,
        ..Default::default()
    };
    let object = ObjectModel::new(
        "suitcase".into(),
        parts,
        vec3s(&pcd),
        point_part,
        grid,
        true,
        false,
        frames,
        index,
    )
    .unwrap();

    let (hs, hv) = z.f64("human_vertices", &[Some(t), None, Some(3)]).unwrap();
    let mut part_labels = vec![255u8; hs[1]];
    for (key, code) in [("torso", 12u8)]
        .into_iter()
        .chain(BodyPart::ALL.iter().map(|p| (p.name(), p.code())))
    {
        let (_, idx) = z
            .i64(
                &format!("human_part_{}_idx", key.replace(' ', "_")),
                &[None],
            )
            .unwrap();
        for i in idx {
            part_labels[i as usize] = code;
        }
    }
    let human = HumanTrack::new("person 1".into(), vec3s(&hv), hs[1], part_labels).unwrap();

    let (_, k) = z.f64("intrinsics", &[Some(t), Some(3), Some(3)]).unwrap();
    let cameras = (0..t)
        .map(|f| {
            let m = &k[f * 9..f * 9 + 9];
            PinholeCamera::from_matrix([[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]])
                .unwrap()
        })
        .collect();
    let pag = pag::from_json_str(&std::fs::read_to_string(data("pag.json")).unwrap()).unwrap();
    let edges = pag
        .edges
        .iter()
        .map(|e| {
            let pag::ContactTarget::Body(b) = e.other else {
                panic!("refscene edges are human–object")
            };
            // PAG part order (body, handle, wheels) equals the sorted label order.
            ContactEdge {
                object: 0,
                part: e.object_part.part,
                other: ContactOther::Body {
                    human: 0,
                    part: b.part,
                },
                is_continuous: e.is_continuous,
                is_rel_static: e.is_rel_static,
            }
        })
        .collect();
    let problem = Problem {
        frame_count: t,
        cameras,
        alignment: vec![Similarity::IDENTITY; t],
        objects: vec![object],
        humans: vec![human],
        edges,
    };
    problem.validate().unwrap();

    let (_, r6) = z.f64("init_rotations_6d", &[Some(t), Some(6)]).unwrap();
    let (_, tr) = z.f64("init_translations", &[Some(t), Some(3)]).unwrap();
    let poses = vec![
        (0..t)
            .map(|f| Pose {
                rotation: rotation6d::to_matrix(r6[f * 6..f * 6 + 6].try_into().unwrap()),
                translation: DVec3::from_slice(&tr[f * 3..f * 3 + 3]),
            })
            .collect(),
    ];
    (problem, poses)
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
    let _ = DMat3::IDENTITY;
}
