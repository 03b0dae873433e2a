//! The object geometry conventions of docs/bundle.md §3 and §7: poses act on mesh coordinates
//! after `scale`; a yaw turns an object that stands on its `up` axis and faces the camera with
//! its `forward` axis, whatever axes its file uses; `points` and `sdf` given in the wrong units
//! are refused by name.

mod common;

use bundle::npy::encode_npy;
use bundle::{LoadOptions, LoadedBundle};
use common::{SceneOptions, write_scene};
use glam::{DMat3, DVec3};
use std::path::Path;

fn edit_manifest(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("scene.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    f(&mut m);
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// Rewrites the object's OBJ with every vertex mapped by `map`.
fn remap_mesh(dir: &Path, map: impl Fn(DVec3) -> DVec3) {
    let path = dir.join("objects/suitcase.obj");
    let text = std::fs::read_to_string(&path).unwrap();
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.first() == Some(&"v") {
                let p: Vec<f64> = f[1..4].iter().map(|x| x.parse().unwrap()).collect();
                let q = map(DVec3::new(p[0], p[1], p[2]));
                format!("v {} {} {}", q.x, q.y, q.z)
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&path, out.join("\n") + "\n").unwrap();
}

fn load(dir: &Path) -> Result<LoadedBundle, String> {
    LoadedBundle::load(dir, &LoadOptions::default()).map_err(|e| e.to_string())
}

fn first_rotation(dir: &Path, yaw: f64) -> DMat3 {
    let b = load(dir).unwrap();
    optim::from_bundle::initial_rotations(&b, &[yaw])
        .unwrap()
        .rotations[0][0]
}

#[test]
fn a_yaw_places_an_object_the_same_whatever_axes_its_file_uses() {
    let tmp = tempfile::tempdir().unwrap();
    let original = write_scene(&tmp.path().join("a"), &SceneOptions::default());
    // The scene's box is stored upright in OpenCV axes (up −y, facing the camera with −z): no
    // turn at yaw 0, and yaw θ is Ry(−θ), right-handed about up (−y).
    assert!(first_rotation(&original, 0.0).abs_diff_eq(DMat3::IDENTITY, 1e-12));
    let r30 = first_rotation(&original, 30.0);
    assert!(r30.abs_diff_eq(DMat3::from_rotation_y((-30f64).to_radians()), 1e-12));

    // The same box written z-up (Blender's axes): q = Q·p with Q taking −y to +z and −z to −y.
    // With "up": "+z" and the default forward (−y) the world sees the same box at every yaw.
    let q = DMat3::from_rotation_x((-90f64).to_radians());
    assert!((q * -DVec3::Y - DVec3::Z).length() < 1e-12);
    assert!((q * -DVec3::Z - -DVec3::Y).length() < 1e-12);
    for (name, up, forward) in [("z-up", "+z", None), ("z-up-explicit", "+z", Some("-y"))] {
        let dir = write_scene(&tmp.path().join(name), &SceneOptions::default());
        remap_mesh(&dir, |p| q * p);
        edit_manifest(&dir, |m| {
            m["objects"][0]["up"] = up.into();
            if let Some(f) = forward {
                m["objects"][0]["forward"] = f.into();
            }
        });
        for yaw in [0.0, 30.0, 200.0] {
            let moved = first_rotation(&dir, yaw) * q;
            let want = first_rotation(&original, yaw);
            assert!(
                moved.abs_diff_eq(want, 1e-9),
                "{name} at yaw {yaw}: {moved} against {want}"
            );
        }
    }

    // A y-up glTF-style file (front +z): at yaw 0 its front faces the camera (world −z), and at
    // yaw 90° image right (+x).
    let dir = write_scene(&tmp.path().join("y-up"), &SceneOptions::default());
    let flip = DMat3::from_rotation_x(std::f64::consts::PI);
    remap_mesh(&dir, |p| flip * p);
    edit_manifest(&dir, |m| m["objects"][0]["up"] = "+y".into());
    let r0 = first_rotation(&dir, 0.0);
    assert!((r0 * DVec3::Z - -DVec3::Z).length() < 1e-12);
    assert!((r0 * DVec3::Y - -DVec3::Y).length() < 1e-12);
    let r90 = first_rotation(&dir, 90.0);
    assert!((r90 * DVec3::Z - DVec3::X).length() < 1e-12);
}

#[test]
fn a_forward_axis_along_up_or_unknown_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    for (forward, says) in [("-y", "perpendicular"), ("sideways", "expected one of")] {
        let dir = write_scene(&tmp.path().join(forward), &SceneOptions::default());
        edit_manifest(&dir, |m| m["objects"][0]["forward"] = forward.into());
        let err = load(&dir).unwrap_err();
        assert!(
            err.contains("scene.json") && err.contains("objects[0].forward") && err.contains(says),
            "{err}"
        );
    }
}

#[test]
fn points_and_sdf_in_the_wrong_units_are_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    // The mesh in centimetres, with "scale": 0.01.
    let cm = |dir: &Path| {
        remap_mesh(dir, |p| p * 100.0);
        edit_manifest(dir, |m| m["objects"][0]["scale"] = 0.01.into());
    };
    let mesh_vertices = |dir: &Path| -> Vec<f64> {
        std::fs::read_to_string(dir.join("objects/suitcase.obj"))
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("v "))
            .flat_map(|l| {
                l.split_whitespace()
                    .skip(1)
                    .map(|x| x.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let with_points = |dir: &Path, factor: f64| {
        let v: Vec<f64> = mesh_vertices(dir).iter().map(|x| x * factor).collect();
        std::fs::write(
            dir.join("objects/points.npy"),
            encode_npy(&[v.len() / 3, 3], &v),
        )
        .unwrap();
        edit_manifest(dir, |m| {
            m["objects"][0]["points"] = serde_json::json!({"positions": "objects/points.npy"});
        });
    };

    // Points in the file's units (centimetres) load; the same points in metres do not.
    let good = write_scene(&tmp.path().join("good"), &SceneOptions::default());
    cm(&good);
    with_points(&good, 1.0);
    let b = load(&good).unwrap();
    let extent = b.objects[0]
        .points
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
    assert!(extent > 0.2 && extent < 0.5, "points span {extent} m");

    let bad = write_scene(&tmp.path().join("metres"), &SceneOptions::default());
    cm(&bad);
    with_points(&bad, 0.01);
    let err = load(&bad).unwrap_err();
    assert!(
        err.contains("objects[0].points") && err.contains("before scale"),
        "{err}"
    );

    // An SDF box in the file's units (centimetres) instead of metres.
    let sdf = write_scene(&tmp.path().join("sdf"), &SceneOptions::default());
    cm(&sdf);
    let n = 4usize;
    let values = vec![0.1f32; n * n * n];
    std::fs::write(sdf.join("objects/sdf.npy"), encode_npy(&[n, n, n], &values)).unwrap();
    edit_manifest(&sdf, |m| {
        m["objects"][0]["sdf"] = serde_json::json!({
            "path": "objects/sdf.npy", "min": [-0.003, -0.004, -0.002], "max": [0.003, 0.004, 0.002]
        });
    });
    let err = load(&sdf).unwrap_err();
    assert!(
        err.contains("objects[0].sdf") && err.contains("metres"),
        "{err}"
    );
}
