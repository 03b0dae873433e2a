//! Everything a metric reads, written out as plain arrays (`hoipage eval --inputs DIR`), so that
//! an implementation outside hoipage (`tools/check_metrics.py`) recomputes every number from the
//! same inputs: the meshes and part labels, the canonical points the pose errors use, the
//! symmetry elements, the people's vertices and part labels, the poses, the cameras and the PAG
//! edges, all in hoipage's internal frame (docs/metrics.md, "Reproducing the numbers").

use crate::error::Result;
use crate::eval::{declared_symmetry, load_scene};
use crate::fs::open_output;
use crate::progress::Progress;
use optim::problem::ContactOther;
use std::path::{Path, PathBuf};

/// Writes the inputs of the metrics of `result` (a result folder, or a bundle whose ground truth
/// or, with `poses_file`, whose other system's motion is evaluated) into the new folder `dir`;
/// `gt` as for [`crate::evaluate_results`]. Returns the folder.
pub fn write_eval_inputs(
    result: &Path,
    poses_file: Option<&Path>,
    gt: Option<&Path>,
    dir: &Path,
    force: bool,
    progress: &dyn Progress,
) -> Result<PathBuf> {
    let mut inputs = vec![result.to_path_buf()];
    inputs.extend(poses_file.map(Path::to_path_buf));
    inputs.extend(gt.map(Path::to_path_buf));
    let out = open_output(
        dir,
        bundle::OutputKind::EvalInputs,
        force,
        &inputs,
        progress,
    )?;
    let scene = load_scene(result, poses_file, gt)?;
    let (b, problem) = (&scene.bundle, &scene.problem);
    let t = problem.frame_count;
    let pose_rows = |poses: &optim::Poses| -> Vec<f64> {
        poses
            .iter()
            .flat_map(|track| track.iter().flat_map(|p| p.to_rows().into_iter().flatten()))
            .collect()
    };
    out.write_npy(
        "poses.npy",
        &[scene.poses.len(), t, 4, 4],
        &pose_rows(&scene.poses),
    )?;
    if let Some(truth) = &scene.truth {
        out.write_npy("truth.npy", &[truth.len(), t, 4, 4], &pose_rows(truth))?;
    }
    let cameras: Vec<f64> = problem
        .cameras
        .iter()
        .flat_map(|c| [c.fx, c.fy, c.cx, c.cy])
        .collect();
    out.write_npy("cameras.npy", &[problem.cameras.len(), 4], &cameras)?;
    let mut objects = Vec::new();
    for (k, ((o, loaded), spec)) in problem
        .objects
        .iter()
        .zip(&b.objects)
        .zip(&b.manifest.objects)
        .enumerate()
    {
        let positions: Vec<f64> = loaded
            .mesh
            .positions()
            .iter()
            .flat_map(|p| p.as_dvec3().to_array())
            .collect();
        let triangles: Vec<i64> = loaded
            .mesh
            .triangles()
            .iter()
            .flat_map(|t| t.map(i64::from))
            .collect();
        let stem = format!("object_{k}");
        out.write_npy(
            &format!("{stem}_positions.npy"),
            &[positions.len() / 3, 3],
            &positions,
        )?;
        out.write_npy(
            &format!("{stem}_triangles.npy"),
            &[triangles.len() / 3, 3],
            &triangles,
        )?;
        if let Some(fp) = &loaded.face_part {
            let v: Vec<i64> = fp.iter().map(|&x| i64::from(x)).collect();
            out.write_npy(&format!("{stem}_face_part.npy"), &[v.len()], &v)?;
        }
        let points: Vec<f64> = o.points.iter().flat_map(|p| p.to_array()).collect();
        out.write_npy(&format!("{stem}_points.npy"), &[o.points.len(), 3], &points)?;
        let labels: Vec<i64> = o.point_part.iter().map(|&x| i64::from(x)).collect();
        out.write_npy(&format!("{stem}_point_part.npy"), &[labels.len()], &labels)?;
        let (group, source) = eval::symmetry_group(&o.points, declared_symmetry(spec).as_ref());
        let elements: Vec<f64> = group
            .elements
            .iter()
            // Row-major 3 × 3: the transpose's columns are the rows.
            .flat_map(|m| m.transpose().to_cols_array())
            .collect();
        out.write_npy(
            &format!("{stem}_symmetry.npy"),
            &[group.elements.len(), 3, 3],
            &elements,
        )?;
        objects.push(serde_json::json!({
            "name": o.name,
            "parts": o.parts,
            "up": loaded.up.to_array(),
            "symmetry_source": source,
            "face_part": loaded.face_part.is_some(),
        }));
    }
    let mut people = Vec::new();
    for (k, h) in problem.humans.iter().enumerate() {
        let v: Vec<f64> = h.vertices.iter().flat_map(|p| p.to_array()).collect();
        out.write_npy(
            &format!("person_{k}_vertices.npy"),
            &[t, h.vertex_count, 3],
            &v,
        )?;
        let parts: Vec<i64> = h.part_labels.iter().map(|&x| i64::from(x)).collect();
        out.write_npy(&format!("person_{k}_parts.npy"), &[parts.len()], &parts)?;
        people.push(serde_json::json!({ "name": h.name }));
    }
    let edges: Vec<serde_json::Value> = problem
        .edges
        .iter()
        .map(|e| {
            let other = match e.other {
                ContactOther::Body { human, part } => serde_json::json!({
                    "kind": "body", "person": human, "body_part_code": part.code(),
                }),
                ContactOther::ObjectPart { object, part } => serde_json::json!({
                    "kind": "object", "object": object, "part": part,
                }),
            };
            serde_json::json!({
                "object": e.object,
                "part": e.part,
                "other": other,
                "continuous": e.is_continuous,
            })
        })
        .collect();
    out.write_json(
        "inputs.json",
        &serde_json::json!({
            "frame_count": t,
            "fps": b.manifest.fps,
            "objects": objects,
            "people": people,
            "edges": edges,
            "settings": {
                "contact_distance_m": eval::CONTACT_DISTANCE,
                "part_contact_thresholds_m": eval::PART_CONTACT_THRESHOLDS,
                "inside_tolerance_m": eval::INSIDE_TOLERANCE,
                "pose_error_points": eval::pose::POSE_ERROR_POINTS,
                "diameter_points": eval::pose::DIAMETER_POINTS,
                "pass_thresholds": eval::pose::PASS_THRESHOLDS,
            },
        }),
    )?;
    Ok(out.commit()?)
}
