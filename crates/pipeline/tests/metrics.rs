//! The metrics on motion from outside hoipage: a pose file written by hand scores what the
//! same poses score as a ground truth, and a fit that buries the hands scores worse than the
//! truth on contact and on penetration (docs/metrics.md).

use bundle::{LoadOptions, LoadedBundle};
use glam::DVec3;
use pipeline::{Silent, SynthOptions};
use std::path::Path;

/// The motion file of `poses` (internal frame) for `bundle`, as JSON in the bundle's axes.
fn pose_json(bundle: &LoadedBundle, poses: &geom::Poses, people: Option<&[DVec3]>) -> String {
    let objects: serde_json::Map<String, serde_json::Value> = bundle
        .objects
        .iter()
        .zip(poses)
        .map(|(o, track)| {
            let frames: Vec<Vec<Vec<f64>>> = track
                .iter()
                .map(|p| {
                    let r = bundle.axes.rotation_out(p.rotation);
                    let t = bundle.axes.point_out(p.translation);
                    (0..4)
                        .map(|i| {
                            if i == 3 {
                                vec![0.0, 0.0, 0.0, 1.0]
                            } else {
                                vec![r.col(0)[i], r.col(1)[i], r.col(2)[i], t[i]]
                            }
                        })
                        .collect()
                })
                .collect();
            (o.name.clone(), serde_json::json!(frames))
        })
        .collect();
    let mut doc = serde_json::json!({ "objects": objects });
    if let Some(vertices) = people {
        let h = &bundle.humans[0];
        let frames: Vec<Vec<[f64; 3]>> = vertices
            .chunks(h.vertex_count)
            .map(|f| {
                f.iter()
                    .map(|v| bundle.axes.point_out(*v).to_array())
                    .collect()
            })
            .collect();
        doc["people"] = serde_json::json!({ h.name.clone(): frames });
    }
    doc.to_string()
}

fn synth(scene: &str, dir: &Path) {
    let options = SynthOptions {
        scene: scene.into(),
        ..SynthOptions::default()
    };
    pipeline::synthesize(dir, &options, &Silent).expect("synthesizes");
}

#[test]
fn buried_hands_score_worse_than_the_truth_and_a_hand_written_pose_file_scores_like_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("box-push");
    synth("box-push", &dir);
    let bundle = LoadedBundle::load(&dir, &LoadOptions::default()).expect("loads");
    let truth = bundle.ground_truth.clone().expect("ground truth");

    // The truth as another system would write it.
    let truth_file = tmp.path().join("truth.json");
    std::fs::write(&truth_file, pose_json(&bundle, &truth, None)).expect("written");
    // Each hand moved 3.4 cm into the box along the normal of the face it rests on, in every
    // frame: both sink into it.
    let person = &bundle.humans[0];
    let points = &bundle.objects[0].points;
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let (middle, half) = ((lo + hi) * 0.5, (hi - lo) * 0.5);
    let mut sunk_vertices = person.vertices.clone();
    for (t, frame) in sunk_vertices.chunks_mut(person.vertex_count).enumerate() {
        let pose = truth[0][t];
        for hand in [0u8, 1] {
            let idx: Vec<usize> = (0..person.vertex_count)
                .filter(|&v| person.part_labels[v] == hand)
                .collect();
            let at = idx.iter().map(|&v| frame[v]).sum::<DVec3>() / idx.len() as f64;
            let local = (pose.apply_inverse(at) - middle) / half;
            let axis = local.abs().max_position();
            let mut outward = DVec3::ZERO;
            outward[axis] = local[axis].signum();
            let inwards = -(pose.rotation * outward);
            for v in idx {
                frame[v] += 0.034 * inwards;
            }
        }
    }
    let buried_file = tmp.path().join("buried.json");
    std::fs::write(
        &buried_file,
        pose_json(&bundle, &truth, Some(&sunk_vertices)),
    )
    .expect("written");

    let own = pipeline::evaluate_results(std::slice::from_ref(&dir), None).expect("evaluates");
    let outside = pipeline::evaluate_motions(&dir, &[truth_file, buried_file], None)
        .expect("evaluates the pose files");
    let (gt, as_file, sunk) = (
        &own.results[0].metrics,
        &outside.results[0].metrics,
        &outside.results[1].metrics,
    );
    assert_eq!(gt.part_contact_accuracy, as_file.part_contact_accuracy);
    assert!((gt.part_contact_distance - as_file.part_contact_distance).abs() < 1e-9);
    assert!((gt.non_collision - as_file.non_collision).abs() < 1e-12);
    let errors = as_file
        .pose_errors
        .as_ref()
        .expect("the bundle has ground truth");
    assert!(errors[0].rotation_max_deg < 1e-4 && errors[0].translation_max_cm < 1e-6);

    // Contact: the truth's hands rest on the box; buried ones are not "in contact".
    assert!(
        gt.part_contact_accuracy[0] > 0.95,
        "{:?}",
        gt.part_contact_accuracy
    );
    assert!(
        sunk.part_contact_accuracy[0] < gt.part_contact_accuracy[0] - 0.5,
        "buried {:?} vs truth {:?}",
        sunk.part_contact_accuracy,
        gt.part_contact_accuracy
    );
    assert!(sunk.part_contact_distance > gt.part_contact_distance);
    // Penetration as depth: centimetres, not a vertex count.
    assert!(
        gt.penetration.max_depth_cm < 0.5,
        "{:?}",
        gt.penetration.max_depth_cm
    );
    assert!(
        sunk.penetration.max_depth_cm > 2.0,
        "{:?}",
        sunk.penetration.max_depth_cm
    );
    let hand = |m: &eval::Metrics| {
        m.penetration
            .body_parts
            .iter()
            .filter(|p| p.part.ends_with("hand"))
            .map(|p| p.max_depth_cm)
            .fold(0.0, f64::max)
    };
    assert!(hand(sunk) > 2.0 && hand(gt) < 0.5);
    assert!(sunk.non_collision < gt.non_collision);
    // Every edge is measured on the part's triangles (the synthetic parts come from mesh groups).
    assert!(gt.edges.iter().all(|e| e.part_surface == "triangles"));
    assert!(
        sunk.edges
            .iter()
            .all(|e| e.per_frame_signed.iter().all(|d| *d < 0.0))
    );
}

