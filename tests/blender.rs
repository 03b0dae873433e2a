//! The glTF export in a real client: Blender itself, headless (`blender -b`), set up by the
//! script `hoipage export --format blend-script` writes, measured by `tools/blender_check.py`.
//!
//! CI installs Debian's `blender` (tools/setup.sh). Where Blender is missing the test says so
//! loudly and passes, except under CI (`.ci/run` sets `HOIPAGE_REQUIRE_BLENDER`; a `CI`
//! variable counts too), where a missing Blender fails. `HOIPAGE_BLENDER` names another binary.

mod common;

use common::run;
use glam::{DMat3, DMat4, DVec3};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Blender's world from the bundle's internal OpenCV camera frame: glTF's `(x, −y, −z)`, then
/// Blender's import turns glTF's y up into z up, `(x, y, z) → (x, −z, y)`.
fn internal_to_blender() -> DMat3 {
    DMat3::from_cols(DVec3::X, DVec3::new(0.0, 0.0, -1.0), DVec3::Y)
}

/// glTF's axes into Blender's (what the importer does to every mesh and node).
fn gltf_to_blender() -> DMat3 {
    DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::new(0.0, -1.0, 0.0))
}

fn blender() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HOIPAGE_BLENDER") {
        return Some(PathBuf::from(p));
    }
    let out = Command::new("blender").arg("--version").output().ok()?;
    out.status.success().then(|| PathBuf::from("blender"))
}

/// One exported scene: the synthetic `scene` (its people as vertices when `as_vertices`),
/// fitted briefly, exported to glb (also kept for the glTF validator in tools/test.sh) and to
/// a blend script.
struct Exported {
    label: String,
    dir: PathBuf,
    rigged: bool,
}

fn export_scene(scene: &str, as_vertices: bool, dir: &Path) -> Exported {
    let label = if as_vertices {
        format!("{scene}-vertices")
    } else {
        scene.to_string()
    };
    let bundle_dir = dir.join("scene");
    let res = dir.join("res");
    let (b, r) = (bundle_dir.to_str().unwrap(), res.to_str().unwrap());
    run(&["synth", scene, "-o", b]);
    if as_vertices {
        common::people_as_vertices(&bundle_dir);
    }
    run(&[
        "optimize", b, "-o", r, "--steps", "3", "--init", "truth", "--quiet",
    ]);
    let glb = dir.join("scene.glb");
    run(&["export", r, "-o", glb.to_str().unwrap()]);
    run(&[
        "export",
        r,
        "--format",
        "blend-script",
        "-o",
        dir.join("scene.py").to_str().unwrap(),
    ]);
    run(&[
        "export",
        r,
        "--format",
        "obj",
        "-o",
        dir.join("frames").to_str().unwrap(),
    ]);
    let kept = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-exports");
    std::fs::create_dir_all(&kept).unwrap();
    std::fs::copy(&glb, kept.join(format!("blender-{label}.glb"))).unwrap();
    Exported {
        label,
        dir: dir.to_path_buf(),
        rigged: !as_vertices,
    }
}

