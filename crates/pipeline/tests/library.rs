//! The stages called from Rust, without the command line: synthesize → optimize → evaluate, and
//! the error kinds a caller branches on.

use pipeline::{OptimizeOptions, PipelineError, Silent, SynthOptions};
use std::sync::atomic::AtomicBool;

fn quick() -> OptimizeOptions {
    OptimizeOptions {
        steps: 20,
        search_rotations: 128,
        ..OptimizeOptions::default()
    }
}

#[test]
fn a_synthetic_scene_is_fitted_and_evaluated_through_the_library() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bundle = tmp.path().join("bundle");
    let manifest = pipeline::synthesize(&bundle, &SynthOptions::default(), &Silent)
        .expect("the default scene synthesizes");
    assert!(manifest.ends_with("scene.json") && manifest.is_file());

    let result = tmp.path().join("result");
    let options = OptimizeOptions {
        output: Some(result.clone()),
        ..quick()
    };
    let o = pipeline::optimize(&bundle, &options, &Silent, &AtomicBool::new(false))
        .expect("the fit runs");
    assert_eq!(o.written, result);
    assert!(result.join("result.json").is_file() && result.join("poses.npy").is_file());
    assert_eq!(o.restarts.len(), 8, "eight search paths by default");
    // Successive halving: all take the first twelfth of the steps (20 / 12 = 1), the best and
    // at most one more go on to the end.
    let full: Vec<usize> = (0..8).filter(|&k| o.restarts[k].steps_done == 20).collect();
    assert!(
        (1..=2).contains(&full.len()),
        "{:?}",
        o.restarts.iter().map(|r| r.steps_done).collect::<Vec<_>>()
    );
    for r in &o.restarts {
        assert_eq!(
            r.screened_out,
            r.steps_done == 1,
            "restart {}: {} steps",
            r.index,
            r.steps_done
        );
    }
    assert!(!o.best().screened_out);
    assert!(o.best().final_evaluation.total.is_finite());
    assert!(!o.interrupted);
    assert!(o.timings["total_s"] >= o.timings["optimize_s"]);
    // The suitcase hangs from a continuous grip: its per-frame observation scales and offsets
    // are fitted and reported, one per frame, near 1 and within the offsets' bound.
    assert!(o.best().observation_corrections.is_some());
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(result.join("result.json")).expect("result.json"),
    )
    .expect("json");
    let scales = json["observation_scales"]["suitcase"]
        .as_array()
        .expect("the suitcase's scales");
    assert_eq!(scales.len(), 49);
    for s in scales {
        let s = s.as_f64().expect("a number");
        assert!((s - 1.0).abs() < 0.05, "{s}");
    }
    let offsets = json["observation_offsets"]["suitcase"]
        .as_array()
        .expect("the suitcase's offsets");
    assert_eq!(offsets.len(), 49);
    for o in offsets {
        let o: Vec<f64> = o
            .as_array()
            .expect("[x, y, z]")
            .iter()
            .filter_map(|v| v.as_f64())
            .collect();
        let length = o.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            o.len() == 3 && length <= optim::MAX_OBSERVATION_OFFSET + 1e-12,
            "{o:?}"
        );
    }

    let (evaluated, problem) = pipeline::evaluate_result(&result, None).expect("evaluates");
    assert_eq!(problem.objects.len(), 1);
    let errors = evaluated
        .metrics
        .pose_errors
        .expect("the bundle has ground truth");
    assert_eq!(errors.len(), 1);
    assert!(errors[0].translation_median_cm.is_finite());
}

#[test]
fn interruptions_and_bad_options_are_kinds_not_messages() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bundle = tmp.path().join("bundle");
    pipeline::synthesize(&bundle, &SynthOptions::default(), &Silent).expect("synthesizes");

    let cancelled = AtomicBool::new(true);
    let result = tmp.path().join("result");
    let options = OptimizeOptions {
        output: Some(result.clone()),
        ..quick()
    };
    let e = pipeline::optimize(&bundle, &options, &Silent, &cancelled).expect_err("cancelled");
    assert!(e.is_interrupted(), "{e}");
    assert!(
        !result.exists(),
        "nothing written when interrupted before the fit"
    );

    let bad = OptimizeOptions {
        contact_fraction: Some(1.5),
        ..options.clone()
    };
    let e = pipeline::optimize(&bundle, &bad, &Silent, &AtomicBool::new(false))
        .expect_err("a fraction above 1");
    assert!(matches!(e, PipelineError::Options(_)), "{e:?}");
    assert!(e.to_string().contains("contact_fraction"), "{e}");

    let e = pipeline::optimize(
        &tmp.path().join("missing"),
        &options,
        &Silent,
        &AtomicBool::new(false),
    )
    .expect_err("no bundle there");
    assert!(matches!(e, PipelineError::Bundle(_)), "{e:?}");

    let e = pipeline::synthesize(
        &tmp.path().join("other"),
        &SynthOptions {
            scene: "no-such-scene".into(),
            ..SynthOptions::default()
        },
        &Silent,
    )
    .expect_err("unknown scene");
    assert!(
        e.to_string().contains("suitcase-carry"),
        "lists the scenes: {e}"
    );
}

