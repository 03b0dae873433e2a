//! `object_cd2d` and `object_part_cd2d`: Chamfer distance from the mask pixels to the projected
//! posed object (or part) points, no visibility test (as the reference), averaged like the 3D
//! terms; at object level by default also from the projected object's visible points to the mask
//! ([`crate::silhouette`]). By default in metres² at the object's observed depth, through the 3D
//! terms' kernel, and free within a pixel tolerance; in pixels² with neither, one-sided, as the
//! reference ([`PixelUnit`]).
//!
//! The projected points move every evaluation, so their nearest-neighbour structure is a bucket
//! grid rebuilt per frame in linear time; the masks' structures are built once.

use super::fit3d::fit_groups;
use super::{Context, Level, Term, budget_stride};
use crate::settings::{FitKernel, PixelUnit, Projection};
use crate::state::PoseGradient;
use geom::query::PointBuckets2;
use glam::{DMat3, DVec2, DVec3};

/// How far apart (pixels, along each axis) two queries may be for the second to start from the
/// first one's answer: neighbours in a raster-ordered mask, or in a budget's every other pixel.
const NEIGHBOUR_PX: f64 = 2.0;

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
        let silhouettes = (ctx.settings.two_sided_masks && self.level == Level::Object)
            .then(|| problem.silhouettes.get(problem));
        let mut buckets = PointBuckets2::default();
        let mut projected: Vec<DVec2> = Vec::new();
        // The camera-frame point of every projected one (its Jacobian is taken only for the
        // few points a gradient reaches).
        let mut in_camera: Vec<DVec3> = Vec::new();
        let mut thinned: Vec<DVec3> = Vec::new();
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
                let all: &[DVec3] = match part {
                    None => &obj.index.projected_points,
                    Some(p) => &obj.index.projected_part_points[p],
                };
                // A model budget takes every k-th of the index's projected points.
                let model_stride = budget_stride(all.len(), ctx.settings.max_2d_model_points);
                let model: &[DVec3] = if model_stride == 1 {
                    all
                } else {
                    thinned.clear();
                    thinned.extend(all.iter().step_by(model_stride));
                    &thinned
                };
                projected.clear();
                in_camera.clear();
                for x in model {
                    let y = a * pose.apply(*x) + b;
                    in_camera.push(y);
                    projected.push(camera.project(y).unwrap_or(DVec2::NAN));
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
                let cost = |d: f64| pixel_cost(d, tolerance, unit, kernel);
                let mut sum = 0.0;
                let mut n = 0usize;
                let mut hits: Vec<(usize, DVec2, f64)> = Vec::new();
                let observed = match part {
                    None => &frame.pixels,
                    Some(p) => &frame.part_pixels[p],
                };
                // A pixel budget takes every k-th pixel (an even subset of raster-ordered masks).
                let stride = budget_stride(observed.len(), ctx.settings.max_2d_pixels);
                // A pixel next to the one before (a mask in raster order) starts its search
                // from that one's answer, which prunes a far pixel's search from its first
                // cell; a pixel taken at random (the reference's subsets) starts afresh.
                let mut last: Option<(DVec2, usize)> = None;
                for q in observed.iter().step_by(stride) {
                    n += 1;
                    let hint = last
                        .filter(|(p, _)| (*q - *p).abs().max_element() <= NEIGHBOUR_PX)
                        .map(|(_, j)| (j, projected[j]));
                    if let Some((j, d)) = buckets.nearest_from(*q, hint) {
                        last = Some((*q, j));
                        let (value, slope) = cost(d);
                        sum += value;
                        hits.push((j, projected[j] - *q, slope));
                    }
                }
                if n == 0 {
                    continue;
                }
                total += weight * sum / n as f64;
                let mut scaled = vec![(scale * weight / n as f64, hits)];
                // The other side: the visible projected model against the mask.
                if let Some(silhouettes) = silhouettes
                    && part.is_none()
                    && let Some(shape) = silhouettes.mask(o, t)
                {
                    let occluders = silhouettes.occluders(t);
                    let mut sum = 0.0;
                    let mut hits: Vec<(usize, DVec2, f64)> = Vec::new();
                    // The same budget as the mask side: every k-th projected point.
                    let stride = budget_stride(model.len(), ctx.settings.max_2d_pixels);
                    let mut m = 0usize;
                    for (j, &u) in projected.iter().enumerate().step_by(stride) {
                        m += 1;
                        if !u.is_finite() || !in_image(u, problem.image_size) || shape.contains(u) {
                            continue;
                        }
                        if occluders.is_some_and(|g| g.hides(o, u, in_camera[j].z)) {
                            continue;
                        }
                        if let Some((q, d)) = shape.nearest_boundary(u) {
                            let (value, slope) = cost(d);
                            sum += value;
                            hits.push((j, u - q, slope));
                        }
                    }
                    let m = m.max(1) as f64;
                    total += weight * sum / m;
                    scaled.push((scale * weight / m, hits));
                }
                let at = a.transpose();
                for (s, hits) in scaled {
                    for (j, r, slope) in hits {
                        // ∂|u − q|²/∂y' = 2·Jᵀ(u − q); ∂y'/∂y = A.
                        let Some((_, [ju, jv])) = camera.project_with_jacobian(in_camera[j]) else {
                            continue;
                        };
                        let g = at * ((ju * r.x + jv * r.y) * 2.0);
                        grad.add_world_point(o, t, pose, model[j], g, s * slope);
                    }
                }
            }
        }
        total
    }
}

/// Whether pixel `u` lies in an image of `size` (always, when the size is unknown).
fn in_image(u: DVec2, size: Option<[u32; 2]>) -> bool {
    size.is_none_or(|[w, h]| {
        u.x >= -0.5 && u.y >= -0.5 && u.x < w as f64 - 0.5 && u.y < h as f64 - 0.5
    })
}

