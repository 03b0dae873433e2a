//! Loader tests on small files written here, and on malformed ones: errors, never panics.

use super::*;
use proptest::prelude::*;
use std::io::Write;

fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::File::create(&p).unwrap().write_all(bytes).unwrap();
    p
}

const CUBE_OBJ: &str = "# two groups
o handle
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
f 1 2 3 4
g wheels
v 0 0 1
v 1 0 1
v 1 1 1
f 5 6 7
";

#[test]
fn obj_keeps_group_names_and_triangulates() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "m.obj", CUBE_OBJ.as_bytes());
    let m = TriMesh::load(&p).unwrap();
    assert_eq!(m.triangles().len(), 3);
    assert_eq!(m.group_names, vec!["handle", "wheels"]);
    assert_eq!(m.face_groups, vec![0, 0, 1]);
    let mut m2 = m.clone();
    assert_eq!(m2.label_faces_from_groups(&["wheels".to_string()]), 1);
    assert_eq!(m2.face_labels().unwrap(), vec![-1, -1, 0]);
}

#[test]
fn obj_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad_index = write(&dir, "bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    let e = TriMesh::load(&bad_index).unwrap_err().to_string();
    assert!(e.contains("bad.obj"), "{e}");
    let empty = write(&dir, "empty.obj", b"# nothing\nv 0 0 0\n");
    assert!(matches!(
        TriMesh::load(&empty),
        Err(MeshError::Empty { .. })
    ));
    let nan = write(&dir, "nan.obj", b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(matches!(
        TriMesh::load(&nan),
        Err(MeshError::NonFinite { .. }) | Err(MeshError::Parse { .. })
    ));
    let missing = dir.path().join("missing.obj");
    let e = TriMesh::load(&missing).unwrap_err();
    assert!(e.to_string().contains("missing.obj"), "{e}");
    let other = write(&dir, "m.stl", b"solid");
    assert!(matches!(
        TriMesh::load(&other),
        Err(MeshError::Unsupported { .. })
    ));
}

fn ply_header(format: &str, nv: usize, nf: usize, extra_vertex: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment test\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n{extra_vertex}element face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
    )
}

#[test]
fn ply_ascii_and_binary_agree() {
    let dir = tempfile::tempdir().unwrap();
    let verts = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let labels = [3i32, 3, 5, 5];
    let mut ascii = ply_header("ascii", 4, 1, "property int label\n");
    for (v, l) in verts.iter().zip(labels) {
        ascii += &format!("{} {} {} {l}\n", v[0], v[1], v[2]);
    }
    ascii += "4 0 1 2 3\n";
    let a = TriMesh::load(&write(&dir, "a.ply", ascii.as_bytes())).unwrap();
    for (fmt, big) in [("binary_little_endian", false), ("binary_big_endian", true)] {
        let mut bytes = ply_header(fmt, 4, 1, "property int label\n").into_bytes();
        for (v, l) in verts.iter().zip(labels) {
            for c in v {
                bytes.extend(if big {
                    c.to_be_bytes()
                } else {
                    c.to_le_bytes()
                });
            }
            bytes.extend(if big {
                l.to_be_bytes()
            } else {
                l.to_le_bytes()
            });
        }
        bytes.push(4);
        for i in 0..4i32 {
            bytes.extend(if big {
                i.to_be_bytes()
            } else {
                i.to_le_bytes()
            });
        }
        let b = TriMesh::load(&write(&dir, &format!("{fmt}.ply"), &bytes)).unwrap();
        assert_eq!(a.positions(), b.positions());
        assert_eq!(a.triangles(), b.triangles());
        assert_eq!(b.labels, Some(Labels::PerVertex(labels.to_vec())));
    }
    assert_eq!(a.triangles(), &[[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn ply_point_clouds_load_as_points_and_refuse_to_be_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n0 0 0 0 0 1\n1 2 3 0 1 0\n";
    let p = write(&dir, "pc.ply", text.as_bytes());
    let data = read_ply(&p).unwrap();
    assert!(data.triangles.is_empty());
    assert_eq!(data.points.positions[1], Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(data.points.normals.as_ref().unwrap()[1], Vec3::Y);
    assert!(matches!(TriMesh::load(&p), Err(MeshError::Empty { .. })));
}

#[test]
fn malformed_ply_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, Vec<u8>); 6] = [
        ("no_header.ply", b"hello".to_vec()),
        (
            "bad_format.ply",
            b"ply\nformat weird 1.0\nend_header\n".to_vec(),
        ),
        (
            "huge_count.ply",
            ply_header("binary_little_endian", 1_000_000_000, 0, "").into_bytes(),
        ),
        ("truncated.ply", {
            let mut b = ply_header("binary_little_endian", 3, 1, "").into_bytes();
            b.extend([0u8; 20]);
            b
        }),
        (
            "bad_index.ply",
            format!(
                "{}0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
                ply_header("ascii", 3, 1, "")
            )
            .into_bytes(),
        ),
        (
            "no_xyz.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float q\nend_header\n1\n".to_vec(),
        ),
    ];
    for (name, bytes) in cases {
        let p = write(&dir, name, &bytes);
        let e = TriMesh::load(&p).unwrap_err();
        assert!(e.to_string().contains(name), "{name}: {e}");
    }
}

fn gltf_json(positions: &[[f32; 3]], indices: &[u16], mode: u32, translation: [f32; 3]) -> String {
    let mut buf = Vec::new();
    for p in positions {
        for c in p {
            buf.extend(c.to_le_bytes());
        }
    }
    let pos_len = buf.len();
    for i in indices {
        buf.extend(i.to_le_bytes());
    }
    while !buf.len().is_multiple_of(4) {
        buf.push(0);
    }
    let b64 = base64_encode(&buf);
    let (lo, hi) = positions
        .iter()
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(mut lo, mut hi), p| {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
            (lo, hi)
        });
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
"nodes":[{{"name":"body","children":[1]}},{{"name":"handle","mesh":0,"translation":[{},{},{}]}}],
"meshes":[{{"name":"handle_mesh","primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":{mode}}}]}}],
"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{b64}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{pos_len}}},{{"buffer":0,"byteOffset":{pos_len},"byteLength":{}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}},
{{"bufferView":1,"componentType":5123,"count":{},"type":"SCALAR"}}]}}"#,
        translation[0],
        translation[1],
        translation[2],
        buf.len(),
        indices.len() * 2,
        positions.len(),
        lo[0],
        lo[1],
        lo[2],
        hi[0],
        hi[1],
        hi[2],
        indices.len()
    )
}

