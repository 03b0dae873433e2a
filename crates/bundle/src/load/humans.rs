//! A person entry: per-frame vertices given as arrays, or a body model posed by its motion.

use super::arrays::{floats, ints, rows3, shaped};
use super::{BundleError, LoadContext, LoadedHuman};
use crate::manifest::{BodyModelSpec, HumanSpec, MotionSpec};

/// Person `i` of the manifest: per-frame vertices (given, or posed from a body model and its
/// motion), triangles and body-part codes, in the internal frame.
pub(crate) fn load_human(
    ctx: &LoadContext,
    i: usize,
    spec: &HumanSpec,
) -> Result<LoadedHuman, BundleError> {
    let (files, mp, t, axes) = (
        ctx.files,
        ctx.manifest_path,
        ctx.manifest.frame_count,
        &ctx.axes,
    );
    let key = |k: &str| Some(format!("humans[{i}].{k}"));
    if let Some(bm) = &spec.body_model {
        return load_model_human(ctx, i, spec, bm);
    }
    if spec.motion.is_some() {
        return Err(BundleError::new(
            mp,
            key("motion"),
            "motion parameters need a \"body_model\" next to them",
        ));
    }
    let rel = spec.vertices.as_ref().ok_or_else(|| {
        BundleError::new(
            mp,
            key("vertices"),
            "missing; expected a (T, V, 3) array of per-frame vertices, or a \"body_model\" and \"motion\"",
        )
    })?;
    let (p, a) = files.array(rel)?;
    shaped(&p, &a, &[Some(t), None, Some(3)])?;
    let v = floats(&p, &a)?;
    let vertex_count = a.shape[1];
    if vertex_count == 0 {
        return Err(BundleError::new(&p, None, "holds no vertices"));
    }
    let vertices = rows3(&v).into_iter().map(|x| axes.point_in(x)).collect();
    let lrel = spec.part_labels.as_ref().ok_or_else(|| {
        BundleError::new(
            mp,
            key("part_labels"),
            "missing; expected a (V,) array of body-part codes",
        )
    })?;
    let (lp, la) = files.array(lrel)?;
    shaped(&lp, &la, &[Some(vertex_count)])?;
    let part_labels = ints(&lp, &la)?
        .iter()
        .map(|&c| match c {
            0..=12 | 255 => Ok(c as u8),
            _ => Err(BundleError::new(
                &lp,
                None,
                format!("body-part code {c} is not 0–12 or 255"),
            )),
        })
        .collect::<Result<Vec<u8>, _>>()?;
    let faces = match &spec.faces {
        None => None,
        Some(rel) => {
            let (fp, fa) = files.array(rel)?;
            shaped(&fp, &fa, &[None, Some(3)])?;
            let f = ints(&fp, &fa)?;
            if let Some(bad) = f.iter().find(|&&x| x < 0 || x as usize >= vertex_count) {
                return Err(BundleError::new(
                    &fp,
                    None,
                    format!("index {bad} is not a vertex (there are {vertex_count})"),
                ));
            }
            Some(
                f.chunks_exact(3)
                    .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                    .collect(),
            )
        }
    };
    Ok(LoadedHuman {
        name: spec.name.clone(),
        vertices,
        vertex_count,
        faces,
        part_labels,
        motion: None,
    })
}

/// A person given as a body model driven by motion parameters (`docs/bundle.md` §4).
fn load_model_human(
    ctx: &LoadContext,
    i: usize,
    spec: &HumanSpec,
    bm: &BodyModelSpec,
) -> Result<LoadedHuman, BundleError> {
    let (dir, mp, t, axes) = (
        ctx.files.dir,
        ctx.manifest_path,
        ctx.manifest.frame_count,
        &ctx.axes,
    );
    let key = |k: &str| Some(format!("humans[{i}].{k}"));
    let body = match (bm.kind.as_str(), &bm.path) {
        ("hoipage-body", None) => crate::body::Body::shipped(),
        ("hoipage-body", Some(rel)) => {
            crate::body::Body::load(&dir.join(rel), body::Skeleton::HoipageBody)?
        }
        ("smplx", Some(rel)) => crate::body::Body::load(&dir.join(rel), body::Skeleton::Smplx)?,
        ("smplx", None) => {
            return Err(BundleError::new(
                mp,
                key("body_model.path"),
                "missing; SMPL-X files are licensed, so point to your own SMPLX_NEUTRAL.npz",
            ));
        }
        (other, _) => {
            return Err(BundleError::new(
                mp,
                key("body_model.kind"),
                format!("is \"{other}\"; expected \"smplx\" or \"hoipage-body\""),
            ));
        }
    };
    let motion = match spec.motion.as_ref() {
        None => {
            return Err(BundleError::new(
                mp,
                key("motion"),
                "missing; a body model needs an .npz of motion parameters or a clip {\"clip\": \"walk\", \"start\": [x, y, z]}",
            ));
        }
        Some(MotionSpec::File(rel)) => {
            let motion_path = dir.join(rel);
            let motion = crate::body::read_motion(&motion_path)?;
            if motion.frame_count() != t {
                return Err(BundleError::new(
                    &motion_path,
                    Some("global_orient".into()),
                    format!("has {} frames; the bundle has {t}", motion.frame_count()),
                ));
            }
            motion
        }
        Some(MotionSpec::Clip(clip)) => {
            crate::body::clip_motion(&body, clip, t, ctx.manifest.fps, axes)
                .map_err(|m| BundleError::new(mp, key("motion.clip"), m))?
        }
    };
    let frames = body.pose_motion(&motion);
    let vertex_count = body.model.template.len();
    let vertices = frames
        .iter()
        .flatten()
        .map(|v| axes.point_in(v.as_dvec3()))
        .collect();
    Ok(LoadedHuman {
        name: spec.name.clone(),
        vertices,
        vertex_count,
        faces: Some(body.model.faces.clone()),
        part_labels: body.part_labels,
        motion: Some(motion),
    })
}
