//! The pinhole camera of the reference video: intrinsics in pixels, OpenCV axes (x right,
//! y down, z forward), pixel `(u, v)` = (column, row) with (0, 0) at the centre of the top-left
//! pixel. See `docs/bundle.md` §5.

use glam::{DMat3, DVec2, DVec3};

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
}

/// Why intrinsics were rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Not of the form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with positive finite focal lengths.
    #[error("intrinsics {0:?} are not [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")]
    NotPinhole([[f64; 3]; 3]),
}

impl PinholeCamera {
    /// From a row-major 3×3 matrix; skew must be zero and the last row (0, 0, 1).
    pub fn from_matrix(k: [[f64; 3]; 3]) -> Result<PinholeCamera, CameraError> {
        let ok = k.iter().flatten().all(|v| v.is_finite())
            && k[0][0] > 0.0
            && k[1][1] > 0.0
            && k[0][1].abs() < 1e-9 * k[0][0]
            && k[1][0] == 0.0
            && k[2] == [0.0, 0.0, 1.0];
        if !ok {
            return Err(CameraError::NotPinhole(k));
        }
        Ok(PinholeCamera {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
        })
    }

    /// From MoGe-style normalised intrinsics (fx, cx as fractions of the width; fy, cy of the height).
    pub fn from_normalized(
        k: [[f64; 3]; 3],
        width: u32,
        height: u32,
    ) -> Result<PinholeCamera, CameraError> {
        let mut c = PinholeCamera::from_matrix(k)?;
        c.fx *= width as f64;
        c.cx *= width as f64;
        c.fy *= height as f64;
        c.cy *= height as f64;
        Ok(c)
    }

    /// The matrix `K`.
    pub fn matrix(&self) -> DMat3 {
        DMat3::from_cols(
            DVec3::new(self.fx, 0.0, 0.0),
            DVec3::new(0.0, self.fy, 0.0),
            DVec3::new(self.cx, self.cy, 1.0),
        )
    }

    /// Projects a camera-frame point; `None` behind or on the camera plane (z ≤ 0).
    #[inline]
    pub fn project(&self, p: DVec3) -> Option<DVec2> {
        if p.z.is_nan() || p.z <= 0.0 {
            return None;
        }
        Some(DVec2::new(
            self.fx * p.x / p.z + self.cx,
            self.fy * p.y / p.z + self.cy,
        ))
    }

    /// Projects and returns the 2×3 Jacobian `∂(u, v)/∂(x, y, z)` as two rows.
    #[inline]
    pub fn project_with_jacobian(&self, p: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        let uv = self.project(p)?;
        let iz = 1.0 / p.z;
        let ju = DVec3::new(self.fx * iz, 0.0, -self.fx * p.x * iz * iz);
        let jv = DVec3::new(0.0, self.fy * iz, -self.fy * p.y * iz * iz);
        Some((uv, [ju, jv]))
    }

    /// The camera-frame point at pixel `(u, v)` with depth `z` (along the optical axis).
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> DVec3 {
        DVec3::new((u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z)
    }

    /// Back-projects a depth map (row-major, metres; non-finite or ≤ 0 is invalid) under an
    /// optional mask, returning `([column, row], point)` for every valid masked pixel.
    pub fn back_project_depth(
        &self,
        depth: &[f32],
        width: usize,
        height: usize,
        mask: Option<&[bool]>,
    ) -> Vec<([u32; 2], DVec3)> {
        masked_pixels(width, height, mask)
            .filter_map(|(col, row, i)| {
                let z = depth.get(i).copied().unwrap_or(f32::NAN);
                (z.is_finite() && z > 0.0).then(|| {
                    (
                        [col as u32, row as u32],
                        self.back_project(col as f64, row as f64, z as f64),
                    )
                })
            })
            .collect()
    }
}

/// Pixels `(column, row, row-major index)` of a `width × height` image inside `mask` (all of
/// them without a mask; a mask shorter than the image excludes the missing pixels).
fn masked_pixels(
    width: usize,
    height: usize,
    mask: Option<&[bool]>,
) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    (0..height)
        .flat_map(move |row| (0..width).map(move |col| (col, row, row * width + col)))
        .filter(move |&(_, _, i)| mask.is_none_or(|m| m.get(i).copied().unwrap_or(false)))
}

