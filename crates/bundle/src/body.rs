//! Body model files: an `.npz` with SMPL-X's array names (`v_template`, `f`, `J_regressor`,
//! `weights`, `kintree_table`, optional `shapedirs`, `posedirs`); pickled object arrays such as
//! `part2num` are skipped by name. SMPL-X files are licensed: users point hoipage at their own.

use crate::load::BundleError;
use crate::npy::Npz;
use geom::body::BodyModel;
use glam::Vec3;
use std::path::Path;

/// Reads a body model; every error names the file and the array.
pub fn load_body_model(path: &Path) -> Result<BodyModel, BundleError> {
    let z = Npz::read(path)?;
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
    let (_, regressor) = z.f64("J_regressor", &[Some(j), Some(n)])?;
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
            return Err(BundleError {
                file: path.into(),
                key: Some("posedirs".into()),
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
    let regressor: Vec<f32> = regressor.iter().map(|&x| x as f32).collect();
    let weights: Vec<f32> = weights.iter().map(|&x| x as f32).collect();
    BodyModel::new(
        template,
        faces,
        shapes.as_ref().map(|(d, k)| (&d[..], *k)),
        pose.as_deref(),
        &regressor,
        &weights,
        parents,
    )
    .map_err(|e| BundleError {
        file: path.into(),
        key: Some(e.array.to_string()),
        message: e.message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::NpzWriter;

    fn write(dir: &Path, skip: Option<&str>, bad_weights: bool) -> std::path::PathBuf {
        let (v, j) = (4usize, 2usize);
        let mut w = NpzWriter::new();
        let keep = |name: &str| skip != Some(name);
        if keep("v_template") {
            w.add(
                "v_template",
                &[v, 3],
                &[
                    0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
                ],
            );
        }
        w.add("f", &[1, 3], &[0u32, 1, 2]);
        if keep("kintree_table") {
            w.add("kintree_table", &[2, j], &[-1i64, 0, 0, 1]);
        }
        w.add("J_regressor", &[j, v], &[0.25f32; 8]);
        if bad_weights {
            w.add("weights", &[v, 3], &[0.5f32; 12]);
        } else {
            w.add(
                "weights",
                &[v, j],
                &[1.0f32, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
            );
        }
        w.add("shapedirs", &[v, 3, 1], &[0.1f32; 12]);
        w.add("posedirs", &[v, 3, 9], &[0.0f32; 108]);
        let p = dir.join("model.npz");
        std::fs::write(&p, w.finish()).unwrap();
        p
    }

    #[test]
    fn reads_smplx_arrays_and_names_missing_or_misshaped_ones() {
        let dir = tempfile::tempdir().unwrap();
        let m = load_body_model(&write(dir.path(), None, false)).unwrap();
        assert_eq!(
            (m.template.len(), m.joint_count(), m.shape_count()),
            (4, 2, 1)
        );
        for (skip, name) in [
            (Some("v_template"), "v_template"),
            (Some("kintree_table"), "kintree_table"),
        ] {
            let e = load_body_model(&write(dir.path(), skip, false))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("model.npz") && e.contains(name) && e.contains("missing"),
                "{e}"
            );
        }
        let e = load_body_model(&write(dir.path(), None, true))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("weights") && e.contains("expected (4, 2)"),
            "{e}"
        );
    }
}
