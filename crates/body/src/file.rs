//! Body model files: SMPL-X-layout `.npz` models (`v_template`, `f`, `J_regressor` or
//! `joints`, `weights`, `kintree_table`, optional `shapedirs`, `posedirs`; pickled object arrays
//! such as `part2num` are skipped by name), and the shipped CC0 body built into the binary. SMPL-X
//! files are licensed: users point hoipage at their own.

use crate::{BodyModel, RestJoints, Skeleton, SmplxMotion};
use glam::{DVec3, Vec3};
use npy::{NpyError, Npz};
use std::path::Path;

/// The shipped body's file, built into the binary.
const SHIPPED_BODY: &[u8] = include_bytes!("../../../assets/bodies/hoipage_body.npz");

/// Where the shipped body's file is in the source tree (named in messages).
pub const SHIPPED_BODY_PATH: &str = "assets/bodies/hoipage_body.npz";

/// A body model with its joint layout and the part code of every vertex.
#[derive(Debug, Clone)]
pub struct Body {
    /// The skinned model.
    pub model: BodyModel,
    /// Its joint layout.
    pub skeleton: Skeleton,
    /// Body-part code of every vertex (`docs/bundle.md` §1).
    pub part_labels: Vec<u8>,
    /// SMPL-X's mean hand pose (`hands_meanl`, `hands_meanr`), added to the fingers as GVHMR's
    /// body model does (`flat_hand_mean=False`); `None` when the file has none.
    pub hand_mean: Option<[DVec3; 30]>,
}

impl Body {
    /// The shipped CC0 body (MakeHuman via anny; see NOTICE).
    pub fn shipped() -> Body {
        let npz = Npz::from_bytes(Path::new(SHIPPED_BODY_PATH), SHIPPED_BODY)
            .expect("the built-in body is a valid npz");
        let model = model_from_npz(&npz).expect("the built-in body is a valid model");
        check_joint_names(&npz, Skeleton::HoipageBody).expect("the built-in body names its joints");
        Body::new(model, Skeleton::HoipageBody).expect("the built-in body has 53 joints")
    }

    /// A body model read from `path`, with the layout `skeleton`.
    pub fn load(path: &Path, skeleton: Skeleton) -> Result<Body, NpyError> {
        let npz = Npz::read(path)?;
        let model = model_from_npz(&npz)?;
        check_joint_names(&npz, skeleton)?;
        let mut body = Body::new(model, skeleton).map_err(|e| NpyError {
            path: path.into(),
            array: Some("kintree_table".into()),
            message: e.to_string(),
        })?;
        if skeleton == Skeleton::Smplx
            && npz.arrays.contains_key("hands_meanl")
            && npz.arrays.contains_key("hands_meanr")
        {
            let (_, l) = npz.f64("hands_meanl", &[Some(45)])?;
            let (_, r) = npz.f64("hands_meanr", &[Some(45)])?;
            let mut mean = [DVec3::ZERO; 30];
            for (m, c) in mean
                .iter_mut()
                .zip(l.chunks_exact(3).chain(r.chunks_exact(3)))
            {
                *m = DVec3::new(c[0], c[1], c[2]);
            }
            body.hand_mean = Some(mean);
        }
        Ok(body)
    }

    fn new(model: BodyModel, skeleton: Skeleton) -> Result<Body, crate::PartLabelError> {
        let part_labels = crate::part_labels(&model, skeleton)?;
        Ok(Body {
            model,
            skeleton,
            part_labels,
            hand_mean: None,
        })
    }

    /// Vertices in every frame of `motion`.
    pub fn pose_motion(&self, motion: &SmplxMotion) -> Vec<Vec<Vec3>> {
        let mut rt = crate::Retarget::new(&self.model, self.skeleton);
        if let Some(mean) = &self.hand_mean {
            rt = rt.with_hand_mean(mean);
        }
        crate::motion::pose_motion_with(&self.model, &rt, motion)
    }
}

/// The joint names a body file stores (`joint_names`: UTF-8 names joined by newlines, as u8
/// bytes), when it stores them; `None` for files without them (SMPL-X's).
pub fn stored_joint_names(z: &Npz) -> Result<Option<Vec<String>>, NpyError> {
    if !z.arrays.contains_key("joint_names") {
        return Ok(None);
    }
    let a = z.get("joint_names")?;
    let err = |message: String| NpyError {
        path: z.path.clone(),
        array: Some("joint_names".into()),
        message,
    };
    let bytes: Vec<u8> = a
        .to_i64()
        .ok_or_else(|| err(format!("has dtype {}; expected u8", a.dtype.name())))?
        .into_iter()
        .map(|b| u8::try_from(b).map_err(|_| err(format!("holds {b}; expected bytes"))))
        .collect::<Result<_, _>>()?;
    let text = String::from_utf8(bytes).map_err(|e| err(format!("is not UTF-8: {e}")))?;
    Ok(Some(text.split('\n').map(str::to_string).collect()))
}

