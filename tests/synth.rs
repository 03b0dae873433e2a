//! Synthetic scenes with known answers (`hoipage synth`), the metrics (`hoipage eval`), the demo,
//! and what the optimiser recovers on them.

mod common;

use common::{arg, hoipage, run};
use std::path::Path;

fn synth(scene: &str, dir: &Path, extra: &[&str]) {
    let d = dir.to_str().unwrap();
    let mut args = vec!["synth", scene, "-o", d];
    args.extend_from_slice(extra);
    let (_, err, code) = hoipage(&args);
    assert_eq!(code, 0, "synth {scene}: {err}");
}

fn eval_json(path: &Path) -> serde_json::Value {
    let (out, err, code) = hoipage(&["eval", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "eval: {err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["results"][0]["metrics"].clone()
}

#[test]
fn synth_is_deterministic_per_seed_and_its_clean_points_lie_on_the_true_surface() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    synth("suitcase-carry", &a, &["--seed", "3"]);
    synth("suitcase-carry", &b, &["--seed", "3"]);
    synth("suitcase-carry", &c, &["--seed", "4"]);
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(
        read(&a, "observed/suitcase.npz"),
        read(&b, "observed/suitcase.npz")
    );
    assert_ne!(
        read(&a, "observed/suitcase.npz"),
        read(&c, "observed/suitcase.npz")
    );
    assert_eq!(
        read(&a, "gt/poses.npy"),
        read(&c, "gt/poses.npy"),
        "posing ignores the seed"
    );

    // Clean observations: every lifted point is on the posed mesh's visible surface.
    let clean = tmp.path().join("clean");
    synth("suitcase-carry", &clean, &["--clean"]);
    let b = bundle::LoadedBundle::load(&clean, &bundle::LoadOptions::default()).unwrap();
    let gt = b.ground_truth.as_ref().unwrap();
    let o = &b.objects[0];
    let sdf = geom::MeshSdf::new(&o.mesh);
    let mut worst = 0.0f64;
    let mut n = 0;
    for (t, f) in o.frames.iter().enumerate() {
        let p = &gt[0][t];
        for y in &f.points {
            let x = p.rotation.transpose() * (*y - p.translation);
            let d = sdf.signed_distance(x.as_vec3()).abs() as f64;
            worst = worst.max(d);
            n += 1;
        }
        assert!(
            !f.points.is_empty(),
            "frame {t} has no detection with --clean"
        );
    }
    assert!(n > 10_000, "{n} points");
    assert!(worst < 2e-4, "a clean point is {worst} m off the surface");

    // Default noise: some frames miss their detection, points are off by millimetres to
    // centimetres, and nothing is off by metres except the few flying pixels.
    let noisy = bundle::LoadedBundle::load(&a, &bundle::LoadOptions::default()).unwrap();
    let frames = &noisy.objects[0].frames;
    let missing = frames.iter().filter(|f| f.points.is_empty()).count();
    assert!(missing <= 8, "{missing} of 49 frames missing");
    let mut errs: Vec<f64> = Vec::new();
    for (t, f) in frames.iter().enumerate() {
        let p = &gt[0][t];
        for y in &f.points {
            let x = p.rotation.transpose() * (*y - p.translation);
            errs.push(sdf.signed_distance(x.as_vec3()).abs() as f64);
        }
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    assert!(
        median > 5e-4 && median < 0.05,
        "median point error {median}"
    );
    // The PAG written with it is valid.
    let (_, err, code) = hoipage(&["pag", "check", a.join("pag.json").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn every_scene_s_ground_truth_holds_its_contacts_without_passing_through_people() {
    let tmp = tempfile::tempdir().unwrap();
    let (list, _, code) = hoipage(&["synth", "--list"]);
    assert_eq!(code, 0);
    let scenes: Vec<&str> = list
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(scenes.len() >= 8, "{scenes:?}");
    let mut people = std::collections::BTreeSet::new();
    let mut objects = std::collections::BTreeSet::new();
    for s in &scenes {
        let dir = tmp.path().join(s);
        synth(s, &dir, &["--clean"]);
        let m = eval_json(&dir);
        let nc = m["non_collision"].as_f64().unwrap();
        let acc3 = m["part_contact_accuracy"][1].as_f64().unwrap();
        // Hands close around the handles they hold, so hardly a body vertex is inside an
        // object (the least: ironing, 0.9998, a few vertices in the iron's handle).
        assert!(nc >= 0.9995, "{s}: ground truth non-collision {nc}");
        assert!(acc3 >= 0.99, "{s}: ground truth part contact @3 cm {acc3}");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("scene.json")).unwrap())
                .unwrap();
        people.insert(manifest["humans"].as_array().unwrap().len());
        objects.insert(manifest["objects"].as_array().unwrap().len());
    }
    assert!(
        people.contains(&2) && objects.contains(&2),
        "multi-person and multi-object scenes"
    );
}

#[test]
fn eval_of_a_ground_truth_matches_its_golden_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("scene");
    synth("stool-sit", &dir, &["--clean"]);
    let (out, err, code) = hoipage(&["eval", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    // The first line names the (temporary) folder.
    let body: String = out.lines().skip(1).map(|l| format!("{l}\n")).collect();
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/eval/stool-sit-gt.txt");
    if std::env::var_os("HOIPAGE_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, &body).unwrap();
    }
    let want = std::fs::read_to_string(&golden).expect("golden file (HOIPAGE_UPDATE_GOLDEN=1)");
    assert_eq!(body, want);
}

/// The README's main command: synthesize, optimise, evaluate; then the recovered poses are
/// within the stated tolerances of the truth.
#[test]
fn the_demo_recovers_the_true_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let (stdout, err, code) = hoipage(&["demo", "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("part contact accuracy") && stdout.contains("vs ground truth"));
    let m = eval_json(&out.join("result"));
    let gt = eval_json(&out.join("bundle"));
    let e = &m["pose_errors"][0];
    let rot = e["rotation_sym_median_deg"].as_f64().unwrap();
    let tr = e["translation_median_cm"].as_f64().unwrap();
    assert!(rot <= 2.0, "median rotation error {rot}° (modulo symmetry)");
    assert!(tr <= 2.0, "median translation error {tr} cm");
    assert!(m["part_contact_accuracy"][1].as_f64().unwrap() >= 0.95);
    let nc = m["non_collision"].as_f64().unwrap();
    let nc_gt = gt["non_collision"].as_f64().unwrap();
    assert!(
        nc >= nc_gt - 0.01,
        "non-collision {nc}, ground truth {nc_gt}"
    );
}

#[test]
fn a_static_object_is_recovered_and_stays_still() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("stool");
    synth("stool-sit", &dir, &[]);
    let res = tmp.path().join("res");
    let (_, err, code) = hoipage(&[
        "optimize",
        dir.to_str().unwrap(),
        "-o",
        res.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let m = eval_json(&res);
    let e = &m["pose_errors"][0];
    // A stool is nearly symmetric about its legs: judge its tilt and position.
    assert!(e["tilt_median_deg"].as_f64().unwrap() <= 3.0, "{e}");
    assert!(e["translation_median_cm"].as_f64().unwrap() <= 2.0, "{e}");
    assert!(
        m["object_smoothness"].as_f64().unwrap() < 1e-4,
        "a static object does not move"
    );
}

/// The paper's "w/o PC" ablation on a scene built to show it: the suitcase is missed in 60 % of
/// the frames and its point map is poor, so only the hand contact keeps it in the hand.
#[test]
fn without_part_contact_the_contacts_are_lost_where_observations_are_poor() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("scene");
    synth(
        "suitcase-carry",
        &dir,
        &[
            "--missing-frames",
            "0.6",
            "--depth-noise",
            "0.02",
            "--scale-drift",
            "0.02",
        ],
    );
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            "optimize",
            dir.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        let (_, err, code) = hoipage(&args);
        assert_eq!(code, 0, "{err}");
        eval_json(&out)
    };
    let full = run("full", &[]);
    let no_pc = run("no_pc", &["--ablation", "pc"]);
    // @3 cm, the pose-search issue's threshold: the truth's closed hand holds the handle 3–8 mm
    // from its nearest finger, and the full fit lets the handle move within its radius.
    let acc = |m: &serde_json::Value| m["part_contact_accuracy"][1].as_f64().unwrap();
    let dist = |m: &serde_json::Value| m["part_contact_distance"].as_f64().unwrap();
    assert!(acc(&full) >= 0.95, "full: {}", acc(&full));
    // Without any part-contact knowledge (neither term, nor the search's contact scores) the
    // suitcase leaves the hand wherever it is not observed: a third of the frames on 2026-12-17
    // (0.67 @3 cm; 0.49 against the full fit's 0.88 @1 cm); since the 3D fit's lines of sight
    // for points inside the model (2026-12-24), which fit this scene's 2 % depth noise better,
    // 8 of the 49 frames (0.84 @3 cm, 0.76 @1 cm, against 1.00 and 1.00).
    assert!(
        acc(&no_pc) <= 0.9 && acc(&no_pc) <= acc(&full) - 0.1,
        "w/o PC: {} (full: {})",
        acc(&no_pc),
        acc(&full)
    );
    // The mean part distance grows several-fold (7× on 2026-12-17: 2.7 cm against 0.36 cm;
    // 16× on 2026-12-24: 1.18 cm against 0.07 cm).
    assert!(
        dist(&no_pc) > 3.0 * dist(&full),
        "{} vs {}",
        dist(&no_pc),
        dist(&full)
    );
}

/// An object that turns during the clip (a suitcase carried round a 110° corner): the global
/// pose search starts every frame in its own basin, so every frame ends right; the reference's
/// yaw restarts start all frames from one rotation and cannot be right at both ends.
#[test]
fn an_object_turning_a_corner_is_right_on_every_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("turn");
    synth("suitcase-turn", &dir, &[]);
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec!["optimize", arg(&dir), "-o", arg(&out), "--quiet"];
        args.extend_from_slice(extra);
        let (_, err, code) = hoipage(&args);
        assert_eq!(code, 0, "{err}");
        eval_json(&out)["pose_errors"][0].clone()
    };
    let searched = run("search", &[]);
    let worst = searched["rotation_sym_max_deg"].as_f64().unwrap();
    let median = searched["rotation_sym_median_deg"].as_f64().unwrap();
    let worst_t = searched["translation_max_cm"].as_f64().unwrap();
    // Measured 0.9° / 6.6°, 1.4 / 6.1 cm (2026-12-17); with world-frame smoothing the median
    // was 2.4°, as the gait's swing was smoothed away (docs/objective.md).
    assert!(median <= 2.0 && worst <= 8.0, "{median}° / {worst}°");
    assert!(worst_t <= 8.0, "{worst_t} cm");
    let yaws = run("yaws", &["--init", "yaws"]);
    assert!(
        yaws["mssd_max_cm"].as_f64().unwrap() > 3.0 * searched["mssd_max_cm"].as_f64().unwrap(),
        "yaw restarts: {yaws}"
    );
}

/// Two people each with their own object and no edge between the objects: two interaction
/// components, each choosing its restart on its own loss, and both objects right.
#[test]
fn independent_objects_are_chosen_apart_and_both_end_right() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("apart");
    synth("two-people-apart", &dir, &[]);
    let out = tmp.path().join("res");
    run(&["optimize", arg(&dir), "-o", arg(&out), "--quiet"]);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    let components = result["components"].as_array().unwrap();
    assert_eq!(components.len(), 2, "{components:?}");
    let restarts = result["restarts"].as_array().unwrap();
    assert!(restarts.len() >= 2, "{restarts:?}");
    for c in components {
        assert_eq!(c["objects"].as_array().unwrap().len(), 1);
        assert_eq!(
            c["restart_losses"].as_array().unwrap().len(),
            restarts.len()
        );
        // The chosen restart ran to the end (the screening stops the others early).
        let chosen = &restarts[c["restart"].as_u64().unwrap() as usize];
        assert_ne!(chosen["screened_out"], true, "{chosen}");
    }
    for name in ["suitcase", "dumbbell"] {
        assert!(result["object_terms"][name]["object_cd3d"].is_number());
    }
    let m = eval_json(&out);
    for e in m["pose_errors"].as_array().unwrap() {
        let rot = e["rotation_sym_median_deg"].as_f64().unwrap();
        let tr = e["translation_median_cm"].as_f64().unwrap();
        assert!(rot <= 2.0 && tr <= 3.0, "{}: {rot}° {tr} cm", e["object"]);
    }
}

/// A tray carried on the flat of both hands: a thin but wide part is a surface contact, so the
/// hands stay under it and do not pass through it, and the fit stays close.
#[test]
fn a_tray_on_flat_hands_keeps_both_hands_under_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("tray");
    synth("tray-carry", &dir, &[]);
    let out = tmp.path().join("res");
    run(&["optimize", arg(&dir), "-o", arg(&out), "--quiet"]);
    let m = eval_json(&out);
    let truth = eval_json(&dir);
    let e = &m["pose_errors"][0];
    let rot = e["rotation_sym_median_deg"].as_f64().unwrap();
    let tr = e["translation_median_cm"].as_f64().unwrap();
    // Measured 4.9° / 2.3 cm: the camera sees the tray nearly edge-on (docs/search.md).
    assert!(rot <= 7.0 && tr <= 3.5, "{rot}° {tr} cm");
    let acc3 = m["part_contact_accuracy"][1].as_f64().unwrap();
    assert!(acc3 >= 0.95, "part contact @3 cm {acc3}");
    let nc = m["non_collision"].as_f64().unwrap();
    let nc_truth = truth["non_collision"].as_f64().unwrap();
    assert!(
        nc >= nc_truth - 0.03,
        "non-collision {nc} (truth {nc_truth})"
    );
}

/// 300 frames (the turning suitcase at about 50 fps): the search and the refinement scale to a
/// real video's length and the fit stays right on every frame.
#[test]
fn a_300_frame_clip_is_right_on_every_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("long");
    synth("suitcase-turn-long", &dir, &[]);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scene.json")).unwrap()).unwrap();
    assert_eq!(manifest["frame_count"], 300);
    assert!((manifest["fps"].as_f64().unwrap() - 8.0 * 299.0 / 48.0).abs() < 1e-9);
    let out = tmp.path().join("res");
    run(&["optimize", arg(&dir), "-o", arg(&out), "--quiet"]);
    let e = eval_json(&out)["pose_errors"][0].clone();
    let median = e["rotation_sym_median_deg"].as_f64().unwrap();
    let worst = e["rotation_sym_max_deg"].as_f64().unwrap();
    let worst_t = e["translation_max_cm"].as_f64().unwrap();
    // Measured 1.1° / 8.6°, 7.7 cm worst (2026-12-17; the 49-frame clip: 0.9° / 6.6°, 6.1 cm).
    assert!(median <= 4.0 && worst <= 12.0, "{median}° / {worst}°");
    assert!(worst_t <= 10.0, "{worst_t} cm");
}
