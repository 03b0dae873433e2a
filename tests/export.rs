//! `hoipage export`: glTF read back with the `gltf` crate (and, from tools/test.sh, checked by
//! the Khronos validator), OBJ sequences, npz.

mod common;

use common::hoipage;
use std::path::{Path, PathBuf};

fn run(args: &[&str]) {
    let (_, err, code) = hoipage(args);
    assert_eq!(code, 0, "{args:?}: {err}");
}

/// Where exported files are kept for tools/test.sh to validate.
fn exports_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-exports");
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_two_person_result_exports_to_gltf_obj_and_npz_and_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    let res = tmp.path().join("res");
    let s = scene.to_str().unwrap();
    let r = res.to_str().unwrap();
    run(&["synth", "box-carry-two", "-o", s]);
    run(&["optimize", s, "-o", r, "--steps", "20", "--quiet"]);
    let glb = exports_dir().join("box-carry-two.glb");
    run(&["export", r, "-o", glb.to_str().unwrap()]);

    let bundle = bundle::LoadedBundle::load(&scene, &bundle::LoadOptions::default()).unwrap();
    let (m, _) = bundle::read_result(&res).unwrap();
    let poses = bundle::load::read_poses(
        bundle::BundleFiles::on_disk(&res),
        &m.poses,
        1,
        49,
        &bundle.axes,
    )
    .unwrap();

    let (doc, buffers, _) = gltf::import(&glb).unwrap();
    let names: Vec<String> = doc
        .nodes()
        .filter_map(|n| n.name().map(String::from))
        .collect();
    for n in [
        "box",
        "person 1",
        "person 2",
        "person 1 mesh",
        "person 2 mesh",
        "root",
        "pelvis",
        "video camera",
    ] {
        assert!(names.iter().any(|m| m == n), "no node {n}: {names:?}");
    }
    // Bones are named without the person (each rig is under its person's node).
    assert_eq!(names.iter().filter(|m| *m == "pelvis").count(), 2);
    // The scene says its frame rate, length and image size.
    let glb_bytes = std::fs::read(&glb).unwrap();
    let json_len = u32::from_le_bytes(glb_bytes[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value = serde_json::from_slice(&glb_bytes[20..20 + json_len]).unwrap();
    let extras = &json["scenes"][0]["extras"];
    assert_eq!(&json["animations"][0]["extras"], extras);
    assert_eq!(extras["fps"], 8.0);
    assert_eq!(extras["frame_count"], 49);
    assert_eq!(extras["image_size"], serde_json::json!([640, 480]));
    // Rest pose upright: without animation, the rig's head is above its feet in glTF's y up,
    // and no node above the joints turns it (the person's frame is in the root's animation).
    for person in doc
        .nodes()
        .filter(|x| matches!(x.name(), Some("person 1" | "person 2")))
    {
        assert_eq!(person.transform().decomposed().1, [0.0, 0.0, 0.0, 1.0]);
        let root = person.children().next().unwrap();
        assert_eq!(root.name(), Some("root"));
        let mut rest_y = std::collections::HashMap::new();
        let mut stack = vec![(root, glam::Vec3::ZERO)];
        while let Some((n, at)) = stack.pop() {
            let (t, r, _) = n.transform().decomposed();
            assert_eq!(r, [0.0, 0.0, 0.0, 1.0], "rest joints are not turned");
            let here = at + glam::Vec3::from(t);
            rest_y.insert(n.name().unwrap().to_string(), here.y);
            stack.extend(n.children().map(|c| (c, here)));
        }
        assert!(rest_y["head"] - rest_y["foot_l"] > 1.2, "{rest_y:?}");
    }
    // Objects: welded, indexed, with unit normals and part colours (on by default).
    let box_mesh = doc.meshes().find(|m| m.name() == Some("box")).unwrap();
    let prim = box_mesh.primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions = reader.read_positions().unwrap().count();
    let corners = reader.read_indices().unwrap().into_u32().count();
    assert!(
        positions * 2 < corners,
        "{positions} vertices for {corners} corners"
    );
    for n in reader.read_normals().unwrap() {
        assert!((glam::Vec3::from(n).length() - 1.0).abs() < 1e-5);
    }
    assert!(reader.read_colors(0).is_some());
    assert_eq!(prim.material().name(), Some("box material"));
    let anim = doc.animations().next().expect("one animation");
    let mut checked = 0;
    for ch in anim.channels() {
        let node = ch.target().node();
        if node.name() != Some("box") {
            continue;
        }
        let reader = ch.reader(|b| Some(&buffers[b.index()]));
        let times: Vec<f32> = reader.read_inputs().unwrap().collect();
        assert_eq!(times.len(), 49);
        assert!((times[8] - 1.0).abs() < 1e-6, "8 fps");
        match reader.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Translations(t) => {
                for (f, v) in t.enumerate().step_by(7) {
                    let want = poses[0][f].translation;
                    let w = [want.x as f32, -want.y as f32, -want.z as f32];
                    for k in 0..3 {
                        assert!((v[k] - w[k]).abs() < 1e-5, "frame {f}: {v:?} vs {w:?}");
                    }
                    checked += 1;
                }
            }
            gltf::animation::util::ReadOutputs::Rotations(r) => {
                let f = glam::DMat3::from_diagonal(glam::DVec3::new(1.0, -1.0, -1.0));
                for (fr, q) in r.into_f32().enumerate().step_by(7) {
                    let q =
                        glam::DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64);
                    let want = f * poses[0][fr].rotation;
                    let got = glam::DMat3::from_quat(q);
                    assert!(
                        (got - want).abs().to_cols_array().iter().all(|d| *d < 1e-5),
                        "frame {fr}"
                    );
                    checked += 1;
                }
            }
            _ => panic!("unexpected channel"),
        }
    }
    assert_eq!(checked, 14);
    // (the box's channels; people's joint channels are checked by skinning below)
    // People (the shipped body with motion parameters): skinned meshes whose joints are
    // animated. Skin every vertex from the file's own joint animation at a few frames and
    // compare with the vertices hoipage computed.
    let skin = doc.skins().next().expect("a skin per person");
    assert_eq!(doc.skins().count(), 2);
    assert_eq!(skin.joints().count(), 53);
    let ibm: Vec<[[f32; 4]; 4]> = skin
        .reader(|b| Some(&buffers[b.index()]))
        .read_inverse_bind_matrices()
        .unwrap()
        .collect();
    let joint_nodes: Vec<usize> = skin.joints().map(|n| n.index()).collect();
    // animated local transforms per node at frame f
    let mut rot: std::collections::HashMap<usize, Vec<[f32; 4]>> = Default::default();
    let mut tra: std::collections::HashMap<usize, Vec<[f32; 3]>> = Default::default();
    for ch in anim.channels() {
        let reader = ch.reader(|b| Some(&buffers[b.index()]));
        let n = ch.target().node().index();
        match reader.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Rotations(r) => {
                rot.insert(n, r.into_f32().collect());
            }
            gltf::animation::util::ReadOutputs::Translations(t) => {
                tra.insert(n, t.collect());
            }
            _ => {}
        }
    }
    let mut parent = vec![None; doc.nodes().count()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let local = |n: &gltf::Node, f: usize| -> glam::Mat4 {
        let (t, r, _) = n.transform().decomposed();
        let t = tra.get(&n.index()).map_or(t, |v| v[f]);
        let r = rot.get(&n.index()).map_or(r, |v| v[f]);
        glam::Mat4::from_rotation_translation(glam::Quat::from_array(r), glam::Vec3::from(t))
    };
    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    let person = &bundle.humans[0];
    let mesh_node = nodes
        .iter()
        .find(|n| n.skin().is_some_and(|s| s.index() == skin.index()))
        .unwrap();
    let prim = mesh_node.mesh().unwrap().primitives().next().unwrap();
    let pr = prim.reader(|b| Some(&buffers[b.index()]));
    let pos: Vec<[f32; 3]> = pr.read_positions().unwrap().collect();
    let j0: Vec<[u16; 4]> = pr.read_joints(0).unwrap().into_u16().collect();
    let j1: Vec<[u16; 4]> = pr.read_joints(1).unwrap().into_u16().collect();
    let w0: Vec<[f32; 4]> = pr.read_weights(0).unwrap().into_f32().collect();
    let w1: Vec<[f32; 4]> = pr.read_weights(1).unwrap().into_f32().collect();
    assert_eq!(pos.len(), person.vertex_count);
    for f in [0usize, 17, 48] {
        let global = |mut n: usize| {
            let mut m = glam::Mat4::IDENTITY;
            loop {
                m = local(&nodes[n], f) * m;
                match parent[n] {
                    Some(p) => n = p,
                    None => return m,
                }
            }
        };
        let mats: Vec<glam::Mat4> = joint_nodes
            .iter()
            .zip(&ibm)
            .map(|(&n, b)| global(n) * glam::Mat4::from_cols_array_2d(b))
            .collect();
        let mut worst = 0.0f32;
        for (v, p) in pos.iter().enumerate() {
            let mut acc = glam::Vec3::ZERO;
            for (js, ws) in [(j0[v], w0[v]), (j1[v], w1[v])] {
                for k in 0..4 {
                    acc += mats[js[k] as usize].transform_point3(glam::Vec3::from(*p)) * ws[k];
                }
            }
            let want = person.vertices[f * person.vertex_count + v];
            let want = glam::Vec3::new(want.x as f32, -want.y as f32, -want.z as f32);
            worst = worst.max((acc - want).length());
        }
        assert!(worst < 1e-4, "frame {f}: a skinned vertex is {worst} m off");
    }
    // The camera's vertical field of view matches the intrinsics.
    let cam = doc.cameras().next().unwrap();
    let gltf::camera::Projection::Perspective(p) = cam.projection() else {
        panic!()
    };
    let fy = bundle.cameras[0].fy;
    assert!((p.yfov() as f64 - 2.0 * (240.0 / fy).atan()).abs() < 1e-6);

    // Without part colours, with a bone prefix: neutral named materials, prefixed bones.
    let plain = exports_dir().join("box-carry-two-plain.glb");
    run(&[
        "export",
        r,
        "-o",
        plain.to_str().unwrap(),
        "--no-part-colours",
        "--bone-prefix",
        "p:",
    ]);
    let (pdoc, _, _) = gltf::import(&plain).unwrap();
    assert!(pdoc.nodes().any(|n| n.name() == Some("p:pelvis")));
    assert!(!pdoc.nodes().any(|n| n.name() == Some("pelvis")));
    for m in pdoc.meshes() {
        let prim = m.primitives().next().unwrap();
        assert!(prim.get(&gltf::Semantic::Colors(0)).is_none());
        let colour = prim.material().pbr_metallic_roughness().base_color_factor();
        assert!(colour[0] < 1.0, "{:?}: {colour:?}", m.name());
    }
    let materials: Vec<_> = pdoc.materials().filter_map(|m| m.name()).collect();
    assert_eq!(
        materials,
        ["box material", "person 1 skin", "person 2 skin"]
    );
    // A crease angle outside 0..180 is refused.
    let (_, err, code) = hoipage(&[
        "export",
        r,
        "-o",
        plain.to_str().unwrap(),
        "--crease-angle",
        "200",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--crease-angle"), "{err}");

    // OBJ sequence: 49 files, each with every object's and person's vertices.
    let objs = tmp.path().join("frames");
    run(&["export", r, "--format", "obj", "-o", objs.to_str().unwrap()]);
    let files: Vec<_> = std::fs::read_dir(&objs)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name() != ".hoipage-output.json")
        .collect();
    assert_eq!(files.len(), 49);
    let expect = bundle.objects[0].mesh.positions().len()
        + bundle.humans.iter().map(|h| h.vertex_count).sum::<usize>();
    for (f, t) in [("frame_00000.obj", 0), ("frame_00048.obj", 48)] {
        let text = std::fs::read_to_string(objs.join(f)).unwrap();
        let vertices: Vec<[f64; 3]> = text
            .lines()
            .filter_map(|l| l.strip_prefix("v "))
            .map(|l| {
                let v: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        // the objects' welded positions, then every person's vertices
        let welded = vertices.len() - (expect - bundle.objects[0].mesh.positions().len());
        assert!(welded <= bundle.objects[0].mesh.positions().len());
        // glTF's axes (y up): the person's first vertex is hoipage's with y and z negated
        let want = bundle.humans[0].vertices[t * bundle.humans[0].vertex_count];
        let got = vertices[welded];
        for (g, w) in got.iter().zip([want.x, -want.y, -want.z]) {
            assert!((g - w).abs() < 2e-6, "{f}: {got:?} vs {want}");
        }
        // names as in the glb; a normal per vertex, faces that use them
        assert!(
            text.contains("\no person 1\n") && text.contains("\no box\n"),
            "{f}"
        );
        let normals = text.lines().filter(|l| l.starts_with("vn ")).count();
        assert!(normals >= vertices.len() - welded, "{f}: {normals} normals");
        assert!(
            text.lines()
                .any(|l| l.starts_with("f ") && l.contains("//"))
        );
    }
    // npz: the poses in the bundle's axes, and AMASS-like files for both people.
    let npz = tmp.path().join("poses.npz");
    run(&["export", r, "--format", "npz", "-o", npz.to_str().unwrap()]);
    let z = bundle::npy::Npz::read(&npz).unwrap();
    let (shape, v) = z
        .f64("object_poses", &[Some(1), Some(49), Some(4), Some(4)])
        .unwrap();
    assert_eq!(shape, [1, 49, 4, 4]);
    assert!((v[3] - poses[0][0].translation.x).abs() < 1e-12);
    for p in ["poses_person_1.npz", "poses_person_2.npz"] {
        let a = bundle::npy::Npz::read(&tmp.path().join(p)).unwrap();
        for key in ["trans", "root_orient", "poses", "betas", "mocap_framerate"] {
            assert!(a.arrays.contains_key(key), "{p}: {key}");
        }
        assert_eq!(a.get("poses").unwrap().shape, [49, 165]);
    }
    // A bad result path names itself and leaves nothing.
    let (_, err, code) = hoipage(&[
        "export",
        "/nonexistent/result",
        "-o",
        tmp.path().join("x.glb").to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/result"), "{err}");
    assert!(!tmp.path().join("x.glb").exists());
}