/// The valid points of a point map (H×W×3, row-major, camera frame; non-finite = invalid) under
/// an optional mask, as `([column, row], point)`.
pub fn point_map_points(
    points: &[[f32; 3]],
    width: usize,
    height: usize,
    mask: Option<&[bool]>,
) -> Vec<([u32; 2], DVec3)> {
    masked_pixels(width, height, mask)
        .filter_map(|(col, row, i)| {
            let p = points.get(i)?;
            p.iter().all(|v| v.is_finite()).then(|| {
                (
                    [col as u32, row as u32],
                    DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const CAM: PinholeCamera = PinholeCamera {
        fx: 780.0,
        fy: 760.0,
        cx: 360.0,
        cy: 240.0,
    };

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(x in -2.0f64..2.0, y in -2.0f64..2.0, z in 0.5f64..6.0) {
            let p = DVec3::new(x, y, z);
            let (_, [ju, jv]) = CAM.project_with_jacobian(p).unwrap();
            let h = 1e-6;
            for a in 0..3 {
                let mut e = DVec3::ZERO;
                e[a] = h;
                let fd = (CAM.project(p + e).unwrap() - CAM.project(p - e).unwrap()) / (2.0 * h);
                prop_assert!((fd.x - ju[a]).abs() < 1e-4 && (fd.y - jv[a]).abs() < 1e-4);
            }
        }

        #[test]
        fn back_projection_inverts_projection(u in 0.0f64..720.0, v in 0.0f64..480.0, z in 0.1f64..10.0) {
            let p = CAM.back_project(u, v, z);
            let uv = CAM.project(p).unwrap();
            prop_assert!((uv - DVec2::new(u, v)).length() < 1e-9);
        }
    }

    #[test]
    fn intrinsics_are_checked_and_normalised_ones_scaled() {
        assert!(
            PinholeCamera::from_matrix([[780.0, 0.0, 360.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
                .is_ok()
        );
        assert!(
            PinholeCamera::from_matrix([[0.0, 0.0, 360.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
                .is_err()
        );
        assert!(
            PinholeCamera::from_matrix([[780.0, 0.0, 360.0], [0.0, 780.0, 240.0], [0.0, 0.1, 1.0]])
                .is_err()
        );
        let c = PinholeCamera::from_normalized(
            [[1.2, 0.0, 0.5], [0.0, 1.8, 0.5], [0.0, 0.0, 1.0]],
            720,
            480,
        )
        .unwrap();
        assert_eq!((c.fx, c.cx, c.fy, c.cy), (864.0, 360.0, 864.0, 240.0));
        assert!(CAM.project(DVec3::new(0.0, 0.0, -1.0)).is_none());
        assert!(CAM.project(DVec3::new(0.0, 0.0, 0.0)).is_none());
    }

    #[test]
    fn depth_and_point_maps_skip_invalid_and_unmasked_pixels() {
        let depth = [1.0, f32::NAN, 0.0, 2.0, f32::INFINITY, 3.0];
        let pts = CAM.back_project_depth(&depth, 3, 2, None);
        assert_eq!(
            pts.iter().map(|p| p.0).collect::<Vec<_>>(),
            vec![[0, 0], [0, 1], [2, 1]]
        );
        let mask = [true, true, true, false, true, true];
        assert_eq!(CAM.back_project_depth(&depth, 3, 2, Some(&mask)).len(), 2);
        let map = [
            [0.0, 0.0, 1.0],
            [f32::NAN, 0.0, 1.0],
            [0.5, 0.5, f32::INFINITY],
            [1.0, 1.0, 1.0],
        ];
        assert_eq!(point_map_points(&map, 2, 2, None).len(), 2);
    }
}
