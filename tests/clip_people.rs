//! People in a bundle as a body model playing a built-in clip (docs/bundle.md §4): where they
//! stand, which way they face and how fast they move, in any declared axes.

mod common;

use bundle::{LoadOptions, LoadedBundle};
use common::{SceneOptions, write_scene};
use glam::DVec3;
use std::path::Path;

fn with_person(dir: &Path, axes: Option<&str>, motion: serde_json::Value) {
    let path = dir.join("scene.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["humans"][0] = serde_json::json!({
        "name": "person 1", "body_model": {"kind": "hoipage-body"}, "motion": motion,
    });
    if let Some(a) = axes {
        m["axes"] = a.into();
    }
    // The scene's observed people were made for its point blob, not for this body.
    if let Some(o) = m["observations"].as_object_mut() {
        o.remove("humans");
    }
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

fn load(dir: &Path) -> Result<LoadedBundle, String> {
    LoadedBundle::load(dir, &LoadOptions::default()).map_err(|e| e.to_string())
}

/// Frame `t`'s vertices of person 0, internal OpenCV axes.
fn frame(b: &LoadedBundle, t: usize) -> &[DVec3] {
    let h = &b.humans[0];
    &h.vertices[t * h.vertex_count..(t + 1) * h.vertex_count]
}

fn centre(v: &[DVec3]) -> DVec3 {
    v.iter().copied().sum::<DVec3>() / v.len() as f64
}

#[test]
fn a_clip_person_stands_at_its_start_faces_its_heading_and_keeps_its_speed() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = SceneOptions::default();
    let walk = |name: &str, heading: f64| {
        let dir = write_scene(&tmp.path().join(name), &opts);
        with_person(
            &dir,
            None,
            serde_json::json!({"clip": "walk", "start": [0.2, 1.0, 4.0], "heading_deg": heading}),
        );
        load(&dir).unwrap()
    };
    let b = walk("walk", 0.0);
    let (fps, t_last) = (b.manifest.fps, b.manifest.frame_count - 1);
    let first = frame(&b, 0);
    // The soles on the floor through `start` (OpenCV: y down, so the lowest point has the
    // largest y), the pelvis above it.
    let floor = first.iter().map(|v| v.y).fold(f64::NEG_INFINITY, f64::max);
    assert!((floor - 1.0).abs() < 1e-6, "the soles are at y = {floor}");
    let m = b.humans[0].motion.as_ref().unwrap();
    let body = bundle::body::Body::shipped();
    let pelvis = body.model.shape(&[]).joints[body.skeleton.smplx_root()] + m.transl[0];
    assert!(
        (pelvis.x - 0.2).abs() < 1e-9 && (pelvis.z - 4.0).abs() < 1e-9,
        "{pelvis}"
    );
    assert!(
        pelvis.y < 0.3 && pelvis.y > 0.0,
        "the pelvis is at y = {}",
        pelvis.y
    );
    // Heading 0: the person faces the camera and walks towards it at the clip's 0.7 m/s.
    let moved = centre(frame(&b, t_last)) - centre(first);
    let speed = moved.length() / (t_last as f64 / fps);
    assert!(
        moved.z < 0.0 && moved.x.abs() < 0.1 * moved.length(),
        "{moved}"
    );
    assert!((speed - 0.7).abs() < 0.07, "walks at {speed} m/s");
    // Heading 90°: right-handed about up, the person walks towards image right.
    let b90 = walk("walk90", 90.0);
    let moved = centre(frame(&b90, t_last)) - centre(frame(&b90, 0));
    assert!(
        moved.x > 0.0 && moved.z.abs() < 0.1 * moved.length(),
        "{moved}"
    );

    // The same person in OpenGL axes, `start` written in them: the same internal vertices.
    let dir = write_scene(&tmp.path().join("gl"), &opts);
    with_person(
        &dir,
        Some("opengl"),
        serde_json::json!({"clip": "walk", "start": [0.2, -1.0, -4.0]}),
    );
    let gl = load(&dir).unwrap();
    let err = gl.humans[0]
        .vertices
        .iter()
        .zip(&b.humans[0].vertices)
        .map(|(a, c)| (*a - *c).length())
        .fold(0.0, f64::max);
    assert!(err < 1e-6, "the OpenGL bundle's person is {err} m off");
}

#[test]
fn a_turning_clip_faces_along_its_curve() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_scene(&tmp.path().join("turn"), &SceneOptions::default());
    with_person(
        &dir,
        None,
        serde_json::json!({"clip": "walk", "start": [0.0, 1.0, 4.0], "heading_deg": 90, "turn_deg": 90}),
    );
    let b = load(&dir).unwrap();
    let m = b.humans[0].motion.as_ref().unwrap();
    let t = m.frame_count() - 1;
    // The body turns 90° about up over the clip: right-handed about −y in OpenCV axes.
    let turn = glam::DMat3::from_quat(glam::DQuat::from_scaled_axis(m.global_orient[t]))
        * glam::DMat3::from_quat(glam::DQuat::from_scaled_axis(m.global_orient[0])).transpose();
    // (The gait's own pelvis twist adds a few degrees either way.)
    let (axis, angle) = glam::DQuat::from_mat3(&turn).to_axis_angle();
    assert!(
        (axis - -DVec3::Y).length() < 0.05 && (angle.to_degrees() - 90.0).abs() < 5.0,
        "turned {}° about {axis}",
        angle.to_degrees()
    );
    // Frame t is the straight walk turned by 90° · t/(T − 1) about the start: it sets off
    // towards image right and ends where the straight walk would, turned away from the camera
    // (Ry(−90°): +x → +z).
    let moved = centre(frame(&b, t)) - centre(frame(&b, 0));
    // (The scene has 12 frames: by frame 2 the person has turned 16°.)
    let first = centre(frame(&b, 2)) - centre(frame(&b, 0));
    assert!(first.x > 2.0 * first.z.abs(), "sets off {first}");
    assert!(
        moved.z > 0.5 && moved.x.abs() < 0.2 * moved.z,
        "ends {moved} from the start"
    );
}

#[test]
fn a_one_frame_bundle_gets_one_frame_of_its_clip() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = SceneOptions {
        frames: 1,
        ..SceneOptions::default()
    };
    let dir = write_scene(&tmp.path().join("one"), &opts);
    with_person(
        &dir,
        None,
        serde_json::json!({"clip": "sit", "start": [0, 1, 4]}),
    );
    let b = load(&dir).unwrap();
    assert_eq!(b.humans[0].vertices.len(), b.humans[0].vertex_count);
    assert_eq!(b.humans[0].motion.as_ref().unwrap().frame_count(), 1);
}

#[test]
fn a_bad_clip_is_refused_by_key() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, motion, says) in [
        (
            "unknown",
            serde_json::json!({"clip": "dance", "start": [0, 1, 4]}),
            vec!["humans[0].motion.clip", "\"dance\"", "walk, stand-hold"],
        ),
        (
            "no-start",
            serde_json::json!({"clip": "walk"}),
            vec!["scene.json", "start"],
        ),
        (
            "number",
            serde_json::json!(5),
            vec!["scene.json", "motion .npz or a clip"],
        ),
    ] {
        let dir = write_scene(&tmp.path().join(name), &SceneOptions::default());
        with_person(&dir, None, motion);
        let err = load(&dir).unwrap_err();
        for s in says {
            assert!(err.contains(s), "{name}: {err}");
        }
    }
}
