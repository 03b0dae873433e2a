//! The camera of every frame and the point-map alignment of every frame.

use super::BundleError;
use super::arrays::{BundleFiles, floats, mat4, shaped};
use crate::manifest::{Intrinsics, Manifest};
use geom::{PinholeCamera, Similarity};
use glam::DMat3;
use std::path::Path;

/// The camera of every frame, as the manifest declares it (errors name the file and frame).
pub fn load_cameras(
    files: BundleFiles,
    mp: &Path,
    m: &Manifest,
    t: usize,
) -> Result<Vec<PinholeCamera>, BundleError> {
    let [w, h] = m.image_size;
    let normalized = match m.camera.units.as_str() {
        "pixels" => false,
        "normalized" => true,
        other => {
            return Err(BundleError::new(
                mp,
                Some("camera.units".into()),
                format!("{other:?}; expected \"pixels\" or \"normalized\""),
            ));
        }
    };
    let make = |k: [[f64; 3]; 3], file: &Path, f: usize| {
        let c = if normalized {
            PinholeCamera::from_normalized(k, w, h)
        } else {
            PinholeCamera::from_matrix(k)
        };
        c.map_err(|e| BundleError::new(file, Some(format!("frame {f}")), e.to_string()))
    };
    match &m.camera.intrinsics {
        Intrinsics::Inline(k) => (0..t).map(|f| make(*k, mp, f)).collect(),
        Intrinsics::File(rel) => {
            let (p, a) = files.array(rel)?;
            shaped(&p, &a, &[Some(t), Some(3), Some(3)])?;
            let v = floats(&p, &a)?;
            (0..t)
                .map(|f| {
                    make(
                        [
                            [v[f * 9], v[f * 9 + 1], v[f * 9 + 2]],
                            [v[f * 9 + 3], v[f * 9 + 4], v[f * 9 + 5]],
                            [v[f * 9 + 6], v[f * 9 + 7], v[f * 9 + 8]],
                        ],
                        &p,
                        f,
                    )
                })
                .collect()
        }
    }
}

/// Reads a (T,4,4) file of similarity transforms (`alignment`, docs/bundle.md §7), as given (in
/// the bundle's axes); errors name the file and the frame.
pub fn read_similarities(
    files: BundleFiles,
    rel: &str,
    t: usize,
) -> Result<Vec<Similarity>, BundleError> {
    let (p, a) = files.array(rel)?;
    shaped(&p, &a, &[Some(t), Some(4), Some(4)])?;
    let v = floats(&p, &a)?;
    (0..t)
        .map(|f| {
            let (sr, tr) = mat4(&v[f * 16..f * 16 + 16]);
            let s = sr.determinant().cbrt();
            let r = sr * (1.0 / s);
            let orthogonal = (r.transpose() * r - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|e| e.abs() < 1e-4);
            if s.is_nan() || s <= 0.0 || !orthogonal {
                return Err(BundleError::new(
                    &p,
                    None,
                    format!("frame {f}: the transform is not a similarity (s·R with R a rotation, s > 0)"),
                ));
            }
            Ok(Similarity { scale: s, rotation: r, translation: tr })
        })
        .collect()
}