/// Writes what Blender should show for an exported scene, runs Blender on it (the blend script,
/// then tools/blender_check.py) and returns its report.
fn measure_in_blender(blender: &Path, e: &Exported) -> serde_json::Value {
    let (dir, scene) = (&e.dir, e.label.as_str());
    let bundle_dir = dir.join("scene");
    let res = dir.join("res");
    let glb = dir.join("scene.glb");
    let script = dir.join("scene.py");

    let bundle = bundle::LoadedBundle::load(&bundle_dir, &bundle::LoadOptions::default()).unwrap();
    let (m, _) = bundle::read_result(&res).unwrap();
    let t = bundle.manifest.frame_count;
    let poses = bundle::load::read_poses(
        bundle::BundleFiles::on_disk(&res),
        &m.poses,
        1,
        t,
        &bundle.axes,
    )
    .unwrap();
    let frames = [0, t / 2, t - 1];
    let b = internal_to_blender();
    let c = gltf_to_blender();
    let mut objects = serde_json::Map::new();
    for (o, obj) in bundle.objects.iter().enumerate() {
        let mats: Vec<Vec<Vec<f64>>> = frames
            .iter()
            .map(|&f| {
                let p = &poses[o][f];
                // a Blender-local vertex is C·v; its world point is B·(R v + t)
                let m =
                    DMat4::from_mat3_translation(b * p.rotation * c.transpose(), b * p.translation);
                (0..4).map(|i| m.row(i).to_array().to_vec()).collect()
            })
            .collect();
        objects.insert(obj.name.clone(), mats.into());
    }
    let mut people = serde_json::Map::new();
    for h in &bundle.humans {
        let verts: Vec<Vec<f64>> = frames
            .iter()
            .map(|&f| {
                h.vertices[f * h.vertex_count..(f + 1) * h.vertex_count]
                    .iter()
                    .flat_map(|v| (b * *v).to_array())
                    .collect()
            })
            .collect();
        // a rig's mesh is "<person> mesh" under the armature "<person>"; a morph-target
        // person is one mesh named after the person
        let mesh_object = if e.rigged {
            format!("{} mesh", h.name)
        } else {
            h.name.clone()
        };
        people.insert(
            h.name.clone(),
            serde_json::json!({"mesh_object": mesh_object, "vertices": verts,
                "head_bone": "head", "foot_bone": "foot_l", "vertex_count": h.vertex_count}),
        );
    }
    // frame 0 of the OBJ sequence: every object's and person's points in Blender's world
    let mut obj_points = serde_json::Map::new();
    for (o, obj) in bundle.objects.iter().enumerate() {
        let p = &poses[o][0];
        let pts: Vec<f64> = obj
            .mesh
            .positions()
            .iter()
            .flat_map(|v| (b * (p.rotation * v.as_dvec3() + p.translation)).to_array())
            .collect();
        obj_points.insert(obj.name.clone(), pts.into());
    }
    for h in &bundle.humans {
        let pts: Vec<f64> = h.vertices[..h.vertex_count]
            .iter()
            .flat_map(|v| (b * *v).to_array())
            .collect();
        obj_points.insert(h.name.clone(), pts.into());
    }
    let obj_frame = dir.join("frames/frame_00000.obj");
    let expected = dir.join("expected.json");
    let report = dir.join("report.json");
    std::fs::write(
        &expected,
        serde_json::to_vec(&serde_json::json!({"frames": frames, "objects": objects,
            "people": people, "obj_frame": obj_frame, "obj_points": obj_points}))
        .unwrap(),
    )
    .unwrap();
    let check = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/blender_check.py");
    let out = Command::new(blender)
        .args(["-b", "--factory-startup", "--python"])
        .arg(&script)
        .arg("--python")
        .arg(&check)
        .args(["--python-exit-code", "1", "--"])
        .arg(&glb)
        .arg(&expected)
        .arg(&report)
        .output()
        .expect("blender runs");
    assert!(
        out.status.success() && report.exists(),
        "blender failed on {scene}:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let mut report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    report["rigged"] = e.rigged.into();
    report["expected_fps"] = bundle.manifest.fps.into();
    report["expected_frames"] = t.into();
    report["expected_size"] = serde_json::json!(bundle.manifest.image_size);
    report["people_vertex_counts"] = bundle
        .humans
        .iter()
        .map(|h| (h.name.clone(), h.vertex_count.into()))
        .collect::<serde_json::Map<_, _>>()
        .into();
    report
}

fn check_report(scene: &str, r: &serde_json::Value) {
    let s = &r["scene"];
    let fps = r["expected_fps"].as_f64().unwrap();
    let frames = r["expected_frames"].as_u64().unwrap();
    // the blend script's settings
    // (Blender keeps fps_base in single precision)
    assert!(
        (s["fps"].as_f64().unwrap() / fps - 1.0).abs() < 1e-6,
        "{scene}: fps {s}"
    );
    assert_eq!(s["frame_start"], 0, "{scene}");
    assert_eq!(s["frame_end"].as_u64().unwrap(), frames - 1, "{scene}");
    assert_eq!(s["camera"], "video camera", "{scene}");
    assert_eq!(s["resolution"], r["expected_size"], "{scene}");
    assert_eq!(s["resolution_percentage"], 100, "{scene}");
    // the file's own metadata, read by the importer from the scene's extras
    let x = &s["extras"];
    assert!(
        (x["fps"].as_f64().unwrap() - fps).abs() < 1e-12,
        "{scene}: {x}"
    );
    assert_eq!(x["frame_count"].as_u64().unwrap(), frames, "{scene}: {x}");
    assert_eq!(x["image_size"], r["expected_size"], "{scene}: {x}");

    let objects = r["objects"].as_object().unwrap();
    assert!(!objects.is_empty());
    for (name, rows) in objects {
        for row in rows.as_array().unwrap() {
            let dt = row["translation_m"].as_f64().unwrap();
            let dr = row["rotation_deg"].as_f64().unwrap();
            assert!(dt < 1e-4 && dr < 1e-3, "{scene}: {name} at {row}");
        }
        let mesh = &r["meshes"][name];
        assert_eq!(mesh["custom_normals"], true, "{scene}: {name}: {mesh}");
        assert_eq!(
            mesh["materials"],
            serde_json::json!([format!("{name} material")]),
            "{scene}"
        );
    }
    // frame 0 of the OBJ sequence, imported with Blender's default axes: upright and in place
    let obj = r["obj"].as_object().unwrap();
    assert!(!obj.is_empty());
    for (name, g) in obj {
        assert_eq!(g["found"], true, "{scene}: OBJ group {name}: {g}");
        let d = g["worst_point_m"].as_f64().unwrap();
        assert!(d < 1e-5, "{scene}: OBJ group {name} is {d} m off: {g}");
        assert_eq!(g["smooth_faces"], g["faces"], "{scene}: OBJ group {name}");
    }
    let people = r["people"].as_object().unwrap();
    assert!(!people.is_empty());
    for (name, p) in people {
        // every vertex imported, in hoipage's order, and skinned onto hoipage's to 0.1 mm
        assert_eq!(
            p["vertex_count"], r["people_vertex_counts"][name],
            "{scene}: {name}"
        );
        for row in p["frames"].as_array().unwrap() {
            assert_eq!(row["compared"], p["vertex_count"], "{scene}: {name}");
            let d = row["worst_vertex_m"].as_f64().unwrap();
            assert!(d < 1e-4, "{scene}: {name} at {row}");
        }
        let mesh_name = if r["rigged"] == true {
            format!("{name} mesh")
        } else {
            assert!(p.get("rest_head_z").is_none(), "{scene}: {name} has a rig");
            name.clone()
        };
        let mesh = &r["meshes"][&mesh_name];
        // shaded smooth: every face of the person
        assert_eq!(
            mesh["smooth_faces"], mesh["faces"],
            "{scene}: {name}: {mesh}"
        );
        assert_eq!(mesh["custom_normals"], true, "{scene}: {name}: {mesh}");
        assert_eq!(
            mesh["materials"],
            serde_json::json!([format!("{name} skin")]),
            "{scene}"
        );
        if r["rigged"] != true {
            continue;
        }
        // the rig stands upright in its rest pose (Blender: z up), head well above the feet
        let (head, foot) = (
            p["rest_head_z"].as_f64().unwrap(),
            p["rest_foot_z"].as_f64().unwrap(),
        );
        assert!(
            head - foot > 1.2,
            "{scene}: {name}: rest head {head} m, foot {foot} m"
        );
        let bones: Vec<&str> = p["bones"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_str().unwrap())
            .collect();
        assert_eq!(
            bones[..3],
            ["root", "pelvis", "spine_01"],
            "{scene}: {name}"
        );
    }
}

#[test]
fn blender_imports_the_export_upright_smooth_timed_and_where_hoipage_put_it() {
    let tmp = tempfile::tempdir().unwrap();
    // Two skinned people and a box at 8 fps; the same people as per-frame vertices (morph
    // targets); one person and a suitcase at ~49.8 fps (a rate Blender shows only through
    // fps_base, so the script moves the keys onto whole frames).
    let exported: Vec<Exported> = [
        ("box-carry-two", false),
        ("box-carry-two", true),
        ("suitcase-turn-long", false),
    ]
    .iter()
    .enumerate()
    .map(|(i, (scene, as_vertices))| {
        let dir = tmp.path().join(i.to_string());
        std::fs::create_dir_all(&dir).unwrap();
        export_scene(scene, *as_vertices, &dir)
    })
    .collect();
    let Some(blender) = blender() else {
        assert!(
            std::env::var_os("CI").is_none()
                && std::env::var_os("HOIPAGE_REQUIRE_BLENDER").is_none(),
            "Blender is not installed, and CI must run this test: tools/setup.sh installs it"
        );
        eprintln!(
            "\n\n*** SKIPPED: Blender is not installed, so the export is not checked in a real \
             client. Install it (Debian: apt-get install blender) to run this test. ***\n"
        );
        return;
    };
    for e in &exported {
        let report = measure_in_blender(&blender, e);
        eprintln!("{}: {}", e.label, summary(&report));
        check_report(&e.label, &report);
        if e.label == "suitcase-turn-long" {
            assert_ne!(
                report["scene"]["fps_integer"].as_f64().unwrap(),
                report["expected_fps"].as_f64().unwrap(),
                "this scene's rate should not be whole"
            );
        }
    }
}

/// The worst errors of a report, for the test's output.
fn summary(r: &serde_json::Value) -> String {
    let worst = |rows: &serde_json::Value, key: &str| {
        rows.as_array()
            .into_iter()
            .flatten()
            .filter_map(|x| x[key].as_f64())
            .fold(0.0f64, f64::max)
    };
    let mut s = String::new();
    for (name, rows) in r["objects"].as_object().into_iter().flatten() {
        s += &format!(
            "{name}: {:.2e} m, {:.2e} deg; ",
            worst(rows, "translation_m"),
            worst(rows, "rotation_deg")
        );
    }
    for (name, g) in r["obj"].as_object().into_iter().flatten() {
        s += &format!(
            "OBJ {name}: {:.1e} m; ",
            g["worst_point_m"].as_f64().unwrap_or(f64::NAN)
        );
    }
    for (name, p) in r["people"].as_object().into_iter().flatten() {
        s += &format!(
            "{name}: worst vertex {:.2e} m",
            worst(&p["frames"], "worst_vertex_m")
        );
        if let (Some(head), Some(foot)) = (p["rest_head_z"].as_f64(), p["rest_foot_z"].as_f64()) {
            s += &format!(", rest pose head at z {head:.2} m, foot at {foot:.2} m");
        }
        s += "; ";
    }
    s
}
