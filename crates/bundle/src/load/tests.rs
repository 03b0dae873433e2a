//! Unit tests of the loaders on bundles held in memory: each loader reads its arrays through
//! [`BundleFiles`], so a test writes the arrays into a map instead of a folder.

use super::cameras::{load_cameras, read_similarities};
use super::graph::match_entries;
use super::humans::load_human;
use super::observations::{load_lifted, read_lifted_human};
use super::poses::read_poses;
use super::*;
use crate::manifest::{LiftedHumanSpec, LiftedObjectSpec};
use crate::npy::{NpzWriter, encode_npy};
use glam::DMat3;

const DIR: &str = "/nowhere/bundle";

/// A two-frame manifest with one object and one person, camera from `camera.npy`.
fn manifest() -> Manifest {
    serde_json::from_str(
        r#"{
            "hoipage_bundle": 1, "frame_count": 2, "fps": 30, "image_size": [64, 48],
            "pag": "pag.json",
            "camera": {"intrinsics": "camera.npy"},
            "objects": [{"name": "box", "mesh": "box.obj"}],
            "humans": [{"name": "person", "vertices": "verts.npy", "part_labels": "labels.npy"}],
            "observations": {}
        }"#,
    )
    .expect("a valid manifest")
}

fn files(map: &InMemoryFiles) -> BundleFiles<'_> {
    BundleFiles {
        dir: Path::new(DIR),
        in_memory: map,
    }
}

fn context<'a>(
    map: &'a InMemoryFiles,
    m: &'a Manifest,
    options: &'a LoadOptions,
) -> LoadContext<'a> {
    LoadContext {
        files: files(map),
        manifest_path: Path::new("/nowhere/bundle/scene.json"),
        manifest: m,
        axes: Axes::OPENCV,
        options,
    }
}

fn intrinsics(f: f64) -> [f64; 9] {
    [f, 0.0, 32.0, 0.0, f, 24.0, 0.0, 0.0, 1.0]
}

#[test]
fn cameras_come_from_memory_and_bad_shapes_name_the_file() {
    let m = manifest();
    let mut map = InMemoryFiles::new();
    let k: Vec<f64> = [intrinsics(50.0), intrinsics(60.0)].concat();
    map.insert("camera.npy".into(), encode_npy(&[2, 3, 3], &k));
    let mp = Path::new("/nowhere/bundle/scene.json");
    let cams = load_cameras(files(&map), mp, &m, 2).expect("two cameras");
    assert_eq!(cams.len(), 2);
    assert_eq!(
        cams[1].project(DVec3::new(0.0, 0.0, 1.0)).map(|p| p.x),
        Some(32.0)
    );
    assert_ne!(cams[0], cams[1]);

    map.insert("camera.npy".into(), encode_npy(&[1, 3, 3], &k[..9]));
    let e = load_cameras(files(&map), mp, &m, 2).expect_err("one frame short");
    assert!(e.file.ends_with("camera.npy"), "{e}");
    assert!(e.message.contains("shape"), "{e}");
}

#[test]
fn similarities_refuse_a_shear_and_name_the_frame() {
    let mut map = InMemoryFiles::new();
    let s = geom::rigid::join_rows(DMat3::from_diagonal(DVec3::splat(2.0)), DVec3::X);
    let mut shear = s;
    shear[1] = 0.5;
    map.insert(
        "align.npy".into(),
        encode_npy(&[2, 4, 4], &[s, shear].concat()),
    );
    let e = read_similarities(files(&map), "align.npy", 2).expect_err("frame 1 is sheared");
    assert!(e.message.contains("frame 1"), "{e}");
    map.insert("align.npy".into(), encode_npy(&[2, 4, 4], &[s, s].concat()));
    let a = read_similarities(files(&map), "align.npy", 2).expect("two similarities");
    assert!((a[1].scale - 2.0).abs() < 1e-12);
    assert_eq!(a[1].apply(DVec3::ZERO), DVec3::X);
}

