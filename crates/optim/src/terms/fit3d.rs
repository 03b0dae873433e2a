//! `object_cd3d` and `object_part_cd3d`: one-sided Chamfer distance from the observed 3D points
//! to the posed object (or part) points, per frame, through the Geman–McClure function.
//!
//! Per frame: r = mean over observed points y of NN²(y, R·X + t), computed in the canonical
//! frame as NN²(Rᵀ(y − t), X); the frame's value is GM(r). Object level: mean over frames with
//! points, then over objects. Part level: mean over all (part, frame) pairs that have observed
//! points and labelled canonical points, then over objects.

use super::{Context, Level, Term, geman_mcclure, squared_distance_from};
use crate::problem::Problem;
use crate::settings::FitKernel;
use crate::state::PoseGradient;
use glam::DVec3;

/// The 3D fitting term at object or part level.
#[derive(Debug, Clone, Copy)]
pub struct Fit3d {
    /// Object or part level.
    pub level: Level,
}

/// The (frame, part) groups an object's fitting term averages over; shared with the 2D term.
pub(crate) fn fit_groups(
    problem: &Problem,
    o: usize,
    level: Level,
    pixels: bool,
) -> Vec<(usize, Option<usize>)> {
    let obj = &problem.objects[o];
    let count = |t: usize, part: Option<usize>| {
        let f = &obj.frames[t];
        match (part, pixels) {
            (None, false) => f.points.len(),
            (None, true) => f.pixels.len(),
            (Some(p), false) => f.part_points[p].len(),
            (Some(p), true) => f.part_pixels[p].len(),
        }
    };
    match level {
        Level::Object => (0..problem.frame_count)
            .filter(|&t| count(t, None) > 0)
            .map(|t| (t, None))
            .collect(),
        Level::Part => (0..obj.parts.len())
            .filter(|&p| !obj.part_points(p).is_empty())
            .flat_map(|p| {
                (0..problem.frame_count)
                    .filter(move |&t| count(t, Some(p)) > 0)
                    .map(move |t| (t, Some(p)))
            })
            .collect(),
    }
}

impl Term for Fit3d {
    fn name(&self) -> &'static str {
        match self.level {
            Level::Object => "object_cd3d",
            Level::Part => "object_part_cd3d",
        }
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let problem = ctx.problem;
        let groups: Vec<Vec<(usize, Option<usize>)>> = (0..problem.objects.len())
            .map(|o| fit_groups(problem, o, self.level, false))
            .collect();
        let objects = groups.iter().filter(|g| !g.is_empty()).count();
        if objects == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for (o, obj_groups) in groups.iter().enumerate() {
            let weight = 1.0 / (objects * obj_groups.len().max(1)) as f64;
            for &(t, part) in obj_groups {
                let pose = &ctx.poses[o][t];
                let frame = &problem.objects[o].frames[t];
                let (mut r, mut sum_g, mut sum_gq) = (0.0, DVec3::ZERO, DVec3::ZERO);
                let observed = match part {
                    None => &frame.points,
                    Some(p) => &frame.part_points[p],
                };
                let pointwise = match ctx.settings.fit_kernel {
                    FitKernel::PointwiseGemanMcClure { rho } => Some(rho * rho),
                    FitKernel::ReferenceMeanGemanMcClure => None,
                };
                // Exact searches go along the frame's space-filling curve, so that each starts
                // near its answer (in the stored order when the frames were changed after the
                // build); grid lookups gain nothing from it.
                let exact = ctx.settings.distance == crate::settings::DistanceBackend::Exact;
                let order = problem.objects[o]
                    .index
                    .observed_order
                    .get(t)
                    .and_then(|f| match part {
                        None => Some(&f.points),
                        Some(p) => f.part_points.get(p),
                    })
                    .filter(|order| exact && order.len() == observed.len());
                let mut hint = None;
                let ordered = order.into_iter().flatten().map(|&i| &observed[i as usize]);
                let natural = observed
                    .iter()
                    .take(if order.is_some() { 0 } else { usize::MAX });
                // A point budget takes every k-th point along that order.
                let stride = super::budget_stride(observed.len(), ctx.settings.max_3d_points);
                let mut n = 0usize;
                for y in ordered.chain(natural).step_by(stride) {
                    n += 1;
                    let q = pose.apply_inverse(*y);
                    let (d, g) =
                        squared_distance_from(problem, ctx.settings, o, part, q, &mut hint)
                            .expect("groups have points");
                    match pointwise {
                        // ρ²s/(s + ρ²) per point: quadratic for inliers, bounded for outliers.
                        Some(p2) => {
                            let s = d.max(0.0);
                            r += p2 * s / (s + p2);
                            let slope = p2 * p2 / ((s + p2) * (s + p2));
                            sum_g += g * slope;
                            sum_gq += g.cross(q) * slope;
                        }
                        None => {
                            r += d;
                            sum_g += g;
                            sum_gq += g.cross(q);
                        }
                    }
                }
                let n = n as f64;
                let (value, slope) = match pointwise {
                    Some(_) => (r / n, 1.0),
                    None => geman_mcclure(r / n, ctx.settings.robust_rho),
                };
                total += weight * value;
                grad.add_canonical_sums(o, t, pose, sum_g, sum_gq, scale * weight * slope / n);
            }
        }
        total
    }
}
