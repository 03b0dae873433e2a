//! `hoipage segment`: views for a detector, votes from exact and noisy synthetic masks onto a
//! procedural object's points, labels from mesh names, and bad input.

mod common;

use common::{arg, hoipage, run, write_png};
use geom::query::ray::MeshRayCaster;
use geom::{MeshBvh, TriMesh};
use glam::DVec3;
use std::path::Path;

const PARTS: &str = "handle,main compartment,wheels";

/// The procedural suitcase of the synthetic scenes, as an OBJ with named groups.
fn suitcase(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("suitcase.obj");
    let kind = synth::objects::ObjectKind::Suitcase;
    std::fs::write(&p, synth::objects::to_obj(&kind.mesh())).unwrap();
    p
}

fn part_names() -> Vec<String> {
    PARTS.split(',').map(String::from).collect()
}

/// The true part of every sampled point: the group of its closest triangle.
fn truth(mesh: &TriMesh, points: &[DVec3]) -> Vec<i32> {
    let bvh = MeshBvh::new(mesh);
    let parts = part_names();
    points
        .iter()
        .map(|p| {
            let t = bvh.closest_point(p.as_vec3()).triangle as usize;
            let g = &mesh.group_names[mesh.face_groups[t] as usize];
            parts.iter().position(|q| q == g).map_or(-1, |i| i as i32)
        })
        .collect()
}

fn read_points(path: &Path) -> Vec<DVec3> {
    let a = bundle::npy::read_npy(path).unwrap();
    a.to_f64()
        .chunks(3)
        .map(|p| DVec3::new(p[0], p[1], p[2]))
        .collect()
}

fn read_labels(path: &Path) -> Vec<i32> {
    bundle::npy::read_npy(path)
        .unwrap()
        .to_i64()
        .unwrap()
        .into_iter()
        .map(|l| l as i32)
        .collect()
}

/// Writes, for every view, the exact mask of every part: pixels whose ray first hits that part,
/// optionally dilated by `grow` pixels and with a fraction `flip` of pixels flipped at random.
fn write_masks(mesh: &TriMesh, render: &Path, grow: i64, flip: f64, seed: u64) {
    let caster = MeshRayCaster::new(mesh);
    let parts = part_names();
    let mut rng = geom::Rng::new(seed);
    for v in 0..8 {
        let cam: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(render.join(format!("view_{v:03}_camera.json"))).unwrap(),
        )
        .unwrap();
        let (w, h) = (
            cam["width"].as_u64().unwrap() as usize,
            cam["height"].as_u64().unwrap() as usize,
        );
        let f = |k: &str| cam[k].as_f64().unwrap();
        let m = &cam["camera_from_object"];
        let r = glam::DMat3::from_cols_array_2d(
            &[0, 1, 2].map(|i| [0, 1, 2].map(|j| m[i][j].as_f64().unwrap())),
        )
        .transpose();
        let eye = DVec3::from_array([0, 1, 2].map(|i| cam["eye"][i].as_f64().unwrap()));
        let mut hit_part = vec![-1i32; w * h];
        for (i, hp) in hit_part.iter_mut().enumerate() {
            let (u, y) = ((i % w) as f64, (i / w) as f64);
            let dir =
                r.transpose() * DVec3::new((u - f("cx")) / f("fx"), (y - f("cy")) / f("fy"), 1.0);
            if let Some(hit) = caster.first_hit(eye.as_vec3(), dir.as_vec3(), 1e-6, f32::INFINITY) {
                let g = &mesh.group_names[mesh.face_groups[hit.triangle as usize] as usize];
                *hp = parts.iter().position(|q| q == g).map_or(-1, |k| k as i32);
            }
        }
        for (p, name) in parts.iter().enumerate() {
            let mut mask: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    let near = (-grow..=grow).any(|dy| {
                        (-grow..=grow).any(|dx| {
                            let (xx, yy) = (x + dx, y + dy);
                            xx >= 0
                                && yy >= 0
                                && xx < w as i64
                                && yy < h as i64
                                && hit_part[(yy * w as i64 + xx) as usize] == p as i32
                        })
                    });
                    if near { 255 } else { 0 }
                })
                .collect();
            for px in mask.iter_mut() {
                if flip > 0.0 && rng.next_f64() < flip {
                    *px = 255 - *px;
                }
            }
            if mask.iter().all(|&b| b == 0) {
                continue; // the detector found nothing in this view
            }
            let dir = render.join("masks").join(name);
            std::fs::create_dir_all(&dir).unwrap();
            write_png(
                &dir.join(format!("view_{v:03}.png")),
                &mask,
                w,
                h,
                image::ExtendedColorType::L8,
            );
        }
    }
}