/// A body file that stores its joint names must list the layout's, in its order: a file with
/// another joint order would drive the wrong bones.
fn check_joint_names(z: &Npz, skeleton: Skeleton) -> Result<(), NpyError> {
    let Some(names) = stored_joint_names(z)? else {
        return Ok(());
    };
    let want = skeleton.joint_names();
    let bad = names.len() != want.len() || names.iter().zip(want).any(|(a, b)| a != b);
    if bad {
        let first = names
            .iter()
            .zip(want)
            .position(|(a, b)| a != b)
            .unwrap_or(names.len().min(want.len()));
        return Err(NpyError {
            path: z.path.clone(),
            array: Some("joint_names".into()),
            message: format!(
                "lists {} joints, {:?} at index {first}; the {skeleton:?} layout has {} joints, {:?} there (docs/bodies.md §7)",
                names.len(),
                names.get(first).map_or("nothing", String::as_str),
                want.len(),
                want.get(first).copied().unwrap_or("nothing"),
            ),
        });
    }
    Ok(())
}

/// Reads a body model; every error names the file and the array.
pub fn load_body_model(path: &Path) -> Result<BodyModel, NpyError> {
    model_from_npz(&Npz::read(path)?)
}

fn model_from_npz(z: &Npz) -> Result<BodyModel, NpyError> {
    let path = z.path.as_path();
    let (vs, v) = z.f64("v_template", &[None, Some(3)])?;
    let n = vs[0];
    let template: Vec<Vec3> = v
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect();
    let faces = if z.arrays.contains_key("f") {
        let (_, f) = z.i64("f", &[None, Some(3)])?;
        f.chunks_exact(3)
            .map(|c| [c[0].max(0) as u32, c[1].max(0) as u32, c[2].max(0) as u32])
            .collect()
    } else {
        Vec::new()
    };
    let (ks, kin) = z.i64("kintree_table", &[Some(2), None])?;
    let j = ks[1];
    let parents = &kin[..j];
    let joint_values: Vec<f32>;
    let joints = if z.arrays.contains_key("J_regressor") || !z.arrays.contains_key("joints") {
        let (_, r) = z.f64("J_regressor", &[Some(j), Some(n)])?;
        joint_values = r.iter().map(|&x| x as f32).collect();
        RestJoints::Regressor(&joint_values)
    } else {
        let (_, p) = z.f64("joints", &[Some(j), Some(3)])?;
        joint_values = p.iter().map(|&x| x as f32).collect();
        RestJoints::Positions(&joint_values)
    };
    let (_, weights) = z.f64("weights", &[Some(n), Some(j)])?;
    let shapes = if z.arrays.contains_key("shapedirs") {
        let (s, d) = z.f64("shapedirs", &[Some(n), Some(3), None])?;
        Some((d.iter().map(|&x| x as f32).collect::<Vec<f32>>(), s[2]))
    } else {
        None
    };
    let pose = if z.arrays.contains_key("posedirs") {
        // SMPL-X stores (V, 3, 486); some exports store the transposed (486, 3V).
        let a = z.get("posedirs")?;
        let expect = 9 * (j - 1);
        let d = a.to_f32();
        if a.shape == [n, 3, expect] {
            Some(d)
        } else if a.shape == [expect, n * 3] {
            let mut t = vec![0.0f32; d.len()];
            for k in 0..expect {
                for i in 0..n * 3 {
                    t[i * expect + k] = d[k * n * 3 + i];
                }
            }
            Some(t)
        } else {
            return Err(NpyError {
                path: path.into(),
                array: Some("posedirs".into()),
                message: format!(
                    "has shape {:?}, expected ({n}, 3, {expect}) or ({expect}, {})",
                    a.shape,
                    n * 3
                ),
            });
        }
    } else {
        None
    };
    let weights: Vec<f32> = weights.iter().map(|&x| x as f32).collect();
    BodyModel::new(
        template,
        faces,
        shapes.as_ref().map(|(d, k)| (&d[..], *k)),
        pose.as_deref(),
        joints,
        &weights,
        parents,
    )
    .map_err(|e| NpyError {
        path: path.into(),
        array: Some(e.array.to_string()),
        message: e.message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_body_stores_its_joint_names_and_a_reordered_file_is_refused() {
        let z = Npz::from_bytes(Path::new(SHIPPED_BODY_PATH), SHIPPED_BODY).unwrap();
        let names = stored_joint_names(&z).unwrap().unwrap();
        assert_eq!(names, Skeleton::HoipageBody.joint_names());
        // The same file with two joints' names swapped.
        let mut swapped = names.clone();
        swapped.swap(7, 8);
        let mut w = npy::NpzWriter::new();
        for key in ["v_template", "joints", "weights"] {
            let a = z.get(key).unwrap();
            w.add(key, &a.shape, &a.to_f32());
        }
        let f = z.get("f").unwrap();
        let fi: Vec<i32> = f.to_i64().unwrap().iter().map(|&v| v as i32).collect();
        w.add("f", &f.shape, &fi);
        let k = z.get("kintree_table").unwrap();
        w.add("kintree_table", &k.shape, &k.to_i64().unwrap());
        let text = swapped.join("\n").into_bytes();
        w.add("joint_names", &[text.len()], &text);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("body.npz");
        std::fs::write(&path, w.finish()).unwrap();
        let err = Body::load(&path, Skeleton::HoipageBody)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("joint_names") && err.contains("index 7") && err.contains("\"hand_l\""),
            "{err}"
        );
    }
}
