//! End-to-end tests of `hoipage optimize` on small bundles written by the tests: it recovers the
//! true poses, writes the documented result, and refuses bad bundles with a clear message and
//! no output.

mod common;

use bundle::npy::{parse_npy, read_npy};
use common::{SceneOptions, hoipage, truth, write_scene};
use std::path::Path;
use std::process::Command;

/// A row-major 4×4 pose as (rotation, translation).
fn rows_to_pose(m: &[f64]) -> (glam::DMat3, glam::DVec3) {
    let r = glam::DMat3::from_cols(
        glam::DVec3::new(m[0], m[4], m[8]),
        glam::DVec3::new(m[1], m[5], m[9]),
        glam::DVec3::new(m[2], m[6], m[10]),
    );
    (r, glam::DVec3::new(m[3], m[7], m[11]))
}

/// Translation error (m) and rotation error (degrees) of a row-major 4×4 pose.
fn pose_error(pred: &[f64], r: glam::DMat3, t: glam::DVec3) -> (f64, f64) {
    let (pr, pt) = rows_to_pose(pred);
    (
        (pt - t).length(),
        optim::so3::angle_between(pr, r).to_degrees(),
    )
}

#[test]
fn optimize_recovers_the_true_poses_and_writes_the_result() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = SceneOptions::default();
    let b = write_scene(&tmp.path().join("scene"), &opts);
    let out = tmp.path().join("result");
    let (stdout, stderr, code) = hoipage(&[
        "optimize",
        b.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--steps",
        "300",
        "--yaw",
        "0,180",
        "--json",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["restart_losses"].as_array().unwrap().len(), 2);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["hoipage_result"], 1);
    assert_eq!(result["objects"][0], "suitcase");
    assert_eq!(result["bundle"], "../scene/scene.json");
    assert_eq!(
        result["loss_history"]["restarts"][0]["total"]
            .as_array()
            .unwrap()
            .len(),
        300
    );
    assert!(result["settings"]["terms"]["nocontact"].is_object());
    let chosen = result["chosen_restart"].as_u64().unwrap() as usize;
    let losses: Vec<f64> = result["restarts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["final_loss"].as_f64().unwrap())
        .collect();
    assert!(
        losses.iter().all(|&l| l >= losses[chosen]),
        "the chosen restart has the lowest final loss: {losses:?}"
    );
    let poses = read_npy(&out.join("poses.npy")).unwrap();
    assert_eq!(poses.shape, vec![1, opts.frames, 4, 4]);
    let v = poses.to_f64();
    for t in 0..opts.frames {
        let (_, tr) = truth(&opts, t);
        let (dt, _) = pose_error(&v[t * 16..t * 16 + 16], glam::DMat3::IDENTITY, tr);
        assert!(dt < 0.02, "frame {t}: translation off by {dt:.3} m");
    }
    // The test object is symmetric under a half turn (its handle is centred): the rotation is
    // judged modulo its symmetry, as `hoipage eval` reports it.
    let (json, err, code) = hoipage(&["eval", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&json).unwrap();
    let e = &m["results"][0]["metrics"]["pose_errors"][0];
    assert!(
        !e["symmetry"].as_array().unwrap().is_empty(),
        "the half turn is detected: {e}"
    );
    let worst = e["rotation_sym_max_deg"].as_f64().unwrap();
    assert!(worst < 3.0, "rotation off by {worst:.2}° modulo symmetry");
    assert!(Path::new(&out.join("restarts/poses_1.npy")).exists());
}

/// `hoipage optimize BUNDLE -o OUT --force --quiet --init truth --steps 1 EXTRA…`.
fn one_step_from_truth(bundle: &Path, out: &Path, extra: &[&str]) -> (String, String, i32) {
    let mut args = vec![
        "optimize",
        bundle.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--force",
        "--quiet",
        "--init",
        "truth",
        "--steps",
        "1",
    ];
    args.extend_from_slice(extra);
    hoipage(&args)
}

#[test]
fn lifting_flags_on_a_lifted_bundle_are_named_as_changing_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let b = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let out = tmp.path().join("result");
    let run = |extra: &[&str]| one_step_from_truth(&b, &out, extra);
    let warning = "apply to raw-only bundles and change nothing here";
    let (stdout, stderr, code) = run(&["--points", "750"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stderr.contains(warning), "{stderr}");
    let (_, stderr, code) = run(&["--no-erode"]);
    assert_eq!(code, 0);
    assert!(stderr.contains(warning), "{stderr}");
    let (_, stderr, code) = run(&[]);
    assert_eq!(code, 0);
    assert!(!stderr.contains(warning), "{stderr}");
}

#[test]
fn the_grid_cell_limit_is_recorded_and_a_bad_one_refused_before_any_output() {
    let tmp = tempfile::tempdir().unwrap();
    let b = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let out = tmp.path().join("result");
    let run = |cell: &str| one_step_from_truth(&b, &out, &["--grid-cell", cell]);
    for bad in ["-0.01", "NaN", "inf"] {
        let (stdout, stderr, code) = run(bad);
        assert_ne!(code, 0, "{bad}: {stdout}");
        assert!(stderr.contains("--grid-cell"), "{bad}: {stderr}");
        assert!(!out.exists(), "{bad}: output left behind");
    }
    let (stdout, stderr, code) = run("0.004");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["settings"]["index"]["distance_grid_max_cell"], 0.004);
}