#[test]
fn poses_round_trip_and_a_bad_bottom_row_names_object_and_frame() {
    let mut map = InMemoryFiles::new();
    let p = geom::Pose {
        rotation: geom::rigid::exp(DVec3::new(0.1, -0.4, 0.3)),
        translation: DVec3::new(0.5, -1.0, 2.0),
    };
    let rows = geom::rigid::join_rows(p.rotation, p.translation);
    map.insert(
        "gt.npy".into(),
        encode_npy(&[1, 2, 4, 4], &[rows, rows].concat()),
    );
    let poses = read_poses(files(&map), "gt.npy", 1, 2, &Axes::OPENCV).expect("poses");
    assert!((poses[0][1].rotation - p.rotation).abs_diff_eq(DMat3::ZERO, 1e-15));
    assert_eq!(poses[0][1].translation, p.translation);

    let mut bad = rows;
    bad[15] = 2.0;
    map.insert(
        "gt.npy".into(),
        encode_npy(&[1, 2, 4, 4], &[rows, bad].concat()),
    );
    let e = read_poses(files(&map), "gt.npy", 1, 2, &Axes::OPENCV).expect_err("bottom row");
    assert_eq!(e.key.as_deref(), Some("object 0, frame 1"), "{e}");
}

#[test]
fn a_person_from_vertex_arrays_and_an_unknown_body_code_is_refused() {
    let m = manifest();
    let options = LoadOptions::default();
    let mut map = InMemoryFiles::new();
    let verts: Vec<f64> = (0..2 * 3 * 3).map(|i| i as f64 * 0.1).collect();
    map.insert("verts.npy".into(), encode_npy(&[2, 3, 3], &verts));
    map.insert("labels.npy".into(), encode_npy(&[3], &[0i64, 12, 255]));
    let ctx = context(&map, &m, &options);
    let h = load_human(&ctx, 0, &m.humans[0]).expect("a person");
    assert_eq!((h.vertex_count, h.vertices.len()), (3, 6));
    assert_eq!(h.part_labels, vec![0, 12, 255]);
    assert!((h.vertices[4] - DVec3::new(1.2, 1.3, 1.4)).length() < 1e-12);

    map.insert("labels.npy".into(), encode_npy(&[3], &[0i64, 13, 255]));
    let ctx = context(&map, &m, &options);
    let e = load_human(&ctx, 0, &m.humans[0]).expect_err("code 13");
    assert!(e.message.contains("13"), "{e}");
    assert!(e.file.ends_with("labels.npy"), "{e}");

    map.insert("verts.npy".into(), encode_npy(&[2, 3, 3], &[1i64; 18]));
    let ctx = context(&map, &m, &options);
    let e = load_human(&ctx, 0, &m.humans[0]).expect_err("integer vertices");
    assert!(e.message.contains("expected floats"), "{e}");
}

/// A lifted `.npz` with `points` rows split over two frames as `offsets`.
fn lifted(points: &[[f64; 3]], offsets: &[i64], labels: &[i64]) -> Vec<u8> {
    let flat: Vec<f64> = points.iter().flatten().copied().collect();
    let mut z = NpzWriter::new();
    z.add("points", &[points.len(), 3], &flat)
        .add("points_offsets", &[offsets.len()], offsets)
        .add("pixels", &[1, 2], &[3.0f64, 4.0])
        .add("pixels_offsets", &[3], &[0i64, 1, 1])
        .add("points_part", &[labels.len()], labels);
    z.finish()
}