/// The cost of a squared pixel distance `d` and its slope with respect to `d`: `(√d − τ)²`
/// beyond the tolerance τ (pixels), times `unit` (metres² per pixel², or 1), through the
/// Geman–McClure kernel of squared scale `kernel` where one is set.
fn pixel_cost(d: f64, tau: f64, unit: f64, kernel: Option<f64>) -> (f64, f64) {
    let (e2, de) = if tau <= 0.0 {
        (d, 1.0)
    } else {
        let r = d.sqrt();
        if r <= tau {
            return (0.0, 0.0);
        }
        ((r - tau) * (r - tau), (r - tau) / r)
    };
    let s = unit * e2;
    match kernel {
        Some(p2) => (
            p2 * s / (s + p2),
            de * unit * p2 * p2 / ((s + p2) * (s + p2)),
        ),
        None => (s, de * unit),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, observed_depths};
    use crate::settings::ObjectiveSettings;
    use crate::state::Poses;
    use crate::terms::testing::{finite_difference_error, random_problem, term_value};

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

    /// One object in one frame whose mask is the full rectangle its points project to at
    /// `poses`, and a person far behind the camera; and the mask's pixel bounds.
    fn masked_at_its_pose() -> (crate::problem::Problem, Poses, [f64; 4]) {
        let (mut problem, poses) = random_problem(5, 1, 1, IndexSettings::exact());
        let camera = problem.cameras[0];
        let uv: Vec<DVec2> = problem.objects[0]
            .index
            .projected_points
            .iter()
            .filter_map(|x| camera.project(poses[0][0].apply(*x)))
            .collect();
        let (lo, hi) = uv.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), u| (lo.min(*u), hi.max(*u)),
        );
        let (lo, hi) = (lo.floor(), hi.ceil());
        let frame = &mut problem.objects[0].frames[0];
        frame.pixels = (lo.y as i64..=hi.y as i64)
            .flat_map(|y| (lo.x as i64..=hi.x as i64).map(move |x| DVec2::new(x as f64, y as f64)))
            .collect();
        for v in &mut problem.humans[0].vertices {
            v.z = -5.0;
        }
        (problem, poses, [lo.x, lo.y, hi.x, hi.y])
    }

    /// The model-to-mask side alone: the two-sided object term less the one-sided one.
    fn model_to_mask(problem: &crate::problem::Problem, poses: &Poses) -> f64 {
        let term = Fit2d {
            level: Level::Object,
        };
        let both = ObjectiveSettings::default();
        let one = ObjectiveSettings {
            two_sided_masks: false,
            ..both
        };
        term_value(&term, problem, poses, &both) - term_value(&term, problem, poses, &one)
    }

    #[test]
    fn the_model_to_mask_side_stops_a_projection_growing_past_the_mask() {
        let (problem, poses, bounds) = masked_at_its_pose();
        assert_eq!(model_to_mask(&problem, &poses), 0.0);
        // Nearer the camera the projection grows past the mask (away from the principal point,
        // below and above it).
        let mut nearer = poses.clone();
        nearer[0][0].translation.z *= 0.7;
        assert!(model_to_mask(&problem, &nearer) > 0.0);
        let grown = model_to_mask(&problem, &nearer);
        assert!(grown > 0.0);
        // Its gradient is the value's: model-to-mask alone, the one-sided side being ~0 here.
        let term = Fit2d {
            level: Level::Object,
        };
        let settings = ObjectiveSettings::default();
        let (value, error) = finite_difference_error(&term, &problem, &nearer, &settings, 1e-6);
        assert!(value > 0.0 && error < 1e-4, "{value}: {error}");
        // A sheet of a person's vertices across the whole image, at depth `z`.
        let sheet = |z: f64| {
            let mut p = problem.clone();
            let camera = p.cameras[0];
            let vertices: Vec<DVec3> = (0..40 * 30)
                .map(|i| camera.back_project((i % 40) as f64 * 8.0, (i / 40) as f64 * 8.0, z))
                .collect();
            let labels = vec![pag::BodyPart::Hips.code(); vertices.len()];
            p.humans = vec![
                crate::problem::HumanTrack::new(
                    "sheet".into(),
                    vertices.clone(),
                    vertices.len(),
                    labels,
                )
                .expect("person"),
            ];
            p
        };
        // In front of the object it hides every point: nothing to compare.
        let z = nearer[0][0].translation.z;
        assert_eq!(model_to_mask(&sheet(z - 0.5), &nearer), 0.0);
        // Far behind it hides nothing.
        assert_eq!(model_to_mask(&sheet(z + 1.0), &nearer), grown);
        // Points beyond the image's edge cannot be in the mask: not compared.
        let mut cropped = problem.clone();
        cropped.image_size = Some([320, bounds[3] as u32 + 1]);
        let crop = model_to_mask(&cropped, &nearer);
        assert!(crop > 0.0 && crop < grown, "{crop} vs {grown}");
    }

    #[test]
    fn metres_at_the_observed_depth_do_not_depend_on_the_image_resolution() {
        for level in [Level::Object, Level::Part] {
            let term = Fit2d { level };
            let (problem, poses) = random_problem(3, 2, 4, IndexSettings::exact());
            let mut doubled = problem.clone();
            doubled_resolution(&mut doubled);
            // (The mask tolerance is in pixels, as a mask's boundary error is: left out here.
            // So is the model-to-mask side: a doubled mask pixel set is a sparse mask.)
            let metres = ObjectiveSettings {
                mask_tolerance_px: 0.0,
                two_sided_masks: false,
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
