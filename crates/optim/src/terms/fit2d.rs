//! `object_cd2d` and `object_part_cd2d`: one-sided Chamfer distance in pixels² from the mask
//! pixels to the projected posed object (or part) points, no robust kernel, no visibility test
//! (as the reference). Averaged like the 3D terms.
//!
//! The projected points move every evaluation, so their nearest-neighbour structure is a bucket
//! grid rebuilt per frame in linear time.

use super::fit3d::fit_groups;
use super::{Context, Level, Term};
use crate::settings::Projection;
use crate::state::PoseGradient;
use geom::query::PointBuckets2;
use glam::{DMat3, DVec2, DVec3};

/// The 2D fitting term at object or part level.
#[derive(Debug, Clone, Copy)]
pub struct Fit2d {
    /// Object or part level.
    pub level: Level,
}

impl Term for Fit2d {
    fn name(&self) -> &'static str {
        match self.level {
            Level::Object => "object_cd2d",
            Level::Part => "object_part_cd2d",
        }
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let problem = ctx.problem;
        let groups: Vec<Vec<(usize, Option<usize>)>> = (0..problem.objects.len())
            .map(|o| fit_groups(problem, o, self.level, true))
            .collect();
        let objects = groups.iter().filter(|g| !g.is_empty()).count();
        if objects == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        let mut buckets = PointBuckets2::default();
        let mut projected: Vec<DVec2> = Vec::new();
        let mut jacobians: Vec<[DVec3; 2]> = Vec::new();
        for (o, obj_groups) in groups.iter().enumerate() {
            let obj = &problem.objects[o];
            let weight = 1.0 / (objects * obj_groups.len().max(1)) as f64;
            for &(t, part) in obj_groups {
                let pose = &ctx.poses[o][t];
                let camera = &problem.cameras[t];
                // The reference maps posed points through the frame's alignment before projecting.
                let (a, b) = match ctx.settings.projection {
                    Projection::Direct => (DMat3::IDENTITY, DVec3::ZERO),
                    Projection::ReferenceAlignment => {
                        let m = &problem.alignment[t];
                        (m.rotation * m.scale, m.translation)
                    }
                };
                let model: &[DVec3] = match part {
                    None => &obj.index.projected_points,
                    Some(p) => &obj.index.projected_part_points[p],
                };
                projected.clear();
                jacobians.clear();
                for x in model {
                    let y = a * pose.apply(*x) + b;
                    match camera.project_with_jacobian(y) {
                        Some((uv, j)) => {
                            projected.push(uv);
                            jacobians.push(j);
                        }
                        None => {
                            projected.push(DVec2::NAN);
                            jacobians.push([DVec3::ZERO; 2]);
                        }
                    }
                }
                buckets.rebuild(&projected, 3.0);
                let frame = &obj.frames[t];
                let mut sum = 0.0;
                let mut n = 0usize;
                let mut hits: Vec<(usize, DVec2)> = Vec::new();
                let observed = match part {
                    None => &frame.pixels,
                    Some(p) => &frame.part_pixels[p],
                };
                // A pixel budget takes every k-th pixel (an even subset of raster-ordered masks).
                let stride = match ctx.settings.max_2d_pixels {
                    0 => 1,
                    m => observed.len().div_ceil(m).max(1),
                };
                for q in observed.iter().step_by(stride) {
                    n += 1;
                    if let Some((j, d)) = buckets.nearest(*q) {
                        sum += d;
                        hits.push((j, projected[j] - *q));
                    }
                }
                if n == 0 {
                    continue;
                }
                total += weight * sum / n as f64;
                let s = scale * weight / n as f64;
                let at = a.transpose();
                for (j, r) in hits {
                    // ∂|u − q|²/∂y' = 2·Jᵀ(u − q); ∂y'/∂y = A.
                    let [ju, jv] = jacobians[j];
                    let g = at * ((ju * r.x + jv * r.y) * 2.0);
                    grad.add_world_point(o, t, pose, model[j], g, s);
                }
            }
        }
        total
    }
}
