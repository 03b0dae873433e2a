//! `object_smooth_trans` and `object_smooth_rot`: temporal smoothness gated by the PAG's motion
//! flags (HOI-PAGE §3.4, "Temporal Smoothness").
//!
//! Translation: a translating object pays mean‖t_t − ½(t_{t−1} + t_{t+1})‖² (acceleration); a
//! non-translating one 10·mean‖t_{t+1} − t_t‖² (velocity). Rotation: a rotating object pays the
//! mean squared geodesic angle between R_t and the slerp midpoint of R_{t−1} and R_{t+1}; a
//! non-rotating one 10·mean θ(R_t, R_{t+1})² (or, in the reference's form, the squared
//! difference of rotation vectors). Means are over frames, then over objects.
//!
//! With [`SmoothFrame::Holder`] a translating object held by continuous, relatively static body
//! contacts pays the acceleration of `t_t − c_t`, `c_t` the mean of those body parts' vertex
//! centres in frame t (the people are fixed, so `c_t` is a constant of the term).

use super::{ContactQuery, Context, Term, contact_groups};
use crate::settings::{RotationVelocity, SmoothFrame};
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
            let mut t: Vec<DVec3> = ctx.poses[o].iter().map(|p| p.translation).collect();
            let n = t.len();
            let moving = obj.is_translational || ctx.settings.ignore_motion_flags;
            if moving {
                if let Some(holder) = holder_centres(ctx, o) {
                    for (ti, c) in t.iter_mut().zip(holder) {
                        *ti -= c;
                    }
                }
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

/// Per frame, the mean centre of the body parts that hold object `o` (continuous, relatively
/// static body contacts), when the settings measure smoothness against them and there are any.
fn holder_centres(ctx: &Context, o: usize) -> Option<Vec<DVec3>> {
    if ctx.settings.smooth_frame != SmoothFrame::Holder {
        return None;
    }
    let problem = ctx.problem;
    let holders: Vec<(usize, Vec<u32>)> = contact_groups(ctx)
        .into_iter()
        .filter(|g| g.object == o && g.is_continuous && g.is_rel_static)
        .filter_map(|g| match g.query {
            ContactQuery::Body {
                human, vertices, ..
            } if !vertices.is_empty() => Some((human, vertices)),
            _ => None,
        })
        .collect();
    if holders.is_empty() {
        return None;
    }
    let share = 1.0 / holders.len() as f64;
    Some(
        (0..problem.frame_count)
            .map(|t| {
                holders
                    .iter()
                    .map(|(h, vertices)| {
                        let verts = problem.humans[*h].frame(t);
                        vertices.iter().map(|&v| verts[v as usize]).sum::<DVec3>()
                            * (share / vertices.len() as f64)
                    })
                    .sum()
            })
            .collect(),
    )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, Problem};
    use crate::settings::ObjectiveSettings;
    use crate::terms::testing::random_problem;

    #[test]
    fn an_object_carried_rigidly_by_its_hand_is_smooth_relative_to_the_hand() {
        let (mut problem, mut poses) = random_problem(5, 1, 7, IndexSettings::default());
        problem.objects[0].is_translational = true;
        // The person swings: every vertex moves on a curve, so the hand accelerates.
        let h = &problem.humans[0];
        let n = h.vertex_count;
        let swung: Vec<DVec3> = (0..problem.frame_count)
            .flat_map(|t| {
                let wiggle = DVec3::new((t as f64).sin() * 0.05, 0.0, 0.0);
                h.frame(t)
                    .iter()
                    .map(move |v| *v + wiggle)
                    .collect::<Vec<_>>()
            })
            .collect();
        problem.humans[0] =
            crate::problem::HumanTrack::new(h.name.clone(), swung, n, h.part_labels.clone())
                .expect("same layout");
        let holder_settings = ObjectiveSettings {
            smooth_frame: SmoothFrame::Holder,
            ..ObjectiveSettings::default()
        };
        let world_settings = ObjectiveSettings {
            smooth_frame: SmoothFrame::World,
            ..holder_settings
        };
        let value =
            |problem: &Problem, poses: &crate::state::Poses, settings: &ObjectiveSettings| {
                crate::terms::testing::term_value(&SmoothTranslation, problem, poses, settings)
            };
        // The object follows the hand's centre exactly, 10 cm below it.
        let ctx = Context {
            problem: &problem,
            poses: &poses,
            settings: &holder_settings,
            contact_cache: None,
            observation: None,
        };
        let centres = holder_centres(&ctx, 0).expect("object 0 has a continuous static hand edge");
        for (p, c) in poses[0].iter_mut().zip(&centres) {
            p.translation = *c - DVec3::Y * 0.1;
        }
        assert!(value(&problem, &poses, &holder_settings) < 1e-20);
        let world = value(&problem, &poses, &world_settings);
        assert!(world > 1e-9, "{world}");
        // Without a holder the two agree.
        problem
            .edges
            .retain(|e| !(e.is_continuous && e.is_rel_static));
        assert_eq!(
            value(&problem, &poses, &holder_settings),
            value(&problem, &poses, &world_settings)
        );
    }
}