#[test]
fn bad_pose_files_name_the_file_the_entry_and_what_was_expected() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("box-push");
    synth("box-push", &dir);
    let frames = LoadedBundle::load(&dir, &LoadOptions::default())
        .expect("loads")
        .manifest
        .frame_count;
    let pose = |scale: f64| {
        vec![
            vec![scale, 0.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0, 0.0],
            vec![0.0, 0.0, 1.0, 2.0],
            vec![0.0, 0.0, 0.0, 1.0],
        ]
    };
    let identity = vec![pose(1.0)];
    let every_frame = vec![pose(1.0); frames];
    let scaled = vec![pose(2.0); frames];
    let cases: Vec<(&str, serde_json::Value, &str)> = vec![
        ("missing", serde_json::json!({"objects": {}}), "objects/box"),
        (
            "unknown",
            serde_json::json!({"objects": {"box": every_frame, "sofa": identity}}),
            "names no object",
        ),
        (
            "frames",
            serde_json::json!({"objects": {"box": identity}}),
            "expected (",
        ),
        (
            "scaled",
            serde_json::json!({"objects": {"box": scaled}}),
            "orthonormal",
        ),
        (
            "person",
            serde_json::json!({"objects": {"box": every_frame}, "people": {"person 1": [[[0.0, 0.0, 0.0]]]}}),
            "vertex count",
        ),
        (
            "ragged",
            serde_json::json!({"objects": {"box": [[[1.0, 0.0], [0.0]]]}}),
            "ragged",
        ),
    ];
    for (name, doc, want) in cases {
        let file = tmp.path().join(format!("{name}.json"));
        std::fs::write(&file, doc.to_string()).expect("written");
        let e = pipeline::evaluate_motions(&dir, std::slice::from_ref(&file), None)
            .expect_err(name)
            .to_string();
        assert!(
            e.contains(&format!("{name}.json")) && e.contains(want),
            "{name}: {e}"
        );
    }
    let other = tmp.path().join("poses.txt");
    std::fs::write(&other, "").expect("written");
    let e = pipeline::evaluate_motions(&dir, &[other], None).expect_err("a text file");
    assert!(e.to_string().contains(".npz or .json"), "{e}");
}
