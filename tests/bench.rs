//! `hoipage bench --json`: the document a regression check reads (machine, per-term times and
//! their ratios to the exact baseline). Times are never asserted; the structure and the ratios'
//! definitions are.

mod common;

use common::hoipage;
use std::path::Path;

/// `hoipage bench --json` on the standard scene with one evaluation per timing and `extra`.
fn bench_json(extra: &[&str]) -> serde_json::Value {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/refscene");
    let mut args = vec![
        "bench",
        "--scene",
        scene.to_str().unwrap(),
        "--evaluations",
        "1",
        "--json",
    ];
    args.extend_from_slice(extra);
    let (stdout, stderr, code) = hoipage(&args);
    assert_eq!(code, 0, "{stderr}");
    serde_json::from_str(&stdout).expect("stdout is one JSON document")
}

#[test]
fn bench_json_reports_every_term_of_every_configuration_as_a_ratio_to_the_baseline() {
    let report = bench_json(&["--no-full"]);
    assert_eq!(report["hoipage_bench"], 1);
    assert!(report["machine"]["threads"].as_u64().unwrap() >= 1);
    assert!(report["full"].is_null(), "--no-full");
    let configurations = report["configurations"].as_array().unwrap();
    // Exact, default, and the default's coarse budgets.
    assert_eq!(configurations.len(), 3);
    let names = |c: &serde_json::Value| -> Vec<String> {
        c["terms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["term"].as_str().unwrap().to_string())
            .collect()
    };
    let exact = &configurations[0];
    // The default's terms are the reference's and the observation corrections' priors.
    let mut with_corrections = names(exact);
    with_corrections.push("observation_scale".to_string());
    with_corrections.push("observation_offset".to_string());
    for c in &configurations[1..] {
        assert_eq!(names(c), with_corrections);
    }
    // The contact edges' resolution is timed on its own line, before the terms.
    assert_eq!(names(exact)[0], "(contact groups)");
    for term in [
        "object_cd3d",
        "object_cd2d",
        "intersect",
        "nocontact",
        "contact_drift",
    ] {
        assert!(
            names(exact).iter().any(|n| n == term),
            "{term} missing: {:?}",
            names(exact)
        );
    }
    for other in &configurations[1..] {
        for (e, d) in exact["terms"]
            .as_array()
            .unwrap()
            .iter()
            .zip(other["terms"].as_array().unwrap())
        {
            assert_eq!(e["speedup"], 1.0, "the baseline against itself: {e}");
            let (em, dm) = (e["ms"].as_f64().unwrap(), d["ms"].as_f64().unwrap());
            assert!(em > 0.0 && dm > 0.0, "{e} {d}");
            let ratio = d["speedup"].as_f64().unwrap();
            assert!(
                (ratio - em / dm).abs() <= 1e-9 * ratio.max(1.0),
                "{d}: {ratio} vs {em}/{dm}"
            );
        }
    }
    for c in configurations {
        assert!(
            c["ms_per_evaluation_all_threads"].as_f64().unwrap() > 0.0,
            "{c}"
        );
    }
    let default = &configurations[1];
    let whole = exact["ms_per_evaluation"].as_f64().unwrap()
        / default["ms_per_evaluation"].as_f64().unwrap();
    assert!((report["default_speedup"].as_f64().unwrap() - whole).abs() <= 1e-9 * whole);
}

/// The full optimisation: the fixed workload, then the default fit (search, screening, coarse
/// to fine) timed against it in the same run.
#[test]
fn bench_json_times_the_default_fit_against_the_fixed_workload() {
    let report = bench_json(&["--restarts", "2", "--steps", "12"]);
    let full = &report["full"];
    assert_eq!(
        (full["restarts"].as_u64(), full["steps"].as_u64()),
        (Some(2), Some(12))
    );
    let fixed = full["seconds"].as_f64().unwrap();
    let fit = &full["default_fit"];
    let (search, refine, seconds) = (
        fit["search_s"].as_f64().unwrap(),
        fit["refine_s"].as_f64().unwrap(),
        fit["seconds"].as_f64().unwrap(),
    );
    assert!(search > 0.0 && refine > 0.0, "{fit}");
    assert!(
        (seconds - (search + refine)).abs() <= 1e-9 * seconds,
        "{fit}"
    );
    let ratio = fit["speedup"].as_f64().unwrap();
    assert!((ratio - fixed / seconds).abs() <= 1e-9 * ratio, "{fit}");
    // One restart per search path (8), at least one of them run to the end.
    let restarts = fit["restarts"].as_u64().unwrap();
    let to_the_end = fit["restarts_to_the_end"].as_u64().unwrap();
    assert_eq!(restarts, 8, "{fit}");
    assert!((1..=2).contains(&to_the_end), "{fit}");
    assert!(fit["final_loss"].as_f64().unwrap().is_finite(), "{fit}");
}

/// One case of `hoipage bench --scaling`, as its child process runs it: the resized scene's
/// time and the process's peak memory, as JSON.
#[test]
fn a_scaling_case_reports_its_time_and_peak_memory() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/refscene");
    let case = r#"{"frames":98,"object_points":5000,"pixels":2000,"people":2,"objects":1}"#;
    let (stdout, stderr, code) = hoipage(&[
        "bench",
        "--scene",
        scene.to_str().unwrap(),
        "--evaluations",
        "1",
        "--scaling-case",
        case,
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON line");
    assert!(report["setup_s"].as_f64().unwrap() > 0.0, "{report}");
    assert!(
        report["ms_per_evaluation"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    if cfg!(target_os = "linux") {
        // The resized scene holds 98 frames of two 10,475-vertex people: 49 MB of vertices.
        assert!(report["peak_mb"].as_f64().unwrap() > 49.0, "{report}");
    }
    let (_, stderr, code) = hoipage(&[
        "bench",
        "--scene",
        scene.to_str().unwrap(),
        "--scaling-case",
        r#"{"frames":0}"#,
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--scaling-case"), "{stderr}");
}
