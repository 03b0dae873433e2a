//! `hoipage bench --json`: the document a regression check reads (machine, per-term times and
//! their ratios to the exact baseline). Times are never asserted; the structure and the ratios'
//! definitions are.

mod common;

use common::hoipage;
use std::path::Path;

#[test]
fn bench_json_reports_every_term_of_both_configurations_as_a_ratio_to_the_baseline() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/refscene");
    let (stdout, stderr, code) = hoipage(&[
        "bench",
        "--scene",
        scene.to_str().unwrap(),
        "--evaluations",
        "1",
        "--no-full",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&stdout).expect("stdout is one JSON document");
    assert_eq!(report["hoipage_bench"], 1);
    assert!(report["machine"]["threads"].as_u64().unwrap() >= 1);
    assert!(report["full"].is_null(), "--no-full");
    let configurations = report["configurations"].as_array().unwrap();
    assert_eq!(configurations.len(), 2);
    let names = |c: &serde_json::Value| -> Vec<String> {
        c["terms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["term"].as_str().unwrap().to_string())
            .collect()
    };
    let (exact, default) = (&configurations[0], &configurations[1]);
    assert_eq!(names(exact), names(default));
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
    for (e, d) in exact["terms"]
        .as_array()
        .unwrap()
        .iter()
        .zip(default["terms"].as_array().unwrap())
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
    let whole = exact["ms_per_evaluation"].as_f64().unwrap()
        / default["ms_per_evaluation"].as_f64().unwrap();
    assert!((report["default_speedup"].as_f64().unwrap() - whole).abs() <= 1e-9 * whole);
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
