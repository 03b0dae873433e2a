//! `object_cd2d` and `object_part_cd2d`: one-sided Chamfer distance from the mask pixels to the
//! projected posed object (or part) points, no visibility test (as the reference), averaged like
//! the 3D terms. By default in metres² at the object's observed depth, through the 3D terms'
//! kernel, and free within a pixel tolerance; in pixels² with neither, as the reference
//! ([`PixelUnit`]).
//!
//! The projected points move every evaluation, so their nearest-neighbour structure is a bucket
//! grid rebuilt per frame in linear time.

use super::fit3d::fit_groups;
use super::{Context, Level, Term};
use crate::settings::{FitKernel, PixelUnit, Projection};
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
                // Metres per pixel at the object's observed depth, squared (or 1: pixels).
                let unit = match ctx.settings.pixel_unit {
                    PixelUnit::Pixel => 1.0,
                    PixelUnit::ObservedDepth => {
                        let m = obj.index.observed_depth[t] / (camera.fx * camera.fy).sqrt();
                        m * m
                    }
                };
                // In metres the 3D terms' pointwise kernel applies: a stray mask pixel far from
                // the object costs at most ρ², as a flying 3D point does.
                let kernel = match (ctx.settings.pixel_unit, ctx.settings.fit_kernel) {
                    (PixelUnit::ObservedDepth, FitKernel::PointwiseGemanMcClure { rho }) => {
                        Some(rho * rho)
                    }
                    _ => None,
                };
                let tolerance = ctx.settings.mask_tolerance_px;
                let mut sum = 0.0;
                let mut n = 0usize;
                let mut hits: Vec<(usize, DVec2, f64)> = Vec::new();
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
                        // (√d − τ)² beyond the tolerance, and its slope with respect to d.
                        let (e2, de) = match tolerance {
                            0.0 => (d, 1.0),
                            tau => {
                                let r = d.sqrt();
                                if r <= tau {
                                    (0.0, 0.0)
                                } else {
                                    ((r - tau) * (r - tau), (r - tau) / r)
                                }
                            }
                        };
                        let s = unit * e2;
                        // The value's slope with respect to the squared pixel distance.
                        let slope = match kernel {
                            Some(p2) => {
                                sum += p2 * s / (s + p2);
                                de * unit * p2 * p2 / ((s + p2) * (s + p2))
                            }
                            None => {
                                sum += s;
                                de * unit
                            }
                        };
                        hits.push((j, projected[j] - *q, slope));
                    }
                }
                if n == 0 {
                    continue;
                }
                total += weight * sum / n as f64;
                let s = scale * weight / n as f64;
                let at = a.transpose();
                for (j, r, slope) in hits {
                    // ∂|u − q|²/∂y' = 2·Jᵀ(u − q); ∂y'/∂y = A.
                    let [ju, jv] = jacobians[j];
                    let g = at * ((ju * r.x + jv * r.y) * 2.0);
                    grad.add_world_point(o, t, pose, model[j], g, s * slope);
                }
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, observed_depths};
    use crate::settings::ObjectiveSettings;
    use crate::terms::testing::{random_problem, term_value};

    /// Doubles the image: focal lengths, principal point and every mask pixel.
    fn doubled_resolution(problem: &mut crate::problem::Problem) {
        for c in &mut problem.cameras {
            c.fx *= 2.0;
            c.fy *= 2.0;
            c.cx *= 2.0;
            c.cy *= 2.0;
        }
        for o in &mut problem.objects {
            for f in &mut o.frames {
                for q in f
                    .pixels
                    .iter_mut()
                    .chain(f.part_pixels.iter_mut().flatten())
                {
                    *q *= 2.0;
                }
            }
        }
    }

    #[test]
    fn metres_at_the_observed_depth_do_not_depend_on_the_image_resolution() {
        for level in [Level::Object, Level::Part] {
            let term = Fit2d { level };
            let (problem, poses) = random_problem(3, 2, 4, IndexSettings::exact());
            let mut doubled = problem.clone();
            doubled_resolution(&mut doubled);
            // (The mask tolerance is in pixels, as a mask's boundary error is: left out here.)
            let metres = ObjectiveSettings {
                mask_tolerance_px: 0.0,
                ..ObjectiveSettings::default()
            };
            let pixels = ObjectiveSettings {
                pixel_unit: PixelUnit::Pixel,
                ..metres
            };
            let a = term_value(&term, &problem, &poses, &metres);
            let b = term_value(&term, &doubled, &poses, &metres);
            assert!(a > 0.0);
            assert!((a - b).abs() <= 1e-9 * a, "{a} vs {b}");
            // In pixels the same misfit costs four times as much.
            let p = term_value(&term, &problem, &poses, &pixels);
            let q = term_value(&term, &doubled, &poses, &pixels);
            assert!((q - 4.0 * p).abs() <= 1e-9 * q, "{p} vs {q}");
            // Metres²: about (2 m / 500 px)² per px² in this scene.
            let ratio = a / p;
            assert!((1e-5..3e-5).contains(&ratio), "{ratio}");
        }
    }

    #[test]
    fn the_mask_tolerance_forgives_pixels_near_the_projection_only() {
        let term = Fit2d {
            level: Level::Object,
        };
        let (problem, poses) = random_problem(5, 2, 4, IndexSettings::exact());
        let value = |tau: f64| {
            let settings = ObjectiveSettings {
                mask_tolerance_px: tau,
                ..ObjectiveSettings::default()
            };
            term_value(&term, &problem, &poses, &settings)
        };
        let values: Vec<f64> = [0.0, 0.5, 1.0, 2.0, 4.0].into_iter().map(value).collect();
        assert!(values[0] > 0.0);
        // A wider tolerance never costs more, and strictly less while pixels lie beyond it.
        for w in values.windows(2) {
            assert!(w[1] < w[0], "{values:?}");
        }
        // Every pixel lies within 50 px of the projected object here.
        assert_eq!(value(50.0), 0.0);
    }

    #[test]
    fn observed_depth_is_the_median_else_the_nearest_frame_else_one_metre() {
        use crate::problem::ObjectFrame;
        let frame = |z: &[f64]| ObjectFrame {
            points: z.iter().map(|&z| DVec3::new(0.1, 0.0, z)).collect(),
            ..ObjectFrame::default()
        };
        let frames = vec![
            frame(&[]),
            frame(&[3.0, 1.0, 2.0]),
            frame(&[]),
            frame(&[]),
            frame(&[5.0, 4.0, 6.0, 4.5]),
            frame(&[]),
        ];
        assert_eq!(observed_depths(&frames), vec![2.0, 2.0, 2.0, 5.0, 5.0, 5.0]);
        // Frame 1 is as near to frame 0 as to frame 2: the earlier one wins.
        let tie = [frame(&[2.0]), frame(&[]), frame(&[4.0])];
        assert_eq!(observed_depths(&tie), vec![2.0, 2.0, 4.0]);
        assert_eq!(observed_depths(&[frame(&[]), frame(&[])]), vec![1.0, 1.0]);
        // Points at or behind the camera do not count.
        assert_eq!(observed_depths(&[frame(&[-2.0, 0.0, 3.0])]), vec![3.0]);
    }
}
