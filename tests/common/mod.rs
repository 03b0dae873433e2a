//! A small synthetic bundle written by tests: a two-part box "suitcase" carried by a hand of
//! points along a straight walk, its camera, and noisy observations of its true poses.

#![allow(dead_code)]

use bundle::AtomicDir;
use bundle::npy::NpzWriter;
use geom::shapes::{box_mesh, merge};
use geom::{PinholeCamera, Rng, sample_surface};
use glam::{DMat3, DVec3, Vec3};
use std::path::{Path, PathBuf};

/// What to write.
pub struct SceneOptions {
    pub frames: usize,
    pub seed: u64,
    /// True yaw of the box about world up, degrees.
    pub yaw_deg: f64,
    /// Surface samples behind the observations (about half are visible).
    pub samples: usize,
}

impl Default for SceneOptions {
    fn default() -> Self {
        SceneOptions {
            frames: 12,
            seed: 1,
            yaw_deg: 20.0,
            samples: 4000,
        }
    }
}

/// The true rotation and translation of frame `t`.
pub fn truth(o: &SceneOptions, t: usize) -> (DMat3, DVec3) {
    let r = DMat3::from_rotation_y(-o.yaw_deg.to_radians());
    (r, DVec3::new(-0.4 + 0.05 * t as f64, 0.3, 3.0))
}

