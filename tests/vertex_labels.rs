//! Part labels given per vertex of the mesh file (docs/bundle.md §3, `"from": "vertex_labels"`),
//! in a bundle and through `hoipage segment --from-vertex-labels`.

mod common;

use bundle::npy::encode_npy;
use bundle::{LoadOptions, LoadedBundle};
use common::{SceneOptions, arg, hoipage, write_scene};
use std::path::Path;

/// The file vertex indices (0-based, `v` order) of each `o` group of an OBJ.
fn vertices_by_group(obj: &Path) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for line in std::fs::read_to_string(obj).unwrap().lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.first() {
            Some(&"o") => groups.push((f[1].to_string(), Vec::new())),
            Some(&"f") => {
                let g = &mut groups.last_mut().unwrap().1;
                for v in &f[1..] {
                    let i: usize = v.split('/').next().unwrap().parse().unwrap();
                    if !g.contains(&(i - 1)) {
                        g.push(i - 1);
                    }
                }
            }
            _ => {}
        }
    }
    groups
}

fn set_parts(dir: &Path, parts: serde_json::Value) {
    let path = dir.join("scene.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["objects"][0]["parts"] = parts;
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

fn face_parts(dir: &Path) -> Result<Vec<i32>, String> {
    LoadedBundle::load(dir, &LoadOptions::default())
        .map(|b| b.objects[0].face_part.clone().unwrap())
        .map_err(|e| e.to_string())
}

#[test]
fn vertex_labels_give_the_faces_the_group_names_give() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let by_names = face_parts(&dir).unwrap();
    assert!(by_names.contains(&0) && by_names.contains(&1));
    let groups = vertices_by_group(&dir.join("objects/suitcase.obj"));
    let vertex_count: usize = groups.iter().map(|(_, v)| v.len()).sum();

    // PHOSA's JSON layout, parts in another order than the PAG's.
    let json: serde_json::Map<String, serde_json::Value> = groups
        .iter()
        .rev()
        .map(|(name, v)| (name.clone(), serde_json::json!(v)))
        .collect();
    std::fs::write(
        dir.join("objects/labels.json"),
        serde_json::to_string(&json).unwrap(),
    )
    .unwrap();
    set_parts(
        &dir,
        serde_json::json!({"from": "vertex_labels", "labels": "objects/labels.json"}),
    );
    assert_eq!(face_parts(&dir).unwrap(), by_names);

    // The .npy form with its part names.
    let mut labels = vec![-1i64; vertex_count];
    for (k, (_, v)) in groups.iter().enumerate() {
        for &i in v {
            labels[i] = k as i64;
        }
    }
    std::fs::write(
        dir.join("objects/labels.npy"),
        encode_npy(&[vertex_count], &labels),
    )
    .unwrap();
    let names: Vec<&str> = groups.iter().map(|(n, _)| n.as_str()).collect();
    set_parts(
        &dir,
        serde_json::json!({"from": "vertex_labels", "labels": "objects/labels.npy", "parts": names}),
    );
    assert_eq!(face_parts(&dir).unwrap(), by_names);

    // An index past the file's vertices is refused, naming the file and the part.
    let mut bad = json.clone();
    bad["handle"] = serde_json::json!([0, vertex_count + 3]);
    std::fs::write(
        dir.join("objects/labels.json"),
        serde_json::to_string(&bad).unwrap(),
    )
    .unwrap();
    set_parts(
        &dir,
        serde_json::json!({"from": "vertex_labels", "labels": "objects/labels.json"}),
    );
    let err = face_parts(&dir).unwrap_err();
    assert!(
        err.contains("labels.json") && err.contains("\"handle\"") && err.contains("vertices"),
        "{err}"
    );
}

#[test]
fn segment_labels_points_from_vertex_labels() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let mesh = dir.join("objects/suitcase.obj");
    let groups = vertices_by_group(&mesh);
    let json: serde_json::Map<String, serde_json::Value> = groups
        .iter()
        .map(|(name, v)| (name.clone(), serde_json::json!(v)))
        .collect();
    let labels = tmp.path().join("labels.json");
    std::fs::write(&labels, serde_json::to_string(&json).unwrap()).unwrap();
    let out = tmp.path().join("out");
    let (_, stderr, code) = hoipage(&[
        "segment",
        arg(&mesh),
        "--from-vertex-labels",
        arg(&labels),
        "--samples",
        "2000",
        "-o",
        arg(&out),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("labels.json")).unwrap()).unwrap();
    assert_eq!(summary["parts"], serde_json::json!(["body", "handle"]));
    let body = summary["counts"]["body"].as_u64().unwrap();
    let handle = summary["counts"]["handle"].as_u64().unwrap();
    assert_eq!(body + handle, 2000, "{summary}");
    assert_eq!(summary["unlabeled"], 0);
    // The handle box has 6.7 % of the area (0.054 of 0.814 m²); sampled
    // evenly, its share of the points is its share of the area.
    assert!(handle > 20 && handle < 200, "{summary}");

    // An .npy without --parts is refused with the reason.
    let npy = tmp.path().join("labels.npy");
    let n: usize = groups.iter().map(|(_, v)| v.len()).sum();
    std::fs::write(&npy, encode_npy(&[n], &vec![0i64; n])).unwrap();
    let (_, stderr, code) = hoipage(&[
        "segment",
        arg(&mesh),
        "--from-vertex-labels",
        arg(&npy),
        "-o",
        arg(&tmp.path().join("out2")),
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--parts"), "{stderr}");
    assert!(!tmp.path().join("out2").exists());
}