fn accuracy(a: &[i32], b: &[i32]) -> f64 {
    a.iter().zip(b).filter(|(x, y)| x == y).count() as f64 / a.len() as f64
}

#[test]
fn votes_from_exact_masks_recover_the_parts_and_noisy_masks_degrade_gracefully() {
    let tmp = tempfile::tempdir().unwrap();
    let obj = suitcase(tmp.path());
    let mesh = TriMesh::load(&obj).unwrap();
    let render = tmp.path().join("views");
    run(&[
        "segment",
        arg(&obj),
        "--parts",
        PARTS,
        "--render",
        arg(&render),
        "--size",
        "360x240",
        "--samples",
        "4000",
    ]);
    for v in 0..8 {
        for f in ["png", "points.npy", "camera.json"] {
            let sep = if f == "png" { "." } else { "_" };
            assert!(
                render.join(format!("view_{v:03}{sep}{f}")).exists(),
                "view {v} {f}"
            );
        }
    }
    // The PNG for the detector and the visible-point map agree on the silhouette.
    for v in [0, 5] {
        let img = image::open(render.join(format!("view_{v:03}.png")))
            .unwrap()
            .to_rgb8();
        let map = read_labels(&render.join(format!("view_{v:03}_points.npy")));
        let background = *img.get_pixel(0, 0);
        let agree = img
            .pixels()
            .zip(&map)
            .filter(|(p, m)| (**p != background) == (**m != -1))
            .count();
        assert!(
            agree as f64 > 0.995 * map.len() as f64,
            "view {v}: silhouettes agree on {agree} of {} pixels",
            map.len()
        );
        assert!(
            map.iter().filter(|&&m| m >= 0).count() > 5000,
            "view {v} sees the object"
        );
    }
    let points = read_points(&render.join("points.npy"));
    let truth = truth(&mesh, &points);

    write_masks(&mesh, &render, 0, 0.0, 1);
    let exact = tmp.path().join("exact");
    run(&[
        "segment",
        arg(&obj),
        "--parts",
        PARTS,
        "--masks",
        arg(&render),
        "-o",
        arg(&exact),
    ]);
    let labels = read_labels(&exact.join("labels.npy"));
    assert_eq!(read_points(&exact.join("points.npy")), points);
    let acc = accuracy(&labels, &truth);
    assert!(acc >= 0.98, "exact masks: {acc} of points labelled right");
    for p in 0..3 {
        let of_part: Vec<usize> = (0..truth.len()).filter(|&i| truth[i] == p).collect();
        let right = of_part.iter().filter(|&&i| labels[i] == p).count();
        assert!(
            right as f64 >= 0.9 * of_part.len() as f64,
            "part {p}: {right} of {}",
            of_part.len()
        );
    }

    // Noisy masks: too wide by `grow` pixels, a fraction of pixels flipped. Mild noise costs
    // little (dilation even helps thin parts get votes); heavy noise costs more, gradually.
    let mut accs = Vec::new();
    for (i, (grow, flip)) in [(3, 0.02), (8, 0.25)].into_iter().enumerate() {
        std::fs::remove_dir_all(render.join("masks")).unwrap();
        write_masks(&mesh, &render, grow, flip, 2 + i as u64);
        let noisy = tmp.path().join(format!("noisy{i}"));
        run(&[
            "segment",
            arg(&obj),
            "--parts",
            PARTS,
            "--masks",
            arg(&render),
            "-o",
            arg(&noisy),
        ]);
        accs.push(accuracy(&read_labels(&noisy.join("labels.npy")), &truth));
    }
    eprintln!("accuracy: exact {acc}, mild {}, heavy {}", accs[0], accs[1]);
    assert!(accs[0] >= 0.95, "mild noise: {}", accs[0]);
    assert!(
        accs[1] >= 0.6 && accs[1] < acc,
        "heavy noise: {} (exact {acc})",
        accs[1]
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("noisy1/labels.json")).unwrap(),
    )
    .unwrap();
    assert!(
        summary["details"]["views_rejected"]
            .to_string()
            .contains('['),
        "{summary}"
    );
}