/// Writes the scene's bundle to `dir` and returns its path.
pub fn write_scene(dir: &Path, o: &SceneOptions) -> PathBuf {
    let t = o.frames;
    let cam = PinholeCamera {
        fx: 600.0,
        fy: 600.0,
        cx: 320.0,
        cy: 240.0,
    };
    let mut rng = Rng::new(o.seed);
    // Canonical object: a body box and a handle box on top (y-down: the handle at −y).
    let body = box_mesh(Vec3::ZERO, Vec3::new(0.2, 0.25, 0.1), 2);
    let handle = box_mesh(Vec3::new(0.0, -0.3, 0.0), Vec3::new(0.08, 0.04, 0.03), 1);
    let mesh = merge(&[("body", body), ("handle", handle)]);
    let mut obj = String::new();
    let mut start = 0;
    for (g, name) in mesh.group_names.iter().enumerate() {
        obj.push_str(&format!("o {name}\n"));
        let tris: Vec<&[u32; 3]> = mesh
            .triangles()
            .iter()
            .zip(&mesh.face_groups)
            .filter(|(_, fg)| **fg == g as u32)
            .map(|(t, _)| t)
            .collect();
        let _ = start;
        for tri in tris {
            for &i in tri {
                let p = mesh.positions()[i as usize];
                obj.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
            }
            start += 3;
            obj.push_str(&format!("f {} {} {}\n", start - 2, start - 1, start));
        }
    }
    // Observations: camera-facing samples of the posed surface, with noise; mask pixels.
    let samples = sample_surface(&mesh, o.samples, o.seed);
    let mut npz = NpzWriter::new();
    let (mut pts, mut pts_part, mut pts_off) = (Vec::new(), Vec::new(), vec![0i64]);
    let (mut pix, mut pix_part, mut pix_off) = (Vec::new(), Vec::new(), vec![0i64]);
    let mut gt = Vec::new();
    for f in 0..t {
        let (r, tr) = truth(o, f);
        let mut seen = std::collections::BTreeMap::new();
        for s in &samples {
            let tri = mesh.triangle(s.triangle as usize);
            let n = (tri[1] - tri[0])
                .cross(tri[2] - tri[0])
                .normalize()
                .as_dvec3();
            let y = r * s.position.as_dvec3() + tr;
            let part = mesh.face_groups[s.triangle as usize] as i32;
            if (r * n).dot(y) < 0.0 {
                let noisy = y + DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.003;
                pts.extend_from_slice(&noisy.to_array());
                pts_part.push(part);
            }
            let uv = cam.project(y).unwrap().round();
            seen.entry((uv.x as i64, uv.y as i64)).or_insert(part);
        }
        for ((u, v), part) in seen {
            pix.extend_from_slice(&[u as f64, v as f64]);
            pix_part.push(part);
        }
        pts_off.push((pts.len() / 3) as i64);
        pix_off.push((pix.len() / 2) as i64);
        gt.extend_from_slice(&[
            r.x_axis.x, r.y_axis.x, r.z_axis.x, tr.x, r.x_axis.y, r.y_axis.y, r.z_axis.y, tr.y,
            r.x_axis.z, r.y_axis.z, r.z_axis.z, tr.z, 0.0, 0.0, 0.0, 1.0,
        ]);
    }
    npz.add("points", &[pts.len() / 3, 3], &pts)
        .add("points_offsets", &[t + 1], &pts_off)
        .add("points_part", &[pts_part.len()], &pts_part);
    npz.add("pixels", &[pix.len() / 2, 2], &pix)
        .add("pixels_offsets", &[t + 1], &pix_off)
        .add("pixels_part", &[pix_part.len()], &pix_part);
    // A "person": a hand of points around the handle in every frame, and a hip blob nearby.
    let (mut verts, mut labels) = (Vec::new(), Vec::new());
    // The hand wraps the top of the handle, 2–8 mm off its surface (touching, not inside).
    let hand: Vec<DVec3> = (0..60)
        .map(|_| {
            let gap = rng.uniform(0.002, 0.008);
            let (hy, hz) = (0.04 + gap, 0.03 + gap);
            match rng.below(3) {
                0 => DVec3::new(rng.uniform(-0.05, 0.05), -0.3 - hy, rng.uniform(-hz, hz)),
                1 => DVec3::new(rng.uniform(-0.05, 0.05), -0.3 + rng.uniform(-hy, 0.0), hz),
                _ => DVec3::new(rng.uniform(-0.05, 0.05), -0.3 + rng.uniform(-hy, 0.0), -hz),
            }
        })
        .collect();
    let hips: Vec<DVec3> = (0..80)
        .map(|_| {
            DVec3::new(
                rng.uniform(-0.15, 0.15),
                rng.uniform(-0.1, 0.1),
                rng.uniform(-0.1, 0.1),
            )
        })
        .collect();
    for f in 0..t {
        let (r, tr) = truth(o, f);
        for h in &hand {
            verts.extend_from_slice(&(r * *h + tr).to_array());
        }
        for h in &hips {
            verts.extend_from_slice(&(tr + DVec3::new(-0.5, 0.0, 0.0) + *h).to_array());
        }
    }
    labels.extend(std::iter::repeat_n(1u8, hand.len()));
    labels.extend(std::iter::repeat_n(11u8, hips.len()));
    let v = hand.len() + hips.len();
    let pag = serde_json::json!({
        "object part nodes": ["suitcase, body", "suitcase, handle"],
        "body part nodes": ["person 1, right hand", "person 1, hips"],
        "interaction edges": [{"nodes": ["suitcase, handle", "person 1, right hand"], "is_rel_static": true, "is_continuous": true}],
        "interaction": "A person slowly carries a suitcase by its handle.",
        "object states": [{"name": "suitcase", "is_translational": true, "is_rotational": false, "description": "a suitcase carried by its handle"}],
        "human states": [{"name": "person 1", "description": "a person carrying a suitcase"}]
    });
    let manifest = serde_json::json!({
        "hoipage_bundle": 1,
        "name": "test suitcase",
        "frame_count": t,
        "fps": 8.0,
        "image_size": [640, 480],
        "axes": "opencv",
        "pag": "pag.json",
        "camera": {"intrinsics": [[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]]},
        "objects": [{"name": "suitcase", "mesh": "objects/suitcase.obj", "up": "-y", "parts": {"from": "names"}}],
        "humans": [{"name": "person 1", "vertices": "humans/person_1_vertices.npy", "part_labels": "humans/person_1_parts.npy"}],
        "observations": {"objects": {"suitcase": {"path": "observed/suitcase.npz", "parts": ["body", "handle"]}}},
        "ground_truth": {"poses": "gt/poses.npy"}
    });
    let out = AtomicDir::new(dir, bundle::OutputKind::Bundle).unwrap();
    out.write("objects/suitcase.obj", obj.as_bytes()).unwrap();
    out.write_npz("observed/suitcase.npz", &npz).unwrap();
    out.write_npy("humans/person_1_vertices.npy", &[t, v, 3], &verts)
        .unwrap();
    out.write_npy("humans/person_1_parts.npy", &[v], &labels)
        .unwrap();
    out.write_npy("gt/poses.npy", &[1, t, 4, 4], &gt).unwrap();
    out.write_json("pag.json", &pag).unwrap();
    out.write_json("scene.json", &manifest).unwrap();
    out.commit().unwrap();
    dir.to_path_buf()
}

