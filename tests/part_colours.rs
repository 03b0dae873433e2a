//! Objects are drawn (viewer, render) and exported in their part colours whichever way the
//! bundle labels their parts: mesh names, face labels or labelled points.

mod common;

use common::{SceneOptions, write_scene};
use std::path::Path;

/// Rewrites the object's `parts` (and `points`) in the bundle's manifest.
fn relabel(dir: &Path, parts: serde_json::Value, points: Option<serde_json::Value>) {
    let path = dir.join("scene.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    m["objects"][0]["parts"] = parts;
    if let Some(p) = points {
        m["objects"][0]["points"] = p;
    }
    std::fs::write(&path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
}

/// The colour of every object triangle the viewer draws at frame 0.
fn drawn_colours(dir: &Path, part_colours: bool) -> Vec<[f32; 3]> {
    let scene = viewer::scene::ViewScene::load(&[dir.to_path_buf()]).unwrap();
    let opts = viewer::scene::ViewOptions {
        part_colours,
        ..viewer::scene::ViewOptions::default()
    };
    let (g, _) = scene.geometry(0, 0, &opts);
    let faces = scene.bundle.objects[0].mesh.triangles().len();
    g.triangles[..3 * faces]
        .chunks(3)
        .map(|v| v[0].colour)
        .collect()
}

#[test]
fn face_labels_and_point_labels_colour_objects_by_part() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let palette = body::parts::PART_PALETTE;
    // names: the reference
    let b = bundle::LoadedBundle::load(&dir, &bundle::LoadOptions::default()).unwrap();
    let obj = &b.objects[0];
    let by_names = obj.triangle_parts();
    assert!(by_names.iter().all(|&p| p >= 0));
    assert!(by_names.contains(&0) && by_names.contains(&1), "two parts");
    let want: Vec<[f32; 3]> = by_names.iter().map(|&p| palette[p as usize]).collect();
    assert_eq!(drawn_colours(&dir, true), want);
    // without part colours: one colour for the object
    let plain = drawn_colours(&dir, false);
    assert!(plain.iter().all(|c| *c == plain[0]));

    // the same parts as face labels, on a mesh whose groups no longer say anything
    let mesh_path = dir.join("objects/suitcase.obj");
    let text = std::fs::read_to_string(&mesh_path).unwrap();
    let anonymous: String = text
        .lines()
        .filter(|l| !l.starts_with("o ") && !l.starts_with("g "))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&mesh_path, anonymous).unwrap();
    let labels: Vec<i64> = by_names.iter().map(|&p| p as i64).collect();
    std::fs::write(
        dir.join("objects/faces.npy"),
        bundle::npy::encode_npy(&[labels.len()], &labels),
    )
    .unwrap();
    relabel(
        &dir,
        serde_json::json!({"from": "face_labels", "labels": "objects/faces.npy", "parts": obj.parts}),
        None,
    );
    assert_eq!(drawn_colours(&dir, true), want, "face labels");

    // as labelled points: each triangle takes its nearest labelled point's part
    let pos: Vec<f64> = obj.points.iter().flat_map(|p| p.to_array()).collect();
    let lab: Vec<i64> = obj.point_part.iter().map(|&p| p as i64).collect();
    std::fs::write(
        dir.join("objects/points.npy"),
        bundle::npy::encode_npy(&[obj.points.len(), 3], &pos),
    )
    .unwrap();
    std::fs::write(
        dir.join("objects/point_labels.npy"),
        bundle::npy::encode_npy(&[lab.len()], &lab),
    )
    .unwrap();
    relabel(
        &dir,
        serde_json::json!({"from": "point_labels"}),
        Some(serde_json::json!({"positions": "objects/points.npy",
            "labels": "objects/point_labels.npy", "parts": obj.parts})),
    );
    let got = drawn_colours(&dir, true);
    let same = got.iter().zip(&want).filter(|(a, b)| a == b).count();
    assert!(
        same * 10 >= want.len() * 9,
        "{same} of {} triangles in their part's colour",
        want.len()
    );
    // both parts show
    for p in [0usize, 1] {
        assert!(got.contains(&palette[p]), "part {p} not drawn");
    }
}
