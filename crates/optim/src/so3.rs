//! Rotations for the solver: left-multiplied tangent updates, so that each frame's rotation is
//! stepped as `R ← exp(δ)·R`, and the Jacobians of SO(3). The maps themselves and [`Pose`] live in
//! [`geom::rigid`], below the file formats, and are re-exported here.
//!
//! With a left update, the gradient of a loss `L(R·x + t)` with respect to δ at δ = 0 is
//! `(R·x) × ∂L/∂y`, summed over the points: world-space quantities only, no Jacobian of a
//! rotation parameterisation. Adam then works in a well-conditioned 3-vector space whatever the
//! current rotation.

pub use geom::rigid::{Pose, angle_between, exp, hat, log};
use glam::{DMat3, DVec3};

/// The right Jacobian of SO(3): `exp(φ + ε) ≈ exp(φ)·exp(J_r(φ)·ε)`.
pub fn right_jacobian(phi: DVec3) -> DMat3 {
    let t2 = phi.length_squared();
    let k = hat(phi);
    let (a, b) = if t2 < 1e-8 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    DMat3::IDENTITY - k * a + (k * k) * b
}

/// The inverse right Jacobian: `log(exp(φ)·exp(ε)) ≈ φ + J_r⁻¹(φ)·ε`.
pub fn right_jacobian_inverse(phi: DVec3) -> DMat3 {
    let t2 = phi.length_squared();
    let k = hat(phi);
    let c = if t2 < 1e-8 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    DMat3::IDENTITY + k * 0.5 + (k * k) * c
}

/// The inverse left Jacobian: `log(exp(ε)·exp(φ)) ≈ φ + J_l⁻¹(φ)·ε`; equal to `J_r⁻¹(φ)ᵀ`.
pub fn left_jacobian_inverse(phi: DVec3) -> DMat3 {
    right_jacobian_inverse(phi).transpose()
}
/// Gradient of a loss with respect to the left tangent step δ of the rotation, given the
/// rotated point `R·x` (without translation) and `∂L/∂y` at `y = R·x + t`.
pub fn rotation_gradient(rotated: DVec3, grad_world: DVec3) -> DVec3 {
    rotated.cross(grad_world)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3(max: f64) -> impl Strategy<Value = DVec3> {
        (-max..max, -max..max, -max..max).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn rotation_gradient_matches_finite_differences(v in vec3(1.0), x in vec3(1.0), target in vec3(1.0)) {
            // L = ½‖exp(δ)·R·x − target‖².
            let r = exp(v);
            let loss = |d: DVec3| 0.5 * (exp(d) * r * x - target).length_squared();
            let g = rotation_gradient(r * x, r * x - target);
            let h = 1e-6;
            for k in 0..3 {
                let mut e = DVec3::ZERO;
                e[k] = h;
                let fd = (loss(e) - loss(-e)) / (2.0 * h);
                prop_assert!((fd - g[k]).abs() < 1e-7 * (1.0 + g.length()), "axis {k}: fd {fd} vs {}", g[k]);
            }
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        for phi in [
            DVec3::new(0.3, -0.7, 1.1),
            DVec3::new(1e-6, 2e-6, -1e-6),
            DVec3::new(2.5, 0.3, -0.4),
        ] {
            let e = DVec3::new(1e-6, -2e-6, 1.5e-6);
            // log(exp(φ)·exp(ε)) − φ ≈ J_r⁻¹ ε
            let lhs = log(exp(phi) * exp(e)) - phi;
            assert!(
                (lhs - right_jacobian_inverse(phi) * e).length() < 1e-10,
                "{phi}"
            );
            let lhs = log(exp(e) * exp(phi)) - phi;
            assert!(
                (lhs - left_jacobian_inverse(phi) * e).length() < 1e-10,
                "{phi}"
            );
            // exp(φ + ε) ≈ exp(φ)·exp(J_r ε)
            let a = exp(phi + e);
            let b = exp(phi) * exp(right_jacobian(phi) * e);
            assert!(a.abs_diff_eq(b, 1e-11), "{phi}");
            assert!(
                (right_jacobian(phi) * right_jacobian_inverse(phi))
                    .abs_diff_eq(DMat3::IDENTITY, 1e-9)
            );
        }
    }
}
