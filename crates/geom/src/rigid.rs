//! Rigid and similarity transforms: rotations (the exponential and logarithm maps of SO(3)),
//! object poses `x ↦ R·x + t`, the point-map alignment `y = s·R·x + τ`, and the row-major 4×4
//! layout every pose file uses. They sit here, below both the file formats and the solver,
//! because both speak them.

use glam::{DMat3, DVec3};

/// The skew-symmetric matrix `[v]×` with `[v]× · w = v × w`.
pub fn hat(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

/// The rotation by angle |v| about v/|v| (Rodrigues), exact and smooth near zero.
pub fn exp(v: DVec3) -> DMat3 {
    let theta2 = v.length_squared();
    let theta = theta2.sqrt();
    // a = sin θ / θ, b = (1 − cos θ) / θ², with Taylor series near 0.
    let (a, b) = if theta < 1e-4 {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    let k = hat(v);
    DMat3::IDENTITY + k * a + (k * k) * b
}

/// The rotation vector of a rotation matrix: the inverse of [`exp`] for angles in [0, π].
///
/// At exactly π the axis sign is arbitrary; the result is still a valid rotation vector.
pub fn log(r: DMat3) -> DVec3 {
    let cos = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) * 0.5).clamp(-1.0, 1.0);
    let theta = cos.acos();
    // Off-diagonal antisymmetric part: 2 sin θ · axis.
    let w = DVec3::new(
        r.y_axis.z - r.z_axis.y,
        r.z_axis.x - r.x_axis.z,
        r.x_axis.y - r.y_axis.x,
    );
    if theta < 1e-4 {
        // sin θ / θ ≈ 1 − θ²/6.
        return w * (0.5 / (1.0 - theta * theta / 6.0));
    }
    if std::f64::consts::PI - theta > 1e-4 {
        return w * (0.5 * theta / theta.sin());
    }
    // Near π: R + Rᵀ = 2·cos θ·I + 2(1 − cos θ)·n·nᵀ; take the best-conditioned column.
    let s = r + r.transpose();
    let m = (s - DMat3::IDENTITY * (2.0 * cos)) * (1.0 / (2.0 * (1.0 - cos)));
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    let diag = [m.x_axis.x, m.y_axis.y, m.z_axis.z];
    let i = (0..3)
        .max_by(|&a, &b| diag[a].total_cmp(&diag[b]))
        .unwrap_or(0);
    let mut axis = cols[i] / diag[i].max(1e-300).sqrt();
    axis = axis.normalize_or_zero();
    // Fix the sign with the antisymmetric part when it carries any information.
    if w.dot(axis) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// The geodesic angle between two rotations, in radians, in [0, π].
pub fn angle_between(a: DMat3, b: DMat3) -> f64 {
    let r = a.transpose() * b;
    ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) * 0.5)
        .clamp(-1.0, 1.0)
        .acos()
}