fn base64_encode(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[test]
fn gltf_applies_node_transforms_and_keeps_node_names() {
    let dir = tempfile::tempdir().unwrap();
    let json = gltf_json(
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[0, 1, 2],
        4,
        [0.0, 0.0, 2.0],
    );
    let p = write(&dir, "m.gltf", json.as_bytes());
    let m = TriMesh::load(&p).unwrap();
    assert_eq!(m.group_names, vec!["handle"]);
    assert_eq!(m.positions()[1], Vec3::new(1.0, 0.0, 2.0));
    // The same as a binary .glb container.
    let glb = to_glb(&json);
    let g = TriMesh::load(&write(&dir, "m.glb", &glb)).unwrap();
    assert_eq!(g.positions(), m.positions());
}

fn to_glb(json: &str) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = Vec::new();
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + j.len()) as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out
}

#[test]
fn gltf_errors_for_points_and_bad_files() {
    let dir = tempfile::tempdir().unwrap();
    let json = gltf_json(
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[0, 1, 2],
        0,
        [0.0; 3],
    );
    let e = TriMesh::load(&write(&dir, "points.gltf", json.as_bytes())).unwrap_err();
    assert!(matches!(e, MeshError::Unsupported { .. }), "{e}");
    let json = gltf_json(
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[0, 1, 5],
        4,
        [0.0; 3],
    );
    assert!(matches!(
        TriMesh::load(&write(&dir, "index.gltf", json.as_bytes())),
        Err(MeshError::BadIndex { .. })
    ));
    assert!(matches!(
        TriMesh::load(&write(&dir, "junk.glb", b"glTFjunk")),
        Err(MeshError::Parse { .. })
    ));
}

/// The triangle glTF of [`gltf_json`] with its node list replaced.
fn gltf_with_nodes(nodes: &str, scene_nodes: &str) -> String {
    let json = gltf_json(
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[0, 1, 2],
        4,
        [0.0; 3],
    );
    let a = json.find("\"nodes\":[{").unwrap();
    let b = json.find("\"meshes\"").unwrap();
    let json = format!("{}\"nodes\":[{nodes}],\n{}", &json[..a], &json[b..]);
    json.replacen(
        "\"scenes\":[{\"nodes\":[0]}]",
        &format!("\"scenes\":[{{\"nodes\":[{scene_nodes}]}}]"),
        1,
    )
}

