//! `hoipage lift` and `hoipage align` on raw observations: synthetic scenes with known answers,
//! a tiny hand-written bundle for the file formats, and bad input.

mod common;

use bundle::npy::encode_npy;
use common::{arg, hoipage, run, write_png};
use std::path::Path;

/// Distance of every object point of a loaded bundle to its mesh at the true pose, sorted.
fn point_errors(b: &bundle::LoadedBundle) -> Vec<f64> {
    let gt = b.ground_truth.as_ref().unwrap();
    let mut errs = Vec::new();
    for (o, obj) in b.objects.iter().enumerate() {
        let sdf = geom::MeshSdf::new(&obj.mesh);
        for (t, f) in obj.frames.iter().enumerate() {
            let p = &gt[o][t];
            for y in &f.points {
                let x = p.rotation.transpose() * (*y - p.translation);
                errs.push(sdf.signed_distance(x.as_vec3()).abs() as f64);
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    errs
}

#[test]
fn clean_raw_observations_lift_onto_the_true_surfaces_and_flying_pixels_are_cut() {
    let tmp = tempfile::tempdir().unwrap();
    let clean = tmp.path().join("clean");
    run(&["synth", "box-lift", "-o", arg(&clean), "--raw", "--clean"]);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(clean.join("scene.json")).unwrap()).unwrap();
    assert!(
        manifest["observations"]["objects"]
            .as_object()
            .is_none_or(|o| o.is_empty())
    );
    run(&["lift", arg(&clean), "-q"]);
    let b = bundle::LoadedBundle::load(&clean, &bundle::LoadOptions::default()).unwrap();
    let errs = point_errors(&b);
    assert!(errs.len() > 20_000, "{} points", errs.len());
    // z-buffer depth at pixel centres vs the exact surface: sub-millimetre
    assert!(
        errs[errs.len() - 1] < 3e-3,
        "worst clean point {} m off",
        errs[errs.len() - 1]
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(clean.join("lift_report.json")).unwrap())
            .unwrap();
    let targets = report["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 2, "the box and the person");
    for t in targets {
        assert!(
            t["points"]
                .as_array()
                .unwrap()
                .iter()
                .all(|n| n.as_u64().unwrap() <= 1500)
        );
        assert!(t["undetected_frames"].as_array().unwrap().is_empty(), "{t}");
    }

    // Flying pixels: smeared depth at edges. The depth-edge filter removes them; switched off
    // (a huge tolerance) they show up as points far off the surface.
    let flying = tmp.path().join("flying");
    run(&[
        "synth",
        "box-lift",
        "-o",
        arg(&flying),
        "--raw",
        "--depth-noise",
        "0",
        "--scale-drift",
        "0",
        "--offset-drift",
        "0",
        "--mask-boundary-px",
        "0",
        "--part-confusion",
        "0",
        "--missing-frames",
        "0",
    ]);
    let far = |errs: &[f64]| errs.iter().filter(|&&e| e > 0.03).count() as f64 / errs.len() as f64;
    run(&["lift", arg(&flying), "-q", "--edge-rtol", "1000"]);
    let off = far(&point_errors(
        &bundle::LoadedBundle::load(&flying, &bundle::LoadOptions::default()).unwrap(),
    ));
    run(&["lift", arg(&flying), "-q"]);
    let on = far(&point_errors(
        &bundle::LoadedBundle::load(&flying, &bundle::LoadOptions::default()).unwrap(),
    ));
    assert!(
        off > 0.003,
        "without the filter {off} of points are > 3 cm off"
    );
    assert!(on < off / 5.0, "with the filter {on} (without {off})");
}

#[test]
fn alignment_recovers_point_map_scale_drift_and_optimize_uses_it() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("drift");
    run(&[
        "synth",
        "suitcase-carry",
        "-o",
        arg(&d),
        "--raw",
        "--scale-drift",
        "0.1",
    ]);
    run(&["lift", arg(&d), "-q"]);
    let out = run(&["align", arg(&d), "-q", "--json"]);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    let g = &report["against_ground_truth"];
    let (scale, point) = (
        g["scale_error_pct_median"].as_f64().unwrap(),
        g["point_error_cm_median"].as_f64().unwrap(),
    );
    assert!(
        scale < 1.5 && point < 1.5,
        "alignment error: scale {scale} %, points {point} cm"
    );
    // Before alignment the people's points are off by the drift (~10 % at 3 m).
    let frames = report["frames"].as_array().unwrap();
    let before: f64 = frames
        .iter()
        .map(|f| f["rms_3d"][0].as_f64().unwrap())
        .sum::<f64>()
        / frames.len() as f64;
    let after: f64 = frames
        .iter()
        .map(|f| f["rms_3d"][1].as_f64().unwrap())
        .sum::<f64>()
        / frames.len() as f64;
    assert!(
        before > 0.08 && after < 0.035,
        "RMS 3D before {before} m, after {after} m"
    );
    // The manifest names the alignment and the loader applies it to the object points.
    let aligned = bundle::LoadedBundle::load(&d, &bundle::LoadOptions::default()).unwrap();
    assert!(aligned.manifest.alignment.is_some());
    let mut manifest = aligned.manifest.clone();
    manifest.alignment = None;
    let (dir, mp) = bundle::manifest_location(&d);
    let unaligned = bundle::LoadedBundle::from_manifest(
        dir,
        mp,
        manifest,
        &bundle::LoadOptions::default(),
        &Default::default(),
    )
    .unwrap();
    let median = |e: Vec<f64>| e[e.len() / 2];
    let (with, without) = (
        median(point_errors(&aligned)),
        median(point_errors(&unaligned)),
    );
    assert!(
        with < 0.02 && with < without / 2.0,
        "object points off the true surface: aligned {with} m, unaligned {without} m"
    );
}

#[test]
fn optimize_lifts_and_aligns_raw_only_bundles_in_memory_without_writing_into_them() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("raw");
    run(&[
        "synth",
        "suitcase-carry",
        "-o",
        arg(&d),
        "--raw",
        "--clean",
        "--scale-drift",
        "0.1",
    ]);
    let before = std::fs::read(d.join("scene.json")).unwrap();
    let median_translation_error = |res: &Path| {
        let out = run(&["eval", arg(res), "--json"]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["results"][0]["metrics"]["pose_errors"][0]["translation_median_cm"]
            .as_f64()
            .unwrap()
    };
    let mut errors = Vec::new();
    for align in [false, true] {
        let res = tmp.path().join(format!("res_{align}"));
        let mut args = vec![
            "optimize",
            arg(&d),
            "-o",
            arg(&res),
            "--steps",
            "120",
            "--yaw",
            "0",
            // The alignment's own effect: fitted observation scales would take part of the
            // drift it removes (docs/objective.md, "Observation scale").
            "--scale-prior",
            "0",
            "-q",
        ];
        if align {
            args.push("--align");
        }
        run(&args);
        let info: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(res.join("result.json")).unwrap())
                .unwrap();
        assert_eq!(info["settings"]["lifted_in_memory"], true);
        assert_eq!(info["settings"]["aligned_in_memory"], align);
        errors.push(median_translation_error(&res));
    }
    assert_eq!(
        std::fs::read(d.join("scene.json")).unwrap(),
        before,
        "the bundle is unchanged"
    );
    assert!(!d.join("observed").exists());
    assert!(
        errors[1] < 0.7 * errors[0],
        "median translation error: aligned {} cm, unaligned {} cm",
        errors[1],
        errors[0]
    );
}

/// A 8×6, 2-frame bundle: a box with a lid in the middle, a person on the left, a flat wall
/// behind, written as point maps and per-file masks.
fn tiny_bundle(dir: &Path) {
    let (w, h) = (8usize, 6usize);
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    std::fs::create_dir_all(dir.join("masks")).unwrap();
    let pag = serde_json::json!({
        "object part nodes": ["box, lid", "box, body"],
        "body part nodes": ["person 1, right hand"],
        "interaction edges": [{"nodes": ["box, lid", "person 1, right hand"], "is_rel_static": true, "is_continuous": true}],
        "interaction": "a person opens a box",
        "object states": [{"name": "box", "is_translational": false, "is_rotational": false, "description": "a box"}],
        "human states": [{"name": "person 1", "description": "a person"}],
    });
    std::fs::write(dir.join("pag.json"), pag.to_string()).unwrap();
    let cam = geom::PinholeCamera {
        fx: 10.0,
        fy: 10.0,
        cx: 3.5,
        cy: 2.5,
    };
    let depth_at = |x: usize, y: usize| {
        if (3..6).contains(&x) && (1..5).contains(&y) {
            2.0
        } else {
            3.0
        }
    };
    let png = |path: &Path, v: &[u8]| write_png(path, v, w, h, image::ExtendedColorType::L8);
    for f in 0..2 {
        let mut pm = Vec::new();
        let mut depth16 = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let p = cam.back_project(x as f64, y as f64, depth_at(x, y));
                pm.extend([p.x as f32, p.y as f32, p.z as f32]);
                depth16.push((depth_at(x, y) * 1000.0) as u16);
            }
        }
        std::fs::write(
            dir.join(format!("frames/pmap_{f:05}.npy")),
            encode_npy(&[h, w, 3], &pm),
        )
        .unwrap();
        let raw: Vec<u8> = depth16.iter().flat_map(|d| d.to_ne_bytes()).collect();
        write_png(
            &dir.join(format!("frames/depth_{f:05}.png")),
            &raw,
            w,
            h,
            image::ExtendedColorType::L16,
        );
        let mask = |pred: &dyn Fn(usize, usize) -> bool| -> Vec<u8> {
            (0..w * h)
                .map(|i| if pred(i % w, i / w) { 255 } else { 0 })
                .collect()
        };
        png(
            &dir.join(format!("masks/box_{f:05}.png")),
            &mask(&|x, y| (3..6).contains(&x) && (1..5).contains(&y)),
        );
        png(
            &dir.join(format!("masks/lid_{f:05}.png")),
            &mask(&|x, y| (3..6).contains(&x) && y == 1),
        );
        png(
            &dir.join(format!("masks/person_{f:05}.png")),
            &mask(&|x, _| x < 2),
        );
    }
    std::fs::write(
        dir.join("scene.json"),
        serde_json::json!({
            "hoipage_bundle": 1, "frame_count": 2, "fps": 8.0, "image_size": [w, h], "pag": "pag.json",
            "camera": {"intrinsics": [[10.0, 0.0, 3.5], [0.0, 10.0, 2.5], [0.0, 0.0, 1.0]]},
            "objects": [{"name": "box", "mesh": "box.obj", "parts": {"from": "names"}}],
            "humans": [{"name": "person 1", "body_model": {"kind": "hoipage-body"}, "motion": "m.npz"}],
            "observations": {
                "point_maps": {"path": "frames/pmap_{frame:05}.npy"},
                "masks": {"objects": {"box": "masks/box_{frame:05}.png"},
                          "parts": {"box": {"lid": "masks/lid_{frame:05}.png"}},
                          "humans": {"person 1": "masks/person_{frame:05}.png"}}
            }
        })
        .to_string(),
    )
    .unwrap();
}

