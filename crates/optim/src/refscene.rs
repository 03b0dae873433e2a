//! The reference's conformance scene (`tests/data/refscene`: `scene.npz` and
//! `pag.json`), read straight into a [`Problem`] with the scene's initial poses. It is the
//! standard benchmark scene too: 49 frames, a 5,000-point object, a 10,475-vertex person and
//! 2,000 observed points per frame.

use crate::problem::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Problem,
    Similarity,
};
use crate::rotation6d;
use crate::{Pose, Poses};
use bundle::BundleError;
use bundle::npy::Npz;
use geom::{DistanceGrid, PinholeCamera};
use glam::{DVec2, DVec3};
use pag::BodyPart;
use std::path::Path;

fn vec3s(v: &[f64]) -> Vec<DVec3> {
    v.chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

fn vec2s(v: &[f64]) -> Vec<DVec2> {
    v.chunks_exact(2).map(|c| DVec2::new(c[0], c[1])).collect()
}

/// Loads the scene in `dir`. `index` chooses the fast structures to build (none for an exact,
/// reference-conformant problem).
pub fn load(dir: &Path, index: IndexSettings) -> Result<(Problem, Poses), BundleError> {
    let npz_path = dir.join("scene.npz");
    let e = BundleError::from;
    let bad = |x: String| BundleError::new(&npz_path, None, x);
    let z = Npz::read(&dir.join("scene.npz")).map_err(e)?;
    let t = z.i64("num_frames", &[]).map_err(e)?.1[0] as usize;
    let (_, pcd) = z.f64("object_pcd_canonical", &[None, Some(3)]).map_err(e)?;
    let (_, labels) = z.i64("object_pcd_part_label", &[None]).map_err(e)?;
    // Labels index the sorted PAG part names; 3 is unlabeled.
    let parts = vec![
        "body".to_string(),
        "handle".to_string(),
        "wheels".to_string(),
    ];
    let point_part: Vec<i32> = labels
        .iter()
        .map(|&l| if l == 3 { -1 } else { l as i32 })
        .collect();
    let (shape, sdf) = z.f64("object_sdf_grid", &[None, None, None]).map_err(e)?;
    let (_, lo) = z.f64("object_sdf_min", &[Some(3)]).map_err(e)?;
    let (_, hi) = z.f64("object_sdf_max", &[Some(3)]).map_err(e)?;
    let grid = DistanceGrid::from_values(
        DVec3::from_slice(&lo),
        DVec3::from_slice(&hi),
        [shape[0], shape[1], shape[2]],
        sdf.iter().map(|&v| v as f32).collect(),
    )
    .map_err(|x| bad(x.to_string()))?;
    let (_, obs_pts) = z
        .f64("obs_object_points", &[Some(t), None, Some(3)])
        .map_err(e)?;
    let (_, obs_pix) = z
        .f64("obs_object_pixels", &[Some(t), None, Some(2)])
        .map_err(e)?;
    let (ps, part_pts) = z
        .f64("obs_part_points", &[Some(3), Some(t), None, Some(3)])
        .map_err(e)?;
    let (pxs, part_pix) = z
        .f64("obs_part_pixels", &[Some(3), Some(t), None, Some(2)])
        .map_err(e)?;
    let n_obj = obs_pts.len() / t / 3;
    let n_pix = obs_pix.len() / t / 2;
    let frames: Vec<ObjectFrame> = (0..t)
        .map(|f| ObjectFrame {
            points: vec3s(&obs_pts[f * n_obj * 3..(f + 1) * n_obj * 3]),
            pixels: vec2s(&obs_pix[f * n_pix * 2..(f + 1) * n_pix * 2]),
            part_points: (0..3)
                .map(|p| {
                    let s = (p * t + f) * ps[2] * 3;
                    vec3s(&part_pts[s..s + ps[2] * 3])
                })
                .collect(),
            part_pixels: (0..3)
                .map(|p| {
                    let s = (p * t + f) * pxs[2] * 2;
                    vec2s(&part_pix[s..s + pxs[2] * 2])
                })
                .collect(),
        })
        .collect();
    let object = ObjectModel::new(
        "suitcase".into(),
        parts,
        vec3s(&pcd),
        point_part,
        grid,
        true,
        false,
        frames,
        index,
    )
    .map_err(|x| bad(x.to_string()))?;

    let (hs, hv) = z
        .f64("human_vertices", &[Some(t), None, Some(3)])
        .map_err(e)?;
    let mut part_labels = vec![255u8; hs[1]];
    let names =
        std::iter::once(("torso", 12u8)).chain(BodyPart::ALL.iter().map(|p| (p.name(), p.code())));
    for (key, code) in names {
        let (_, idx) = z
            .i64(
                &format!("human_part_{}_idx", key.replace(' ', "_")),
                &[None],
            )
            .map_err(e)?;
        for i in idx {
            let slot = part_labels
                .get_mut(i as usize)
                .ok_or_else(|| bad(format!("human_part_{key}_idx: vertex {i} out of range")))?;
            *slot = code;
        }
    }
    let human = HumanTrack::new("person 1".into(), vec3s(&hv), hs[1], part_labels)
        .map_err(|x| bad(x.to_string()))?;

    let (_, k) = z
        .f64("intrinsics", &[Some(t), Some(3), Some(3)])
        .map_err(e)?;
    let cameras = (0..t)
        .map(|f| {
            let m = &k[f * 9..f * 9 + 9];
            PinholeCamera::from_matrix([[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]])
                .map_err(|x| bad(x.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let pag = bundle::read_pag(&dir.join("pag.json"))?;
    let edges = pag
        .edges
        .iter()
        .filter_map(|e| match e.other {
            // PAG part order (body, handle, wheels) equals the sorted label order.
            pag::ContactTarget::Body(b) => Some(ContactEdge {
                object: 0,
                part: e.object_part.part,
                other: ContactOther::Body {
                    human: 0,
                    part: b.part,
                },
                is_continuous: e.is_continuous,
                is_rel_static: e.is_rel_static,
            }),
            pag::ContactTarget::ObjectPart(_) => None,
        })
        .collect();
    let problem = Problem {
        frame_count: t,
        cameras,
        alignment: vec![Similarity::IDENTITY; t],
        objects: vec![object],
        humans: vec![human],
        edges,
        image_size: None,
        silhouettes: Default::default(),
    };
    problem.validate().map_err(|x| bad(x.to_string()))?;

    let (_, r6) = z.f64("init_rotations_6d", &[Some(t), Some(6)]).map_err(e)?;
    let (_, tr) = z.f64("init_translations", &[Some(t), Some(3)]).map_err(e)?;
    let poses = vec![
        (0..t)
            .map(|f| {
                let mut six = [0.0; 6];
                six.copy_from_slice(&r6[f * 6..f * 6 + 6]);
                Pose {
                    rotation: rotation6d::to_matrix(six),
                    translation: DVec3::from_slice(&tr[f * 3..f * 3 + 3]),
                }
            })
            .collect(),
    ];
    Ok((problem, poses))
}