#[test]
fn named_parts_label_points_directly_and_go_into_a_bundle() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    run(&["synth", "suitcase-carry", "-o", arg(&b), "--clean"]);
    let obj = b.join("objects/suitcase.obj");
    let out = tmp.path().join("named");
    run(&[
        "segment",
        arg(&obj),
        "--parts",
        PARTS,
        "--from-names",
        "-o",
        arg(&out),
        "--bundle",
        arg(&b),
        "--object",
        "suitcase",
    ]);
    let mesh = TriMesh::load(&obj).unwrap();
    let points = read_points(&out.join("points.npy"));
    assert_eq!(read_labels(&out.join("labels.npy")), truth(&mesh, &points));
    let loaded = bundle::LoadedBundle::load(&b, &bundle::LoadOptions::default()).unwrap();
    let o = &loaded.objects[0];
    assert_eq!(o.points.len(), 5000);
    assert!(matches!(
        loaded.manifest.objects[0].parts,
        Some(bundle::manifest::PartsSpec::PointLabels)
    ));
    let names = part_names();
    for (p, &l) in o
        .point_part
        .iter()
        .zip(&read_labels(&out.join("labels.npy")))
    {
        // the bundle's parts are in PAG order; map back by name
        let name = if *p < 0 {
            None
        } else {
            Some(&o.parts[*p as usize])
        };
        assert_eq!(name, (l >= 0).then(|| &names[l as usize]));
    }
}

#[test]
fn bad_segment_input_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let obj = suitcase(tmp.path());
    let render = tmp.path().join("views");
    run(&[
        "segment",
        arg(&obj),
        "--parts",
        PARTS,
        "--render",
        arg(&render),
        "--size",
        "120x80",
        "--samples",
        "500",
    ]);
    // a part folder that is not a part
    std::fs::create_dir_all(render.join("masks/lid")).unwrap();
    let vote_fails = |out: &str| {
        let (_, err, code) = hoipage(&[
            "segment",
            arg(&obj),
            "--parts",
            PARTS,
            "--masks",
            arg(&render),
            "-o",
            arg(&tmp.path().join(out)),
        ]);
        assert_ne!(code, 0, "segment --masks should fail");
        err
    };
    let err = vote_fails("o1");
    assert!(
        err.contains("masks/lid") && err.contains("not one of the parts"),
        "{err}"
    );
    std::fs::remove_dir_all(render.join("masks/lid")).unwrap();
    // a mask of the wrong size
    write_png(
        &render.join("masks/handle/view_002.png"),
        &[255u8; 12],
        4,
        3,
        image::ExtendedColorType::L8,
    );
    let err = vote_fails("o2");
    assert!(
        err.contains("handle/view_002.png")
            && err.contains("view 2")
            && err.contains("4×3")
            && err.contains("120×80"),
        "{err}"
    );
    assert!(!tmp.path().join("o2").exists());
    // a part the bundle's PAG does not have
    let b = tmp.path().join("b");
    run(&["synth", "suitcase-carry", "-o", arg(&b), "--clean"]);
    let (_, err, code) = hoipage(&[
        "segment",
        arg(&obj),
        "--parts",
        "handle,lid",
        "--from-names",
        "--bundle",
        arg(&b),
        "--object",
        "suitcase",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("\"lid\"") && err.contains("pag.json"), "{err}");
}