#[test]
fn init_truth_starts_one_restart_at_the_ground_truth_and_needs_one() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = SceneOptions::default();
    let b = write_scene(&tmp.path().join("scene"), &opts);
    let out = tmp.path().join("result");
    let run = |steps: &str| {
        hoipage(&[
            "optimize",
            b.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--force",
            "--init",
            "truth",
            "--steps",
            steps,
            "--learning-rate",
            "1e-12",
        ])
    };
    let (stdout, stderr, code) = run("1");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    let restarts = result["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1);
    assert_eq!(restarts[0]["start"], "truth");
    assert_eq!(result["settings"]["init"], "truth");
    // A vanishing step leaves the truth where it was.
    let v = read_npy(&out.join("poses.npy")).unwrap().to_f64();
    for t in 0..opts.frames {
        let (r, tr) = truth(&opts, t);
        let (dt, dr) = pose_error(&v[t * 16..t * 16 + 16], r, tr);
        assert!(dt < 1e-6 && dr < 1e-4, "frame {t}: {dt} m, {dr}°");
    }
    // Without ground truth it is refused before anything is written.
    edit_manifest(&b, |m| {
        m.as_object_mut().unwrap().remove("ground_truth");
    });
    std::fs::remove_dir_all(&out).unwrap();
    let (_, stderr, code) = run("1");
    assert_ne!(code, 0);
    assert!(
        stderr.contains("--init truth needs the bundle's ground truth"),
        "{stderr}"
    );
    assert!(!out.exists(), "no output left behind");
}