#[test]
fn lifted_objects_split_rows_by_frame_and_part() {
    let mut map = InMemoryFiles::new();
    let pts = [[0.0, 0.0, 1.0], [0.0, 0.1, 1.0], [0.2, 0.0, 1.0]];
    map.insert("obs.npz".into(), lifted(&pts, &[0, 2, 3], &[-1, 0, 0]));
    let spec = LiftedObjectSpec {
        path: "obs.npz".into(),
        parts: vec!["handle".into()],
    };
    let parts = ["body".to_string(), "handle".to_string()];
    let alignment = [Similarity::IDENTITY; 2];
    let frames =
        load_lifted(files(&map), &spec, &parts, 2, &Axes::OPENCV, &alignment).expect("frames");
    assert_eq!(frames[0].points.len(), 2);
    assert_eq!(frames[0].part_points[1], vec![DVec3::new(0.0, 0.1, 1.0)]);
    assert!(frames[0].part_points[0].is_empty());
    assert_eq!(frames[1].part_points[1], vec![DVec3::new(0.2, 0.0, 1.0)]);
    assert_eq!(frames[0].pixels.len(), 1);
    assert!(frames[1].pixels.is_empty());

    map.insert("obs.npz".into(), lifted(&pts, &[0, 2, 2], &[-1, 0, 0]));
    let e = load_lifted(files(&map), &spec, &parts, 2, &Axes::OPENCV, &alignment)
        .expect_err("offsets end short of the rows");
    assert_eq!(e.key.as_deref(), Some("points_offsets"), "{e}");

    map.insert("obs.npz".into(), lifted(&pts, &[0, 2, 3], &[-1, 0, 4]));
    let e = load_lifted(files(&map), &spec, &parts, 2, &Axes::OPENCV, &alignment)
        .expect_err("label 4 is no part");
    assert_eq!(e.key.as_deref(), Some("points_part"), "{e}");

    let bad = LiftedObjectSpec {
        path: "obs.npz".into(),
        parts: vec!["lid".into()],
    };
    let e = load_lifted(files(&map), &bad, &parts, 2, &Axes::OPENCV, &alignment)
        .expect_err("lid is not a PAG part");
    assert!(e.message.contains("lid"), "{e}");
}

#[test]
fn lifted_people_keep_the_point_map_frame() {
    let mut map = InMemoryFiles::new();
    let pts = [[0.0, 0.0, 1.0], [0.0, 0.1, 1.0], [0.2, 0.0, 1.0]];
    map.insert("person.npz".into(), lifted(&pts, &[0, 1, 3], &[-1, -1, -1]));
    let spec = LiftedHumanSpec {
        path: "person.npz".into(),
    };
    let obs = read_lifted_human(files(&map), &spec, 2, &Axes::OPENCV).expect("observations");
    assert_eq!(obs[0].points, vec![DVec3::new(0.0, 0.0, 1.0)]);
    assert_eq!(obs[1].points.len(), 2);
    assert_eq!(obs[0].pixels, vec![glam::DVec2::new(3.0, 4.0)]);
}

#[test]
fn manifest_entries_match_the_pag_one_to_one() {
    let pag = ::pag::from_json_str(
        r#"{"object part nodes": ["box, lid"], "body part nodes": ["person, right hand"],
            "interaction edges": [{"nodes": ["box, lid", "person, right hand"],
              "is_rel_static": true, "is_continuous": true}],
            "interaction": "A person opens a box.",
            "object states": [{"name": "box", "is_translational": true, "is_rotational": true,
              "description": "a box"}],
            "human states": [{"name": "person", "description": "a person"}]}"#,
    )
    .expect("a valid PAG");
    let mp = Path::new("/nowhere/bundle/scene.json");
    let mut m = manifest();
    match_entries(mp, &m, &pag).expect("one box, one person");
    m.objects.push(m.objects[0].clone());
    let e = match_entries(mp, &m, &pag).expect_err("the box twice");
    assert_eq!(e.key.as_deref(), Some("objects[1].name"), "{e}");
    m.objects.truncate(1);
    m.humans[0].name = "someone".into();
    let e = match_entries(mp, &m, &pag).expect_err("an unknown person");
    assert_eq!(e.key.as_deref(), Some("humans[0].name"), "{e}");
}