fn edit(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join("scene.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(p, v.to_string()).unwrap();
}

/// Swaps a manifest's point maps for 16-bit millimetre depth PNGs at `template`.
fn use_depth(obs: &mut serde_json::Map<String, serde_json::Value>, template: &str) {
    obs.remove("point_maps");
    obs.insert(
        "depth".into(),
        serde_json::json!({"path": template, "format": "png16_mm"}),
    );
}

fn lifted(dir: &Path, name: &str) -> bundle::npy::Npz {
    bundle::npy::Npz::read(&dir.join(format!("observed/{name}.npz"))).unwrap()
}

#[test]
fn a_hand_written_bundle_lifts_from_point_maps_and_from_depth_to_the_same_sets() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("tiny");
    tiny_bundle(&d);
    run(&[
        "lift",
        arg(&d),
        "-q",
        "--depth-window",
        "0",
        "--points",
        "0",
    ]);
    let a = lifted(&d, "box");
    let pts = a.f64("points", &[None, Some(3)]).unwrap().1;
    let part = a.i64("points_part", &[None]).unwrap().1;
    let in_obj = a.i64("points_in_object", &[None]).unwrap().1;
    let pix = a.f64("pixels", &[None, Some(2)]).unwrap().1;
    // The box is 3×4 pixels; the 3×3 erosion keeps its inner column (x = 4, y = 2..3), whose
    // windows stay on the box: 2 points per frame at 2 m. The lid row's eroded mask is empty, so
    // its un-eroded 3 pixels are used, and the depth-edge test cuts them (their windows reach
    // the wall at 3 m).
    assert_eq!(pix.len() / 2, 2 * 12, "all box mask pixels, both frames");
    assert_eq!(pts.len() / 3, 4);
    assert!(pts.chunks(3).all(|p| (p[2] - 2.0).abs() < 1e-6));
    assert!(part.iter().all(|&p| p == -1) && in_obj.iter().all(|&f| f == 1));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("lift_report.json")).unwrap())
            .unwrap();
    let boxr = report["targets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "box")
        .unwrap()
        .clone();
    assert_eq!(boxr["parts"]["lid"], serde_json::json!([0, 0]), "{boxr}");
    assert!(
        boxr["suspicious"]
            .to_string()
            .contains("part \\\"body\\\" has no mask"),
        "{boxr}"
    );

    // Without erosion and with the edge test relaxed, all 12 box pixels per frame lift, the lid
    // row is labelled, and point maps and 16-bit millimetre depth give the same points.
    run(&[
        "lift",
        arg(&d),
        "-q",
        "--depth-window",
        "0",
        "--points",
        "0",
        "--no-erode",
        "--edge-rtol",
        "10",
    ]);
    let a = lifted(&d, "box");
    let pts_a = a.f64("points", &[None, Some(3)]).unwrap().1;
    let part = a.i64("points_part", &[None]).unwrap().1;
    assert_eq!(pts_a.len() / 3, 24);
    assert_eq!(
        part.iter().filter(|&&p| p == 0).count(),
        6,
        "the lid row: 3 pixels × 2 frames"
    );
    assert!(pts_a.chunks(3).all(|p| (p[2] - 2.0).abs() < 1e-6));
    let person = lifted(&d, "person_1");
    assert_eq!(
        person.f64("points", &[None, Some(3)]).unwrap().1.len() / 3,
        2 * 12
    );
    edit(&d, |m| {
        let obs = m["observations"].as_object_mut().unwrap();
        obs.remove("objects");
        obs.remove("humans");
        use_depth(obs, "frames/depth_{frame:05}.png");
    });
    run(&[
        "lift",
        arg(&d),
        "-q",
        "--depth-window",
        "0",
        "--points",
        "0",
        "--no-erode",
        "--edge-rtol",
        "10",
    ]);
    let pts_b = lifted(&d, "box").f64("points", &[None, Some(3)]).unwrap().1;
    assert_eq!(pts_a.len(), pts_b.len());
    let worst = pts_a
        .iter()
        .zip(&pts_b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-3,
        "point maps and millimetre depth differ by {worst} m"
    );
}