#[test]
fn bad_bundles_are_refused_with_the_file_and_field_and_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    type Breaker = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Breaker, &str)> = vec![
        (
            "missing vertices file",
            Box::new(|d: &Path| {
                std::fs::remove_file(d.join("humans/person_1_vertices.npy")).unwrap()
            }),
            "person_1_vertices.npy",
        ),
        (
            "zero frames",
            Box::new(|d: &Path| edit_manifest(d, |m| m["frame_count"] = 0.into())),
            "frame_count",
        ),
        (
            "wrong shape",
            Box::new(|d: &Path| {
                std::fs::write(
                    d.join("humans/person_1_parts.npy"),
                    bundle::npy::encode_npy(&[3], &[1u8, 1, 1]),
                )
                .unwrap()
            }),
            "person_1_parts.npy",
        ),
        (
            "NaN vertices",
            Box::new(|d: &Path| {
                let a = parse_npy(&std::fs::read(d.join("humans/person_1_vertices.npy")).unwrap())
                    .unwrap();
                let mut v = a.to_f64();
                v[7] = f64::NAN;
                std::fs::write(
                    d.join("humans/person_1_vertices.npy"),
                    bundle::npy::encode_npy(&a.shape, &v),
                )
                .unwrap();
            }),
            "person_1_vertices.npy",
        ),
        (
            "edge part without points",
            Box::new(|d: &Path| {
                let obj = std::fs::read_to_string(d.join("objects/suitcase.obj")).unwrap();
                std::fs::write(
                    d.join("objects/suitcase.obj"),
                    obj.replace("o handle", "o lid"),
                )
                .unwrap();
            }),
            "no points labelled with part \"handle\"",
        ),
        (
            "person without vertices",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    m["humans"][0].as_object_mut().unwrap().remove("vertices");
                })
            }),
            "humans[0].vertices",
        ),
        (
            "unknown object",
            Box::new(|d: &Path| edit_manifest(d, |m| m["objects"][0]["name"] = "bag".into())),
            "objects[0].name",
        ),
        (
            "misspelt observation key",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    let o = m["observations"]["objects"].as_object_mut().unwrap();
                    let v = o.remove("suitcase").unwrap();
                    o.insert("suitcse".into(), v);
                })
            }),
            "observations.objects.suitcse",
        ),
        (
            "a trillion frames",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| m["frame_count"] = 1_000_000_000_000u64.into())
            }),
            "frame_count",
        ),
        (
            "mesh outside the bundle",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    m["objects"][0]["mesh"] = "../elsewhere/suitcase.obj".into()
                })
            }),
            "stay inside the bundle",
        ),
        (
            "absolute array path",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| m["humans"][0]["vertices"] = "/dev/zero".into())
            }),
            "absolute path",
        ),
        (
            "a device as an array",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    m["humans"][0]["vertices"] = "/dev/zero".into();
                    m["allow_outside_paths"] = true.into();
                })
            }),
            "not a regular file",
        ),
        (
            "a pipe as an array",
            Box::new(|d: &Path| {
                let fifo = d.join("humans/person_1_vertices.npy");
                std::fs::remove_file(&fifo).unwrap();
                let ok = std::process::Command::new("mkfifo")
                    .arg(&fifo)
                    .status()
                    .unwrap();
                assert!(ok.success());
            }),
            "pipe",
        ),
        (
            "integer vertices",
            Box::new(|d: &Path| {
                let p = d.join("humans/person_1_vertices.npy");
                let a = parse_npy(&std::fs::read(&p).unwrap()).unwrap();
                let v: Vec<i64> = a.to_f64().iter().map(|x| (x * 1000.0) as i64).collect();
                std::fs::write(&p, bundle::npy::encode_npy(&a.shape, &v)).unwrap();
            }),
            "expected floats",
        ),
        (
            "a frame template with a 65536-digit padding",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    m["observations"]["point_maps"] =
                        serde_json::json!({"path": "p_{frame:065536}.npy"});
                })
            }),
            "observations.point_maps.path",
        ),
        (
            "non-rigid initial rotations",
            Box::new(|d: &Path| {
                std::fs::write(
                    d.join("init.npy"),
                    bundle::npy::encode_npy(&[1, 1, 3, 3], &[0.0f64; 9]),
                )
                .unwrap();
                edit_manifest(d, |m| {
                    m["init"] = serde_json::json!({"rotations": "init.npy"})
                });
            }),
            "orthonormal",
        ),
        (
            "no initial rotations",
            Box::new(|d: &Path| {
                std::fs::write(
                    d.join("init.npy"),
                    bundle::npy::encode_npy::<f64>(&[0, 1, 3, 3], &[]),
                )
                .unwrap();
                edit_manifest(d, |m| {
                    m["init"] = serde_json::json!({"rotations": "init.npy"})
                });
            }),
            "K = 0",
        ),
        (
            "a mirrored ground-truth pose",
            Box::new(|d: &Path| {
                let p = d.join("gt/poses.npy");
                let a = parse_npy(&std::fs::read(&p).unwrap()).unwrap();
                let mut v = a.to_f64();
                v[0] = -v[0];
                v[4] = -v[4];
                v[8] = -v[8];
                std::fs::write(&p, bundle::npy::encode_npy(&a.shape, &v)).unwrap();
            }),
            "determinant",
        ),
        (
            "left-handed axes",
            Box::new(|d: &Path| {
                edit_manifest(d, |m| {
                    m["axes"] = serde_json::json!({"x": "right", "y": "up", "z": "forward"})
                })
            }),
            "left-handed",
        ),
    ];
    for (what, break_it, expect) in cases {
        let dir = tmp.path().join(what.replace(' ', "_"));
        write_scene(
            &dir,
            &SceneOptions {
                frames: 4,
                ..Default::default()
            },
        );
        break_it(&dir);
        let out = dir.join("result");
        let (stdout, stderr, code) = hoipage(&[
            "optimize",
            dir.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--steps",
            "5",
            "--quiet",
        ]);
        assert_eq!(code, 2, "{what}: exit {code}\n{stdout}\n{stderr}");
        assert!(
            stderr.contains(expect),
            "{what}: message should name {expect:?}:\n{stderr}"
        );
        assert!(!out.exists(), "{what}: no output may be left behind");
    }
}

