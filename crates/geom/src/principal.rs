//! Principal axes of a point set: the eigenvectors of its covariance, and the set's extent
//! along each. Used to tell a handle a hand closes around from a surface a palm rests on, and to
//! propose symmetry axes of an object.

use glam::{DMat3, DVec3};

/// A point set's principal axes, ordered from the least to the most spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalAxes {
    /// The mean of the points.
    pub centre: DVec3,
    /// Unit axes, least spread first (an orthonormal, right-handed frame).
    pub axes: [DVec3; 3],
    /// Variance along each axis, ascending.
    pub variances: [f64; 3],
    /// Extent (maximum − minimum projection) along each axis, metres.
    pub extents: [f64; 3],
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations: eigenvalues
/// ascending with their unit eigenvectors.
pub fn symmetric_eigen(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = [[0.0f64; 3]; 3];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m.col(j)[i];
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * row_p[k] - s * row_q[k];
                a[q][k] = s * row_p[k] + c * row_q[k];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let values = order.map(|i| a[i][i]);
    let vectors = order.map(|i| DVec3::new(v[0][i], v[1][i], v[2][i]).normalize_or(DVec3::X));
    (values, vectors)
}

impl PrincipalAxes {
    /// The principal axes of `points`; `None` for an empty set.
    pub fn of(points: &[DVec3]) -> Option<PrincipalAxes> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let centre = points.iter().copied().sum::<DVec3>() / n;
        let mut cov = DMat3::ZERO;
        for p in points {
            let d = *p - centre;
            cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        }
        let (variances, mut axes) = symmetric_eigen(cov * (1.0 / n));
        // Right-handed: the most spread axis is the cross product of the other two.
        axes[2] = axes[0].cross(axes[1]).normalize_or(axes[2]);
        let extents = axes.map(|a| {
            let (lo, hi) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    let x = (*p - centre).dot(a);
                    (lo.min(x), hi.max(x))
                });
            hi - lo
        });
        Some(PrincipalAxes {
            centre,
            axes,
            variances: variances.map(|v| v.max(0.0)),
            extents,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn eigenvectors_diagonalise_random_symmetric_matrices() {
        let mut rng = Rng::new(3);
        for _ in 0..200 {
            let b = DMat3::from_cols(
                DVec3::new(rng.normal(), rng.normal(), rng.normal()),
                DVec3::new(rng.normal(), rng.normal(), rng.normal()),
                DVec3::new(rng.normal(), rng.normal(), rng.normal()),
            );
            let m = b * b.transpose();
            let (values, vectors) = symmetric_eigen(m);
            assert!(values[0] <= values[1] && values[1] <= values[2]);
            for (l, v) in values.iter().zip(vectors) {
                assert!(
                    (m * v - v * *l).length() < 1e-9 * (1.0 + l.abs()),
                    "{l} {v}"
                );
                assert!((v.length() - 1.0).abs() < 1e-12);
            }
            assert!(vectors[0].dot(vectors[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn a_rotated_bar_has_its_length_and_thickness_as_extents() {
        let r = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 0.7);
        let mut rng = Rng::new(1);
        let points: Vec<DVec3> = (0..4000)
            .map(|_| {
                r * DVec3::new(
                    rng.uniform(-0.15, 0.15),
                    rng.uniform(-0.015, 0.015),
                    rng.uniform(-0.02, 0.02),
                ) + DVec3::new(1.0, 2.0, 3.0)
            })
            .collect();
        let pa = PrincipalAxes::of(&points).expect("points");
        assert!((pa.extents[0] - 0.03).abs() < 2e-3, "{:?}", pa.extents);
        assert!((pa.extents[1] - 0.04).abs() < 2e-3, "{:?}", pa.extents);
        assert!((pa.extents[2] - 0.30).abs() < 2e-3, "{:?}", pa.extents);
        assert!(pa.axes[2].dot(r * DVec3::X).abs() > 0.999);
        assert!((pa.axes[0].cross(pa.axes[1]) - pa.axes[2]).length() < 1e-9);
        assert!(PrincipalAxes::of(&[]).is_none());
    }
}