#[test]
fn bad_raw_input_names_the_file_and_the_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let fail = |d: &Path| -> String {
        let (_, err, code) = hoipage(&["lift", arg(d), "-q"]);
        assert_ne!(code, 0, "lift should fail");
        assert!(!d.join("observed").exists(), "nothing written: {err}");
        err
    };
    // A mask of the wrong size.
    let d = tmp.path().join("size");
    tiny_bundle(&d);
    write_png(
        &d.join("masks/lid_00001.png"),
        &[0u8; 20],
        5,
        4,
        image::ExtendedColorType::L8,
    );
    let err = fail(&d);
    assert!(
        err.contains("lid_00001.png")
            && err.contains("frame 1")
            && err.contains("5×4")
            && err.contains("8×6"),
        "{err}"
    );
    // A point map without one valid pixel.
    let d = tmp.path().join("invalid");
    tiny_bundle(&d);
    std::fs::write(
        d.join("frames/pmap_00000.npy"),
        encode_npy(&[6, 8, 3], &[f32::NAN; 144]),
    )
    .unwrap();
    let err = fail(&d);
    assert!(
        err.contains("pmap_00000.npy") && err.contains("frame 0") && err.contains("no valid pixel"),
        "{err}"
    );
    // Depth without usable intrinsics.
    let d = tmp.path().join("intrinsics");
    tiny_bundle(&d);
    edit(&d, |m| {
        let obs = m["observations"].as_object_mut().unwrap();
        use_depth(obs, "frames/depth_{frame:05}.png");
        m["camera"] = serde_json::json!({"intrinsics": "camera/k.npy"});
    });
    let err = fail(&d);
    assert!(err.contains("k.npy"), "{err}");
    // A part the PAG does not have.
    let d = tmp.path().join("part");
    tiny_bundle(&d);
    edit(&d, |m| {
        m["observations"]["masks"]["parts"]["box"]["handle"] = "masks/lid_{frame:05}.png".into();
    });
    let err = fail(&d);
    assert!(
        err.contains("scene.json") && err.contains("\"handle\"") && err.contains("lid"),
        "{err}"
    );
    // A label value naming nothing.
    let d = tmp.path().join("labels");
    tiny_bundle(&d);
    edit(&d, |m| {
        let obs = m["observations"].as_object_mut().unwrap();
        obs.remove("masks");
        obs.insert(
            "label_masks".into(),
            serde_json::json!({"path": "masks/box_{frame:05}.png", "values": {"255": "crate"}}),
        );
    });
    let err = fail(&d);
    assert!(
        err.contains("label_masks.values.255") && err.contains("crate"),
        "{err}"
    );
    // A 16-bit depth PNG that is 8-bit.
    let d = tmp.path().join("depth8");
    tiny_bundle(&d);
    edit(&d, |m| {
        let obs = m["observations"].as_object_mut().unwrap();
        use_depth(obs, "masks/box_{frame:05}.png");
    });
    let err = fail(&d);
    assert!(
        err.contains("box_00000.png") && err.contains("16-bit"),
        "{err}"
    );
}