/// Runs the built `hoipage` binary: (stdout, stderr, exit code).
pub fn hoipage(args: &[&str]) -> (String, String, i32) {
    // Rendering (wgpu on lavapipe) wants a private runtime folder; CI sets one, a shell may not.
    let runtime = std::env::temp_dir().join("hoipage-xdg");
    let _ = std::fs::create_dir_all(&runtime);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700));
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args(args)
        .env("XDG_RUNTIME_DIR", &runtime)
        .output()
        .expect("hoipage runs");
    (
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
        out.status.code().unwrap_or(-1),
    )
}

/// Runs `hoipage` with `args`, asserts that it succeeded, and returns its standard output.
pub fn run(args: &[&str]) -> String {
    let (out, err, code) = hoipage(args);
    assert_eq!(code, 0, "hoipage {args:?}: {err}");
    out
}

/// A path as a command-line argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("test paths are UTF-8")
}

/// Writes a PNG of `w × h` pixels: 8-bit grey bytes, or 16-bit grey values as native-endian
/// byte pairs with `colour` `L16`.
pub fn write_png(path: &Path, bytes: &[u8], w: usize, h: usize, colour: image::ExtendedColorType) {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(bytes, w as u32, h as u32, colour)
        .expect("encodable");
    std::fs::write(path, out).expect("writable");
}

/// Rewrites the bundle at `dir` so that every person is given as per-frame vertices, faces and
/// part labels (as SMPL-X people arrive) instead of the shipped body with motion parameters.
pub fn people_as_vertices(dir: &Path) {
    let bundle = bundle::LoadedBundle::load(dir, &bundle::LoadOptions::default()).unwrap();
    let scene_path = dir.join("scene.json");
    let mut scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&scene_path).unwrap()).unwrap();
    let t = bundle.manifest.frame_count;
    for (h, spec) in bundle
        .humans
        .iter()
        .zip(scene["humans"].as_array_mut().unwrap())
    {
        let stem = h.name.replace(' ', "_");
        let verts: Vec<f32> = h
            .vertices
            .iter()
            .flat_map(|v| bundle.axes.point_out(*v).as_vec3().to_array())
            .collect();
        let faces: Vec<i32> = h
            .faces
            .iter()
            .flatten()
            .flatten()
            .map(|&i| i as i32)
            .collect();
        let labels: Vec<i64> = h.part_labels.iter().map(|&l| l as i64).collect();
        let files = [
            (
                format!("humans/{stem}_vertices.npy"),
                bundle::npy::encode_npy(&[t, h.vertex_count, 3], &verts),
            ),
            (
                format!("humans/{stem}_faces.npy"),
                bundle::npy::encode_npy(&[faces.len() / 3, 3], &faces),
            ),
            (
                format!("humans/{stem}_part_labels.npy"),
                bundle::npy::encode_npy(&[labels.len()], &labels),
            ),
        ];
        for (rel, bytes) in &files {
            std::fs::write(dir.join(rel), bytes).unwrap();
        }
        *spec = serde_json::json!({"name": h.name, "vertices": files[0].0,
            "faces": files[1].0, "part_labels": files[2].0});
    }
    std::fs::write(&scene_path, serde_json::to_vec_pretty(&scene).unwrap()).unwrap();
}

/// Compares a rendered image with its golden file (rewritten with `HOIPAGE_UPDATE_GOLDEN=1`),
/// allowing a few edge pixels to round differently on another adapter or driver; returns the
/// golden image.
pub fn assert_like_golden(got: &image::RgbaImage, golden: &Path) -> image::RgbaImage {
    if std::env::var_os("HOIPAGE_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        got.save(golden).unwrap();
    }
    let want = image::open(golden)
        .expect("golden image (HOIPAGE_UPDATE_GOLDEN=1)")
        .to_rgba8();
    assert_eq!(got.dimensions(), want.dimensions());
    let differing = got
        .pixels()
        .zip(want.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0.iter()).any(|(x, y)| x.abs_diff(*y) > 8))
        .count();
    let total = (got.width() * got.height()) as usize;
    assert!(
        differing * 200 < total,
        "{differing} of {total} pixels differ from {}",
        golden.display()
    );
    want
}