#[test]
fn gltf_node_cycles_are_errors_and_deep_chains_load() {
    let dir = tempfile::tempdir().unwrap();
    // A node that is its own child, and a two-node cycle: errors, not a stack overflow.
    for (name, nodes) in [
        ("self.gltf", r#"{"mesh":0,"children":[0]}"#),
        (
            "cycle.gltf",
            r#"{"mesh":0,"children":[1]},{"children":[0]}"#,
        ),
        (
            "shared.gltf",
            r#"{"children":[2]},{"children":[2]},{"mesh":0}"#,
        ),
    ] {
        let scene = if name == "shared.gltf" { "0,1" } else { "0" };
        let p = write(&dir, name, gltf_with_nodes(nodes, scene).as_bytes());
        match TriMesh::load(&p) {
            Err(MeshError::Parse { message, .. }) => {
                assert!(message.contains("reached twice"), "{name}: {message}")
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    // A 10,000-node chain ending in the mesh, each node moving it up by 1 mm.
    let n = 10_000;
    let nodes: Vec<String> = (0..n)
        .map(|i| {
            if i + 1 < n {
                format!(r#"{{"children":[{}],"translation":[0,0.001,0]}}"#, i + 1)
            } else {
                r#"{"mesh":0,"translation":[0,0.001,0]}"#.to_string()
            }
        })
        .collect();
    let p = write(
        &dir,
        "chain.gltf",
        gltf_with_nodes(&nodes.join(","), "0").as_bytes(),
    );
    let m = TriMesh::load(&p).unwrap();
    assert!(
        (m.positions()[0].y - 10.0).abs() < 1e-3,
        "{}",
        m.positions()[0].y
    );
}

#[test]
fn gltf_buffers_outside_the_folder_are_refused_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let inner = dir.path().join("meshes");
    std::fs::create_dir(&inner).unwrap();
    let json = gltf_json(
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[0, 1, 2],
        4,
        [0.0; 3],
    );
    let start = json.find("data:application").unwrap();
    let end = start + json[start..].find('"').unwrap();
    let b64 = &json[start + "data:application/octet-stream;base64,".len()..end];
    let bytes = super::gltf_file::decode_base64_for_tests(b64);
    std::fs::write(dir.path().join("shared.bin"), &bytes).unwrap();
    std::fs::write(inner.join("my buffer.bin"), &bytes).unwrap();
    let with_uri = |uri: &str| format!("{}{uri}{}", &json[..start], &json[end..]);
    // Beside the file (percent-encoded name): fine.
    let ok = inner.join("ok.gltf");
    std::fs::write(&ok, with_uri("my%20buffer.bin")).unwrap();
    assert_eq!(TriMesh::load(&ok).unwrap().triangles().len(), 1);
    let abs = dir.path().join("shared.bin").display().to_string();
    for (name, uri) in [
        ("up.gltf", "../shared.bin"),
        ("abs.gltf", abs.as_str()),
        ("dev.gltf", "/dev/zero"),
    ] {
        let p = inner.join(name);
        std::fs::write(&p, with_uri(uri)).unwrap();
        let e = TriMesh::load(&p).unwrap_err().to_string();
        assert!(e.contains("must stay in the glTF's folder"), "{name}: {e}");
    }
    assert_eq!(
        TriMesh::load_with(&inner.join("up.gltf"), true)
            .unwrap()
            .triangles()
            .len(),
        1
    );
    // A device is never read, even when outside paths are allowed.
    let e = TriMesh::load_with(&inner.join("dev.gltf"), true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");
}

#[test]
fn obj_materials_are_never_read() {
    let dir = tempfile::tempdir().unwrap();
    // `mtllib /dev/zero` would be an endless read; a missing library is no error either.
    for lib in ["/dev/zero", "missing.mtl"] {
        let text = format!("mtllib {lib}\nusemtl red\n{CUBE_OBJ}");
        let p = write(&dir, "m.obj", text.as_bytes());
        assert_eq!(TriMesh::load(&p).unwrap().triangles().len(), 3, "{lib}");
    }
    // The mesh file itself must be a regular file.
    #[cfg(unix)]
    {
        let dev = dir.path().join("zero.obj");
        std::os::unix::fs::symlink("/dev/zero", &dev).unwrap();
        let e = TriMesh::load(&dev).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn arbitrary_bytes_never_panic_the_ply_reader(body in prop::collection::vec(any::<u8>(), 0..400), binary in any::<bool>(), nv in 0usize..50, nf in 0usize..50) {
        let mut bytes = ply_header(if binary { "binary_little_endian" } else { "ascii" }, nv, nf, "").into_bytes();
        bytes.extend(body);
        let _ = ply::parse_for_tests(&bytes);
    }

    #[test]
    fn arbitrary_text_never_panics_the_obj_loader(lines in prop::collection::vec("(v|f|o|g|vn|vt) [-0-9. /a-z]{0,20}", 0..30)) {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "fuzz.obj", lines.join("\n").as_bytes());
        let _ = TriMesh::load(&p);
    }
}

#[test]
fn accessors_past_their_buffer_are_errors_not_silent_fallbacks() {
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/bad/gltf");
    for (file, what) in [
        ("indices-past-their-buffer.gltf", "do not fit in its view"),
        ("positions-past-their-buffer.gltf", "do not fit in its view"),
        ("position-accessor-out-of-range.gltf", "uses accessor"),
        ("float-indices.gltf", "expected an unsigned SCALAR"),
        ("self-child-node.gltf", "reached twice"),
        ("accessor-count-overflow.gltf", "count 0"),
    ] {
        let e = TriMesh::load(&bad.join(file)).unwrap_err().to_string();
        assert!(e.contains(what), "{file}: {e}");
    }
    let glb = bad.join("../glb/header-length-below-12.glb");
    let e = TriMesh::load(&glb).unwrap_err().to_string();
    assert!(e.contains("the header declares"), "{e}");
}