fn edit_manifest(dir: &Path, f: impl Fn(&mut serde_json::Value)) {
    let p = dir.join("scene.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut m);
    std::fs::write(&p, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// The shipped example (README's main command) is this generator's output; regenerate it with
/// `cargo test --test optimize -- --ignored regenerate_example_bundle`.
#[test]
#[ignore]
fn regenerate_example_bundle() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/examples/suitcase");
    write_scene(&dir, &example_options());
}

fn example_options() -> SceneOptions {
    SceneOptions {
        frames: 49,
        seed: 7,
        yaw_deg: 25.0,
        samples: 1500,
    }
}

#[test]
fn the_shipped_example_is_what_the_generator_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let fresh = write_scene(&tmp.path().join("suitcase"), &example_options());
    let shipped =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/examples/suitcase");
    for rel in [
        "scene.json",
        "pag.json",
        "objects/suitcase.obj",
        "observed/suitcase.npz",
        "humans/person_1_vertices.npy",
        "humans/person_1_parts.npy",
        "gt/poses.npy",
    ] {
        let (a, b) = (
            std::fs::read(fresh.join(rel)).unwrap(),
            std::fs::read(shipped.join(rel)).unwrap_or_default(),
        );
        if rel.ends_with(".npz") {
            // Zip members carry timestamps: compare the arrays.
            let (x, y) = (
                bundle::npy::Npz::read(&fresh.join(rel)).unwrap(),
                bundle::npy::Npz::read(&shipped.join(rel)).unwrap(),
            );
            assert_eq!(x.arrays, y.arrays, "{rel} differs; regenerate the example");
        } else {
            assert!(a == b, "{rel} differs; regenerate the example");
        }
    }
}

#[test]
fn ctrl_c_stops_cleanly_and_keeps_the_best_so_far() {
    let tmp = tempfile::tempdir().unwrap();
    let b = write_scene(&tmp.path().join("scene"), &SceneOptions::default());
    let out = tmp.path().join("result");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args([
            "optimize",
            b.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--steps",
            "1000000",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the optimisation has started (it says so on stderr), a little later.
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while std::io::BufRead::read_line(&mut stderr, &mut line).unwrap() > 0
        && !line.starts_with("optimizing")
    {
        line.clear();
    }
    assert!(line.starts_with("optimizing"), "no start line");
    std::thread::sleep(std::time::Duration::from_millis(500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stdout)
    );
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["interrupted"], true);
    let steps = result["restarts"][0]["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 1_000_000, "{steps}");
    assert!(out.join("poses.npy").exists());
}

/// The same scene declared in OpenGL axes (x right, y up, z backward): every world-space array
/// is flipped on load and the result is written back in OpenGL axes, matching the flipped truth.
#[test]
fn a_bundle_in_opengl_axes_gives_the_same_poses_in_its_own_axes() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = SceneOptions {
        frames: 8,
        ..Default::default()
    };
    let dir = write_scene(&tmp.path().join("gl"), &opts);
    let flip = |v: &mut [f64], stride: usize| {
        for row in v.chunks_exact_mut(stride) {
            row[1] = -row[1];
            row[2] = -row[2];
        }
    };
    // Vertices and observed points: (x, y, z) → (x, −y, −z).
    let p = dir.join("humans/person_1_vertices.npy");
    let a = read_npy(&p).unwrap();
    let mut v = a.to_f64();
    flip(&mut v, 3);
    std::fs::write(&p, bundle::npy::encode_npy(&a.shape, &v)).unwrap();
    let npz_path = dir.join("observed/suitcase.npz");
    let z = bundle::npy::Npz::read(&npz_path).unwrap();
    let mut w = bundle::npy::NpzWriter::new();
    for (name, arr) in &z.arrays {
        if name == "points" {
            let mut pts = arr.to_f64();
            flip(&mut pts, 3);
            w.add(name, &arr.shape, &pts);
        } else if arr.dtype.is_float() {
            w.add(name, &arr.shape, &arr.to_f64());
        } else {
            w.add(name, &arr.shape, &arr.to_i64().unwrap());
        }
    }
    std::fs::write(&npz_path, w.finish()).unwrap();
    // Truth: R_gl = C·R, t_gl = C·t with C = diag(1, −1, −1).
    let gt_path = dir.join("gt/poses.npy");
    let g = read_npy(&gt_path).unwrap();
    let mut m = g.to_f64();
    for pose in m.chunks_exact_mut(16) {
        for col in 0..4 {
            pose[4 + col] = -pose[4 + col];
            pose[8 + col] = -pose[8 + col];
        }
    }
    std::fs::write(&gt_path, bundle::npy::encode_npy(&g.shape, &m)).unwrap();
    let mp = dir.join("scene.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&mp).unwrap()).unwrap();
    manifest["axes"] = "opengl".into();
    std::fs::write(&mp, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();

    let out = tmp.path().join("result");
    let (stdout, stderr, code) = hoipage(&[
        "optimize",
        dir.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--steps",
        "300",
        "--yaw",
        "0",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let pred = read_npy(&out.join("poses.npy")).unwrap().to_f64();
    for t in 0..opts.frames {
        let (r, tr) = rows_to_pose(&m[t * 16..t * 16 + 16]);
        let (dt, angle) = pose_error(&pred[t * 16..t * 16 + 16], r, tr);
        assert!(dt < 0.02, "frame {t}: {dt:.3} m off in OpenGL axes");
        assert!(angle < 3.0, "frame {t}: {angle:.2}° off in OpenGL axes");
    }
}

/// A person can be given as the shipped body plus GVHMR-style motion parameters; the bundle
/// then holds the skinned vertices, the body's faces and its part labels. Bad body entries
/// name the field.
#[test]
fn a_person_given_as_a_body_model_and_motion_is_skinned_at_load() {
    use body::clips::{Clip, grounded};
    use bundle::body::{Body, encode_motion};
    use bundle::{LoadOptions, LoadedBundle};
    use glam::{DMat3, DVec3};

    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("scene");
    let o = SceneOptions::default();
    write_scene(&dir, &o);
    // The clip lives in SMPL-X's y-up world; turn it into the camera's OpenCV frame (a half
    // turn about x) 3 m in front of the camera, as GVHMR's in-camera parameters are.
    let body = Body::shipped();
    let flip = DMat3::from_rotation_x(std::f64::consts::PI);
    let pelvis = body.model.shape(&[]).joints[1];
    let mut m = grounded(&body.model, body.skeleton, &Clip::StandHold.motion()).transformed(
        flip,
        DVec3::new(0.0, 0.9, 3.0),
        pelvis,
    );
    m.global_orient.truncate(o.frames);
    m.body_pose.truncate(o.frames);
    m.transl.truncate(o.frames);
    std::fs::write(dir.join("humans/person_1_motion.npz"), encode_motion(&m)).unwrap();
    let set_human = |h: serde_json::Value| {
        edit_manifest(&dir, |j| j["humans"][0] = h.clone());
    };
    set_human(serde_json::json!({
        "name": "person 1",
        "body_model": {"kind": "hoipage-body"},
        "motion": "humans/person_1_motion.npz"
    }));
    let b = LoadedBundle::load(&dir.join("scene.json"), &LoadOptions::default()).unwrap();
    let h = &b.humans[0];
    let expect = body.pose_motion(&m);
    assert_eq!(h.vertex_count, body.model.template.len());
    assert_eq!(h.part_labels, body.part_labels);
    assert_eq!(h.faces.as_ref().unwrap().len(), body.model.faces.len());
    for (got, want) in h.vertices.iter().zip(expect.iter().flatten()) {
        assert!((*got - want.as_dvec3()).length() < 1e-6);
    }
    // Upright in the camera frame: the head is above (smaller y than) the feet, 3 m away.
    let head_y = h.vertices[..h.vertex_count]
        .iter()
        .zip(&h.part_labels)
        .filter(|(_, l)| **l == body::parts::code::HEAD)
        .map(|(v, _)| v.y)
        .fold(f64::INFINITY, f64::min);
    assert!(head_y < -0.5, "head at y = {head_y}");

    for (human, expect) in [
        (
            serde_json::json!({"name": "person 1", "body_model": {"kind": "smplx"}, "motion": "humans/person_1_motion.npz"}),
            "humans[0].body_model.path",
        ),
        (
            serde_json::json!({"name": "person 1", "body_model": {"kind": "smpl"}, "motion": "humans/person_1_motion.npz"}),
            "humans[0].body_model.kind",
        ),
        (
            serde_json::json!({"name": "person 1", "body_model": {"kind": "hoipage-body"}}),
            "humans[0].motion",
        ),
        (
            serde_json::json!({"name": "person 1", "body_model": {"kind": "smplx", "path": "nowhere.npz"}, "motion": "humans/person_1_motion.npz"}),
            "nowhere.npz",
        ),
    ] {
        set_human(human);
        let e = LoadedBundle::load(&dir.join("scene.json"), &LoadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(expect), "{expect}: {e}");
    }
    // A motion with the wrong number of frames names the file and the frame count.
    m.global_orient.pop();
    m.body_pose.pop();
    m.transl.pop();
    std::fs::write(dir.join("humans/person_1_motion.npz"), encode_motion(&m)).unwrap();
    set_human(serde_json::json!({
        "name": "person 1",
        "body_model": {"kind": "hoipage-body"},
        "motion": "humans/person_1_motion.npz"
    }));
    let e = LoadedBundle::load(&dir.join("scene.json"), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("person_1_motion.npz") && e.contains("11 frames"),
        "{e}"
    );
}
