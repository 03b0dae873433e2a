//! The reference's 6D rotation (the first two columns of R, stored row-major as
//! `[R00, R01, R10, R11, R20, R21]`, mapped back by Gram–Schmidt), and the conversion of a
//! tangent gradient into a gradient with respect to those 6 numbers.
//!
//! hoipage optimises in the tangent space; this module exists to compare gradients with the
//! reference code, which differentiates through its 6D parameterisation.

use glam::{DMat3, DVec3};

/// Gram–Schmidt: 6 numbers to a rotation.
pub fn to_matrix(r6: [f64; 6]) -> DMat3 {
    let a1 = DVec3::new(r6[0], r6[2], r6[4]);
    let a2 = DVec3::new(r6[1], r6[3], r6[5]);
    let b1 = a1.normalize();
    let b2 = (a2 - b1 * b1.dot(a2)).normalize();
    DMat3::from_cols(b1, b2, b1.cross(b2))
}

/// A rotation's 6D form.
pub fn from_matrix(r: DMat3) -> [f64; 6] {
    [
        r.x_axis.x, r.y_axis.x, r.x_axis.y, r.y_axis.y, r.x_axis.z, r.y_axis.z,
    ]
}

/// The gradient with respect to the 6 numbers, given the gradient `g` with respect to the left
/// tangent step δ (R ← exp(δ)·R) at `R = to_matrix(r6)`.
///
/// Every change of the 6 numbers moves R along the manifold, `dR = [ω]×·R`; so
/// `∂L/∂r6_k = g · ω_k` with `ω_k = vee(∂R/∂r6_k · Rᵀ)`.
pub fn tangent_to_6d_gradient(r6: [f64; 6], g: DVec3) -> [f64; 6] {
    let r = to_matrix(r6);
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate() {
        let dr = matrix_derivative(r6, k);
        let w = dr * r.transpose();
        // vee of the antisymmetric part: [ω]× = (W − Wᵀ)/2.
        let omega = DVec3::new(
            0.5 * (w.y_axis.z - w.z_axis.y),
            0.5 * (w.z_axis.x - w.x_axis.z),
            0.5 * (w.x_axis.y - w.y_axis.x),
        );
        *o = g.dot(omega);
    }
    out
}

/// ∂R/∂r6_k, analytically.
fn matrix_derivative(r6: [f64; 6], k: usize) -> DMat3 {
    let a1 = DVec3::new(r6[0], r6[2], r6[4]);
    let a2 = DVec3::new(r6[1], r6[3], r6[5]);
    let mut da1 = DVec3::ZERO;
    let mut da2 = DVec3::ZERO;
    // r6 = [a1.x, a2.x, a1.y, a2.y, a1.z, a2.z].
    if k.is_multiple_of(2) {
        da1[k / 2] = 1.0;
    } else {
        da2[k / 2] = 1.0;
    }
    let n1 = a1.length();
    let b1 = a1 / n1;
    let db1 = (da1 - b1 * b1.dot(da1)) / n1;
    let u = a2 - b1 * b1.dot(a2);
    let du = da2 - db1 * b1.dot(a2) - b1 * (db1.dot(a2) + b1.dot(da2));
    let nu = u.length();
    let b2 = u / nu;
    let db2 = (du - b2 * b2.dot(du)) / nu;
    let db3 = db1.cross(b2) + b1.cross(db2);
    DMat3::from_cols(db1, db2, db3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3::exp;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn six_d_gradient_matches_finite_differences(r6 in prop::array::uniform6(-1.0f64..1.0), target in prop::array::uniform3(-1.0f64..1.0)) {
            let a1 = DVec3::new(r6[0], r6[2], r6[4]);
            let a2 = DVec3::new(r6[1], r6[3], r6[5]);
            prop_assume!(a1.length() > 0.2 && a1.normalize().cross(a2).length() > 0.2);
            // L(R) = ‖R·x − target‖², with its left-tangent gradient (R·x) × ∂L/∂y.
            let x = DVec3::new(0.3, -0.5, 0.8);
            let target = DVec3::from_array(target);
            let loss = |r6: [f64; 6]| (to_matrix(r6) * x - target).length_squared();
            let rx = to_matrix(r6) * x;
            let g = rx.cross(2.0 * (rx - target));
            let analytic = tangent_to_6d_gradient(r6, g);
            for k in 0..6 {
                let mut p = r6;
                let mut m = r6;
                p[k] += 1e-6;
                m[k] -= 1e-6;
                let fd = (loss(p) - loss(m)) / 2e-6;
                prop_assert!((fd - analytic[k]).abs() < 1e-6, "k {k}: {fd} vs {}", analytic[k]);
            }
        }
    }

    #[test]
    fn round_trip() {
        let r = exp(DVec3::new(0.4, -1.0, 2.0));
        assert!(to_matrix(from_matrix(r)).abs_diff_eq(r, 1e-12));
    }
}