/// A rigid pose `x ↦ R·x + t` (object canonical frame → world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub rotation: DMat3,
    /// Translation, metres.
    pub translation: DVec3,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// Applies the pose to a point.
    pub fn apply(&self, x: DVec3) -> DVec3 {
        self.rotation * x + self.translation
    }

    /// Applies the inverse pose (world → canonical) to a point.
    pub fn apply_inverse(&self, y: DVec3) -> DVec3 {
        self.rotation.transpose() * (y - self.translation)
    }

    /// The pose after a tangent step: `R ← exp(δr)·R`, `t ← t + δt`.
    pub fn retract(&self, delta_rotation: DVec3, delta_translation: DVec3) -> Pose {
        Pose {
            rotation: exp(delta_rotation) * self.rotation,
            translation: self.translation + delta_translation,
        }
    }

    /// Row-major 4×4 matrix `[[R, t], [0, 1]]`.
    pub fn to_rows(&self) -> [[f64; 4]; 4] {
        let r = self.rotation;
        let t = self.translation;
        [
            [r.x_axis.x, r.y_axis.x, r.z_axis.x, t.x],
            [r.x_axis.y, r.y_axis.y, r.z_axis.y, t.y],
            [r.x_axis.z, r.y_axis.z, r.z_axis.z, t.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// The pose of a flattened row-major 4×4 matrix (the rotation block is taken as given).
    pub fn from_rows(m: &[f64; 16]) -> Pose {
        let (rotation, translation) = split_rows(m);
        Pose {
            rotation,
            translation,
        }
    }
}

/// Poses of every object in every frame: `poses[object][frame]`.
pub type Poses = Vec<Vec<Pose>>;

/// A similarity transform `y = s·R·x + τ` (the point-map alignment of one frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Scale.
    pub scale: f64,
    /// Rotation.
    pub rotation: DMat3,
    /// Translation.
    pub translation: DVec3,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Similarity = Similarity {
        scale: 1.0,
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// Applies the transform.
    pub fn apply(&self, x: DVec3) -> DVec3 {
        self.rotation * x * self.scale + self.translation
    }
}

/// The linear part and translation of a row-major 4×4 matrix `[[A, t], [0, 1]]` (16 values;
/// the bottom row is not read: callers check it where it is user data).
pub fn split_rows(m: &[f64; 16]) -> (DMat3, DVec3) {
    (
        DMat3::from_cols(
            DVec3::new(m[0], m[4], m[8]),
            DVec3::new(m[1], m[5], m[9]),
            DVec3::new(m[2], m[6], m[10]),
        ),
        DVec3::new(m[3], m[7], m[11]),
    )
}

/// The row-major 4×4 matrix `[[A, t], [0, 1]]`, flattened (the `.npy` pose layout).
pub fn join_rows(a: DMat3, t: DVec3) -> [f64; 16] {
    [
        a.x_axis.x, a.y_axis.x, a.z_axis.x, t.x, //
        a.x_axis.y, a.y_axis.y, a.z_axis.y, t.y, //
        a.x_axis.z, a.y_axis.z, a.z_axis.z, t.z, //
        0.0, 0.0, 0.0, 1.0,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3(max: f64) -> impl Strategy<Value = DVec3> {
        (-max..max, -max..max, -max..max).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    fn is_rotation(r: DMat3) -> bool {
        (r.transpose() * r).abs_diff_eq(DMat3::IDENTITY, 1e-12)
            && (r.determinant() - 1.0).abs() < 1e-12
    }

    proptest! {
        #[test]
        fn exp_gives_rotations_and_log_inverts_it(v in vec3(1.8)) {
            // |v| < π·(√3·1.8 ≈ 3.1): inside the ball where log is the inverse.
            prop_assume!(v.length() < std::f64::consts::PI - 1e-3);
            let r = exp(v);
            prop_assert!(is_rotation(r));
            prop_assert!((log(r) - v).length() < 1e-9, "{:?} vs {:?}", log(r), v);
        }

        #[test]
        fn log_near_pi_and_zero_round_trips_the_rotation(axis in vec3(1.0), angle in prop_oneof![0.0..1e-5, (std::f64::consts::PI - 1e-5)..std::f64::consts::PI]) {
            prop_assume!(axis.length() > 1e-3);
            let r = exp(axis.normalize() * angle);
            let back = exp(log(r));
            prop_assert!(back.abs_diff_eq(r, 1e-7), "{back:?} vs {r:?}");
        }


        #[test]
        fn row_major_matrices_round_trip(v in vec3(1.8), t in vec3(5.0)) {
            let p = Pose { rotation: exp(v), translation: t };
            let flat = join_rows(p.rotation, p.translation);
            let rows = p.to_rows();
            for (r, row) in rows.iter().enumerate() {
                prop_assert_eq!(&flat[r * 4..r * 4 + 4], &row[..]);
            }
            prop_assert_eq!(Pose::from_rows(&flat), p);
        }
    }

    #[test]
    fn hat_is_the_cross_product() {
        let v = DVec3::new(0.3, -1.2, 2.0);
        let w = DVec3::new(-0.7, 0.4, 1.1);
        assert!((hat(v) * w - v.cross(w)).length() < 1e-15);
    }

    #[test]
    fn pose_inverse_undoes_the_pose() {
        let p = Pose {
            rotation: exp(DVec3::new(0.2, 0.5, -0.4)),
            translation: DVec3::new(1.0, -2.0, 3.0),
        };
        let x = DVec3::new(0.1, 0.2, 0.3);
        assert!((p.apply_inverse(p.apply(x)) - x).length() < 1e-14);
        let rows = p.to_rows();
        assert_eq!(rows[0][3], 1.0);
        assert_eq!(rows[3], [0.0, 0.0, 0.0, 1.0]);
        assert!(
            (angle_between(
                p.rotation,
                p.retract(DVec3::new(0.0, 0.0, 0.25), DVec3::ZERO).rotation
            ) - 0.25)
                .abs()
                < 1e-12
        );
    }

    #[test]
    fn similarity_scales_then_rotates_then_translates() {
        let s = Similarity {
            scale: 2.0,
            rotation: exp(DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
            translation: DVec3::new(1.0, 0.0, 0.0),
        };
        assert!((s.apply(DVec3::X) - DVec3::new(1.0, 2.0, 0.0)).length() < 1e-12);
        assert_eq!(Similarity::IDENTITY.apply(DVec3::ONE), DVec3::ONE);
    }
}