/// The objective's switches follow the options: the line of sight is on by default, off with
/// `nearest_points` and with the reference's settings.
#[test]
fn the_line_of_sight_follows_the_options() {
    let on = |options: OptimizeOptions| {
        options
            .fit_settings()
            .expect("valid options")
            .objective
            .settings
            .line_of_sight
    };
    assert!(on(OptimizeOptions::default()));
    assert!(!on(OptimizeOptions {
        nearest_points: true,
        ..OptimizeOptions::default()
    }));
    assert!(!on(OptimizeOptions {
        reference: true,
        ..OptimizeOptions::default()
    }));
}

#[test]
fn the_screening_and_the_contact_refresh_follow_the_options() {
    let solver = |options: OptimizeOptions| options.fit_settings().expect("valid options").solver;
    let default = solver(OptimizeOptions::default());
    // A twelfth of the steps by default; the refresh every 10 steps.
    assert_eq!(default.screening.steps, 50);
    assert_eq!(default.contact_refresh, 10);
    let longer = solver(OptimizeOptions {
        steps: 1200,
        ..OptimizeOptions::default()
    });
    assert_eq!(longer.screening.steps, 100);
    let set = solver(OptimizeOptions {
        screen_steps: Some(120),
        ..OptimizeOptions::default()
    });
    assert_eq!(set.screening.steps, 120);
    // The reference screens nothing and chooses the body side at every step.
    let reference = solver(OptimizeOptions {
        reference: true,
        ..OptimizeOptions::default()
    });
    assert_eq!(reference.screening, optim::Screening::NONE);
    assert_eq!(reference.contact_refresh, 1);
}

#[test]
fn the_observation_corrections_wait_for_the_share_of_steps_the_options_give() {
    let fit = |options: OptimizeOptions| options.fit_settings().map(|f| f.solver);
    let default = fit(OptimizeOptions::default()).expect("valid");
    assert_eq!(default.corrections_from, 0.5);
    let set = |f: f64| OptimizeOptions {
        corrections_from: Some(f),
        ..OptimizeOptions::default()
    };
    assert_eq!(fit(set(0.0)).expect("valid").corrections_from, 0.0);
    assert_eq!(fit(set(0.25)).expect("valid").corrections_from, 0.25);
    let e = fit(set(1.0))
        .expect_err("the corrections never fitted")
        .to_string();
    assert!(
        e.contains("corrections_from") && e.contains("[0, 1)"),
        "{e}"
    );
}

#[test]
fn the_observation_corrections_follow_the_options() {
    let objective = |options: OptimizeOptions| options.fit_settings().map(|f| f.objective);
    let default = objective(OptimizeOptions::default()).expect("valid");
    let weight = |o: &optim::Objective, term: &str| {
        o.terms
            .iter()
            .find(|(t, _)| t.name() == term)
            .map(|(_, w)| (w.start, w.end))
    };
    type Set = fn(f64) -> OptimizeOptions;
    let scale: Set = |w| OptimizeOptions {
        scale_prior: Some(w),
        ..OptimizeOptions::default()
    };
    let offset: Set = |w| OptimizeOptions {
        offset_prior: Some(w),
        ..OptimizeOptions::default()
    };
    type Fits = fn(&optim::Objective) -> bool;
    let cases: [(&str, &str, Set, Fits); 2] = [
        ("observation_scale", "--scale-prior", scale, |o| {
            o.fits_observation_scales()
        }),
        ("observation_offset", "--offset-prior", offset, |o| {
            o.fits_observation_offsets()
        }),
    ];
    for (term, flag, set, fits) in cases {
        assert!(fits(&default), "{term}");
        assert_eq!(weight(&default, term), Some((1e2, 1e2)), "{term}");
        let o = objective(set(3e3)).expect("valid");
        assert_eq!(weight(&o, term), Some((3e3, 3e3)), "{term}");
        // 0 and the reference fit the points as observed; 0 leaves the other correction alone.
        let zero = objective(set(0.0)).expect("valid");
        let reference = objective(OptimizeOptions {
            reference: true,
            ..OptimizeOptions::default()
        })
        .expect("valid");
        for o in [&zero, &reference] {
            assert!(!fits(o), "{term}");
            assert_eq!(weight(o, term), None, "{term}");
        }
        assert!(zero.fits_observation_corrections(), "{term}");
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let err = objective(set(bad)).err().expect("rejected");
            assert!(
                matches!(&err, PipelineError::Options(m) if m.contains(flag)),
                "{err}"
            );
        }
    }
}
