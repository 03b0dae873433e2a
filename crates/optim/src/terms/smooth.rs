//! `object_smooth_trans` and `object_smooth_rot`: temporal smoothness gated by the PAG's motion
//! flags (HOI-PAGE §3.4, "Temporal Smoothness").
//!
//! Translation: a translating object pays mean‖t_t − ½(t_{t−1} + t_{t+1})‖² (acceleration); a
//! non-translating one 10·mean‖t_{t+1} − t_t‖² (velocity). Rotation: a rotating object pays the
//! mean squared geodesic angle between R_t and the slerp midpoint of R_{t−1} and R_{t+1}; a
//! non-rotating one 10·mean θ(R_t, R_{t+1})² (or, in the reference's form, the squared
//! difference of rotation vectors). Means are over frames, then over objects.

use super::{Context, Term};
use crate::settings::RotationVelocity;
use crate::so3::{exp, left_jacobian_inverse, log, right_jacobian, right_jacobian_inverse};
use crate::state::PoseGradient;
use glam::DVec3;

/// Factor of the velocity forms for objects that the PAG says keep still (the reference's 10).
pub const STATIC_FACTOR: f64 = 10.0;

/// Translation smoothness.
#[derive(Debug, Clone, Copy, Default)]
pub struct SmoothTranslation;

/// Rotation smoothness.
#[derive(Debug, Clone, Copy, Default)]
pub struct SmoothRotation;

impl Term for SmoothTranslation {
    fn name(&self) -> &'static str {
        "object_smooth_trans"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let objects = ctx.problem.objects.len();
        if objects == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for (o, obj) in ctx.problem.objects.iter().enumerate() {
            let t: Vec<DVec3> = ctx.poses[o].iter().map(|p| p.translation).collect();
            let n = t.len();
            let moving = obj.is_translational || ctx.settings.ignore_motion_flags;
            if moving {
                if n < 3 {
                    continue;
                }
                let w = 1.0 / ((n - 2) * objects) as f64;
                for i in 1..n - 1 {
                    let a = t[i] - (t[i - 1] + t[i + 1]) * 0.5;
                    total += w * a.length_squared();
                    let g = a * (2.0 * w * scale);
                    grad.translation[o][i] += g;
                    grad.translation[o][i - 1] -= g * 0.5;
                    grad.translation[o][i + 1] -= g * 0.5;
                }
            } else {
                if n < 2 {
                    continue;
                }
                let w = STATIC_FACTOR / ((n - 1) * objects) as f64;
                for i in 0..n - 1 {
                    let d = t[i + 1] - t[i];
                    total += w * d.length_squared();
                    let g = d * (2.0 * w * scale);
                    grad.translation[o][i + 1] += g;
                    grad.translation[o][i] -= g;
                }
            }
        }
        total
    }
}

impl Term for SmoothRotation {
    fn name(&self) -> &'static str {
        "object_smooth_rot"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let objects = ctx.problem.objects.len();
        if objects == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for (o, obj) in ctx.problem.objects.iter().enumerate() {
            let r: Vec<_> = ctx.poses[o].iter().map(|p| p.rotation).collect();
            let n = r.len();
            let rotating = obj.is_rotational || ctx.settings.ignore_motion_flags;
            if rotating {
                if n < 3 {
                    continue;
                }
                let w = 1.0 / ((n - 2) * objects) as f64;
                for i in 1..n - 1 {
                    // M = R₋·exp(½ψ), ψ = log(R₋ᵀR₊); A = MᵀR; φ = log A; value |φ|².
                    let (prev, cur, next) = (r[i - 1], r[i], r[i + 1]);
                    let b = prev.transpose() * next;
                    let psi = log(b);
                    let e = exp(psi * 0.5);
                    let m = prev * e;
                    let phi = log(m.transpose() * cur);
                    total += w * phi.length_squared();
                    let s = w * scale;
                    let jr_half_t = right_jacobian(psi * 0.5).transpose();
                    let jr_inv_t = right_jacobian_inverse(psi).transpose();
                    grad.rotation[o][i] += cur * phi * (2.0 * s);
                    grad.rotation[o][i + 1] -= next * (jr_inv_t * (jr_half_t * phi)) * s;
                    grad.rotation[o][i - 1] -=
                        prev * (e * phi * 2.0 - b * (jr_inv_t * (jr_half_t * phi))) * s;
                }
            } else {
                if n < 2 {
                    continue;
                }
                let w = STATIC_FACTOR / ((n - 1) * objects) as f64;
                match ctx.settings.rotation_velocity {
                    RotationVelocity::Geodesic => {
                        for i in 0..n - 1 {
                            let phi = log(r[i].transpose() * r[i + 1]);
                            total += w * phi.length_squared();
                            let g = r[i] * phi * (2.0 * w * scale);
                            grad.rotation[o][i + 1] += g;
                            grad.rotation[o][i] -= g;
                        }
                    }
                    RotationVelocity::RotationVector => {
                        let rv: Vec<DVec3> = r.iter().map(|m| log(*m)).collect();
                        for i in 0..n - 1 {
                            let d = rv[i + 1] - rv[i];
                            total += w * d.length_squared();
                            let g = d * (2.0 * w * scale);
                            grad.rotation[o][i + 1] +=
                                left_jacobian_inverse(rv[i + 1]).transpose() * g;
                            grad.rotation[o][i] -= left_jacobian_inverse(rv[i]).transpose() * g;
                        }
                    }
                }
            }
        }
        total
    }
}
