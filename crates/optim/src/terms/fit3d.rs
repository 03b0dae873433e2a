//! `object_cd3d` and `object_part_cd3d`: one-sided Chamfer distance from the observed 3D points
//! to the posed object (or part) points, per frame, through the Geman–McClure function.
//!
//! Per frame: r = mean over observed points y of NN²(y, R·X + t), computed in the canonical
//! frame as NN²(Rᵀ(y − t), X); the frame's value is GM(r). Object level: mean over frames with
//! points, then over objects. Part level: mean over all (part, frame) pairs that have observed
//! points and labelled canonical points, then over objects.

use super::{Context, Level, Term, geman_mcclure, squared_distance_from};
use crate::problem::Problem;
use crate::settings::{FitKernel, ObjectiveSettings, Projection};
use crate::so3::Pose;
use crate::state::PoseGradient;
use geom::{DistanceGrid, RayPass};
use glam::DVec3;
use rayon::prelude::*;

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
        // The groups' sums in parallel (one restart alone then uses every core), applied in the
        // groups' order: the result does not depend on the threads.
        let flat: Vec<(usize, usize, Option<usize>)> = groups
            .iter()
            .enumerate()
            .flat_map(|(o, g)| g.iter().map(move |&(t, part)| (o, t, part)))
            .collect();
        let sums: Vec<GroupSums> = flat
            .par_iter()
            .map(|&(o, t, part)| group_sums(ctx, o, t, part))
            .collect();
        let mut total = 0.0;
        for (&(o, t, _), sums) in flat.iter().zip(&sums) {
            let weight = 1.0 / (objects * groups[o].len().max(1)) as f64;
            let pose = &ctx.poses[o][t];
            let GroupSums {
                r,
                n,
                sum_g,
                sum_gq,
                sight_t,
                sight_r,
                sum_g_dot_q,
                sight_s,
            } = *sums;
            let n = n as f64;
            let (value, slope) = match ctx.settings.fit_kernel {
                FitKernel::PointwiseGemanMcClure { .. } => (r / n, 1.0),
                FitKernel::ReferenceMeanGemanMcClure => {
                    geman_mcclure(r / n, ctx.settings.robust_rho)
                }
            };
            total += weight * value;
            let k = scale * weight * slope / n;
            grad.add_canonical_sums(o, t, pose, sum_g, sum_gq, k);
            grad.translation[o][t] += sight_t * k;
            grad.rotation[o][t] += sight_r * k;
            if ctx.observation.is_some() {
                // ∂q/∂σ = Rᵀ·e^σy = q + Rᵀ(t − o) for every nearest point; ∂q/∂o = Rᵀ.
                let correction = ctx.observation_correction(o, t);
                let back = pose.rotation.transpose() * (pose.translation - correction.offset);
                let c = &mut grad.observation[o][t];
                c.log_scale += (sum_g_dot_q + sum_g.dot(back) + sight_s) * k;
                c.offset += (pose.rotation * sum_g - sight_t) * k;
            }
        }
        total
    }
}

/// One (frame, part) group's sums over its observed points: the kernel's values, their
/// gradient sums for the nearest points (`Σ g`, `Σ g × q`) and for the lines of sight (world
/// translation and rotation), and the observation scale's shares.
#[derive(Debug, Clone, Copy)]
struct GroupSums {
    r: f64,
    n: usize,
    sum_g: DVec3,
    sum_gq: DVec3,
    sight_t: DVec3,
    sight_r: DVec3,
    sum_g_dot_q: f64,
    sight_s: f64,
}

/// The sums of object `o`'s group (frame `t`, `part` or the whole object).
fn group_sums(ctx: &Context, o: usize, t: usize, part: Option<usize>) -> GroupSums {
    let problem = ctx.problem;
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
    // How far along its line of sight a point is followed through the object.
    let sight = sight_range(ctx.settings);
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
    // Gradient sums of the points measured along their line of sight, in the world.
    let (mut sight_t, mut sight_r) = (DVec3::ZERO, DVec3::ZERO);
    // The points are taken as e^σ·y + o (scaled about the camera centre, then
    // shifted); the gradient with respect to σ gathers Σ g·Rᵀe^σy (nearest points)
    // and the lines' share, that with respect to o is minus the translation's.
    let corrected = ctx.observation.is_some();
    let correction = ctx.observation_correction(o, t);
    let point_scale = correction.log_scale.exp();
    let (mut sum_g_dot_q, mut sight_s) = (0.0, 0.0);
    for y in ordered.chain(natural).step_by(stride) {
        n += 1;
        let scaled = *y * point_scale;
        let y = scaled + correction.offset;
        let q = pose.apply_inverse(y);
        let (d, g) = squared_distance_from(problem, ctx.settings, o, part, q, &mut hint)
            .expect("groups have points");
        // Never nearer than the nearest model (or part) point: a point labelled
        // with one part but inside another keeps its distance to its own part.
        let seen = sight.and_then(|max| {
            let sdf = &problem.objects[o].sdf;
            line_of_sight(sdf, ctx.settings, pose, y, q, d.sqrt(), max)
        });
        if let Some(seen) = seen.filter(|s| s.distance * s.distance > d) {
            let (value, slope) = point_kernel(seen.distance * seen.distance, pointwise);
            r += value;
            let k = 2.0 * seen.distance * slope;
            sight_t += seen.d_translation * k;
            sight_r += seen.d_rotation * k;
            if corrected {
                // The point moves along its own line, whose exit stays put.
                sight_s -= seen.d_translation.dot(scaled) * k;
            }
            continue;
        }
        let (value, slope) = point_kernel(d, pointwise);
        r += value;
        sum_g += g * slope;
        sum_gq += g.cross(q) * slope;
        if corrected {
            sum_g_dot_q += g.dot(q) * slope;
        }
    }
    GroupSums {
        r,
        n,
        sum_g,
        sum_gq,
        sight_t,
        sight_r,
        sum_g_dot_q,
        sight_s,
    }
}

/// One point's share of a frame's sum and its derivative with respect to the squared distance
/// `d`: ρ²d/(d + ρ²) with `p2` = ρ² (quadratic for inliers, bounded for outliers), or `d` itself
/// for the reference's kernel, which applies Geman–McClure to the frame's mean instead.
#[inline]
fn point_kernel(d: f64, p2: Option<f64>) -> (f64, f64) {
    match p2 {
        Some(p2) => {
            let d = d.max(0.0);
            (p2 * d / (d + p2), p2 * p2 / ((d + p2) * (d + p2)))
        }
        None => (d, 1.0),
    }
}

/// An observed point whose nearest model surface faces away from the camera is followed along
/// its line of sight: a normal that far from perpendicular to the line (cosine) counts as facing
/// away; nearer to perpendicular (a side seen at a grazing angle) the nearest point stands.
const FACING_AWAY_COS: f64 = 0.3;

/// How far the line of sight is followed through a model (metres), when the setting is on and
/// the world is the camera's frame (the camera at the origin).
fn sight_range(settings: &ObjectiveSettings) -> Option<f64> {
    if !settings.line_of_sight || settings.projection != Projection::Direct {
        return None;
    }
    Some(match settings.fit_kernel {
        // Beyond 2.5 ρ the kernel is nearly flat (86 % of its bound): the point costs what an
        // outlier costs.
        FitKernel::PointwiseGemanMcClure { rho } => 2.5 * rho,
        FitKernel::ReferenceMeanGemanMcClure => 0.2,
    })
}

/// An observed point measured against the surface its line of sight leaves the posed model
/// through: the distance from the point to that surface's tangent plane at the exit, and that
/// distance's derivatives with respect to the pose's translation and left rotation step (world
/// frame).
struct SightDistance {
    distance: f64,
    d_translation: DVec3,
    d_rotation: DVec3,
}

/// `Some` when the observed world point `y` (canonical `q`) is inside the model, or the model
/// surface nearest to it faces away from the camera at the origin, and its line of sight towards
/// the camera passes through the model: then the point is measured against the surface the
/// camera sees along that line. A point with more than `max` of model along its line has the
/// distance `max` and no gradient: the model would hide it. `None` too where the distance could
/// not exceed `floor` (the point's nearest-point distance, which then stands): the exit is then
/// not refined, or not looked for.
fn line_of_sight(
    sdf: &DistanceGrid,
    settings: &ObjectiveSettings,
    pose: &Pose,
    y: DVec3,
    q: DVec3,
    floor: f64,
    max: f64,
) -> Option<SightDistance> {
    // The distance is at most the exit's along the line (a unit normal's share of it), which
    // is at most `max`; the margin covers the rounding of the normal and the square root.
    let floor = floor * (1.0 - 1e-9);
    if max < floor {
        return None;
    }
    let (value, normal) = sdf.sample_with_gradient_in(q, settings.sdf_outside);
    // Facing away: the outward normal points along the line of sight y, away from the camera
    // (cos > FACING_AWAY_COS, compared squared). A point farther from the surface than the
    // range is an outlier either way.
    let along = (pose.rotation * normal).dot(y);
    let facing_away = along > 0.0
        && along * along
            > FACING_AWAY_COS * FACING_AWAY_COS * normal.length_squared() * y.length_squared();
    if !(facing_away || value < 0.0) || value.abs() > max {
        return None;
    }
    let toward = -y.try_normalize()?; // world: from the point to the camera
    let toward_c = pose.rotation.transpose() * toward;
    let at_q = (value, normal);
    let exit = match sdf.exit_beyond(q, at_q, toward_c, floor, max, settings.sdf_outside) {
        RayPass::Exit(exit) => exit,
        RayPass::Inside => {
            return Some(SightDistance {
                distance: max,
                d_translation: DVec3::ZERO,
                d_rotation: DVec3::ZERO,
            });
        }
        // Beside the model (a point off its silhouette next to a far side), or an exit nearer
        // than the nearest point: the nearest point.
        RayPass::Missed | RayPass::Before => return None,
    };
    // The distance is the exit's tangent plane's, p = n̂·(e − y) with e = y + s·toward. Its
    // gradient is the plane's, held to the object as it moves: that of the distance to the
    // surface the camera sees along the line, whose nearest point to y the exit stands for (as
    // the nearest point's movement drops out of a distance's derivative).
    let unit = (pose.rotation * exit.gradient).try_normalize()?;
    Some(SightDistance {
        distance: unit.dot(toward) * exit.distance,
        d_translation: unit,
        d_rotation: (y - pose.translation).cross(unit),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, ObjectFrame, ObjectModel, Problem};
    use crate::terms::testing::{random_problem, term_value};
    use geom::shapes::box_mesh;
    use geom::{MeshSdf, PinholeCamera};
    use glam::{DVec2, Vec3};

    /// Visits every observed point of four random two-box problems whose observations fill
    /// the boxes' volume: (seed, problem, object, the frame's true pose, the world point).
    fn each_observed_point(mut visit: impl FnMut(u64, &Problem, usize, &Pose, DVec3)) {
        for seed in 0..4 {
            let (problem, poses) = random_problem(seed, 2, 5, IndexSettings::default());
            for (o, object) in problem.objects.iter().enumerate() {
                for (t, pose) in poses[o].iter().enumerate() {
                    for y in &object.frames[t].points {
                        visit(seed, &problem, o, pose, *y);
                    }
                }
            }
        }
    }

    /// The distance to the exit's tangent plane and its pose derivatives agree with central
    /// differences, point by point, on random boxes whose observations fill their volume (so that
    /// many points are inside or face a far wall), wherever the exit is on a flat stretch of the
    /// interpolated field (the same normal after the step: the derivative holds the plane).
    #[test]
    fn line_of_sight_distances_match_finite_differences_on_flat_faces() {
        let settings = ObjectiveSettings::default();
        let max = sight_range(&settings).expect("on by default");
        let (mut checked, mut curved) = (0, 0);
        each_observed_point(|seed, problem, o, pose, y| {
            let object = &problem.objects[o];
            let at = |p: &Pose| {
                let q = p.apply_inverse(y);
                line_of_sight(&object.sdf, &settings, p, y, q, 0.0, max)
            };
            let Some(seen) = at(pose) else { return };
            if seen.distance >= max {
                return;
            }
            let h = 1e-6;
            let mut errors = Vec::new();
            for k in 0..6 {
                let mut e = DVec3::ZERO;
                e[k % 3] = h;
                let step = |sign: f64| match k < 3 {
                    true => pose.retract(e * sign, DVec3::ZERO),
                    false => pose.retract(DVec3::ZERO, e * sign),
                };
                let (a, b) = (at(&step(1.0)), at(&step(-1.0)));
                let (Some(a), Some(b)) = (a, b) else {
                    panic!("seed {seed}: the point changed sides within {h}")
                };
                // The world normal turns with a rotation step; compared in the
                // object's frame, it stays on a flat stretch.
                let normal = |s: &SightDistance, p: &Pose| p.rotation.transpose() * s.d_translation;
                if (normal(&a, &step(1.0)) - normal(&b, &step(-1.0))).length() > 1e-9 {
                    curved += 1;
                    return;
                }
                let fd = (a.distance - b.distance) / (2.0 * h);
                let an = match k < 3 {
                    true => seen.d_rotation[k],
                    false => seen.d_translation[k - 3],
                };
                errors.push((fd, an));
            }
            checked += 1;
            for (fd, an) in errors {
                assert!((fd - an).abs() < 1e-5 * (1.0 + an.abs()), "{fd} vs {an}");
            }
        });
        assert!(
            checked > 20,
            "only {checked} points took the line of sight ({curved} curved)"
        );
    }

    /// A floor at the nearest-point distance changes no answer the term uses: on random boxes
    /// filled with observations, a point's line-of-sight distance with the floor is the one
    /// without it wherever that one beats the nearest point, and absent elsewhere.
    #[test]
    fn the_nearest_point_floor_only_drops_line_of_sight_distances_the_term_discards() {
        let settings = ObjectiveSettings::default();
        let max = sight_range(&settings).expect("on by default");
        let (mut kept, mut dropped) = (0, 0);
        each_observed_point(|seed, problem, o, pose, y| {
            let object = &problem.objects[o];
            let q = pose.apply_inverse(y);
            let (d, _) =
                squared_distance_from(problem, &settings, o, None, q, &mut None).expect("points");
            let at = |floor: f64| line_of_sight(&object.sdf, &settings, pose, y, q, floor, max);
            let (full, floored) = (at(0.0), at(d.sqrt()));
            let used = full.as_ref().filter(|s| s.distance * s.distance > d);
            match (used, floored.filter(|s| s.distance * s.distance > d)) {
                (Some(a), Some(b)) => {
                    assert!((a.distance - b.distance).abs() < 1e-9);
                    assert!((a.d_rotation - b.d_rotation).length() < 1e-6);
                    kept += 1;
                }
                (None, None) => dropped += usize::from(full.is_some()),
                (a, b) => panic!(
                    "seed {seed}: {:?} vs {:?}",
                    a.map(|s| s.distance),
                    b.map(|s| s.distance)
                ),
            }
        });
        assert!(kept > 20 && dropped > 20, "{kept} kept, {dropped} dropped");
    }

    /// The signed distance grid of a box of half-extents `half` about the origin, `n` nodes a
    /// side over ±`extent`.
    fn signed_box_grid(half: Vec3, extent: f64, n: usize) -> DistanceGrid {
        let sdf = MeshSdf::new(&box_mesh(Vec3::ZERO, half, 8));
        DistanceGrid::signed_from_mesh(&sdf, DVec3::splat(-extent), DVec3::splat(extent), [n, n, n])
            .expect("grid")
            .0
    }

    /// The object-level term of a one-frame problem at `pose` (exact nearest points), with or
    /// without the lines of sight.
    fn object_fit(problem: &Problem, pose: Pose, line_of_sight: bool) -> f64 {
        let settings = ObjectiveSettings {
            line_of_sight,
            distance: crate::settings::DistanceBackend::Exact,
            ..ObjectiveSettings::default()
        };
        let term = Fit3d {
            level: Level::Object,
        };
        term_value(&term, problem, &vec![vec![pose]], &settings)
    }

    /// A one-frame, one-part problem: an object with `model` points and the signed `grid`,
    /// observed at the world points `seen`, the camera at the origin.
    fn one_frame_problem(
        name: &str,
        model: Vec<DVec3>,
        grid: DistanceGrid,
        seen: &[DVec3],
    ) -> Problem {
        let labels = vec![0; seen.len()];
        let frame = ObjectFrame::from_labelled(1, seen, &labels, &[DVec2::ZERO], &[0]);
        let object = ObjectModel::new(
            name.into(),
            vec![name.into()],
            model.clone(),
            vec![0; model.len()],
            grid,
            true,
            true,
            vec![frame],
            IndexSettings::default(),
        )
        .expect("object");
        Problem {
            frame_count: 1,
            cameras: vec![PinholeCamera {
                fx: 500.0,
                fy: 500.0,
                cx: 320.0,
                cy: 240.0,
            }],
            alignment: vec![crate::problem::Similarity::IDENTITY],
            objects: vec![object],
            humans: Vec::new(),
            edges: Vec::new(),
            image_size: None,
            silhouettes: Default::default(),
        }
    }

    /// A 40 × 40 × 5 cm plate at 3 m facing the camera: its model points on the whole surface,
    /// its observed points on the face towards the camera (within `seen_half` of its centre),
    /// with a 48³ signed grid; returns the problem and the true pose.
    fn plate_problem(seen_half: f64) -> (Problem, Pose) {
        let half = Vec3::new(0.2, 0.2, 0.025);
        let grid = signed_box_grid(half, 0.3, 48);
        let mut model = Vec::new();
        let steps = 20;
        for i in 0..=steps {
            for j in 0..=steps {
                let (a, b) = (
                    -0.2 + 0.4 * i as f64 / steps as f64,
                    -0.2 + 0.4 * j as f64 / steps as f64,
                );
                model.push(DVec3::new(a, b, -0.025));
                model.push(DVec3::new(a, b, 0.025));
            }
        }
        let truth = Pose {
            rotation: glam::DMat3::IDENTITY,
            translation: DVec3::new(0.0, 0.0, 3.0),
        };
        let seen: Vec<DVec3> = model
            .iter()
            .filter(|p| p.z < 0.0 && p.x.abs() <= seen_half && p.y.abs() <= seen_half)
            .map(|p| truth.apply(*p))
            .collect();
        (one_frame_problem("plate", model, grid, &seen), truth)
    }

    /// The whole term, object and part level, against central differences (pose and
    /// observation scale) where every point is measured along its line of sight through a flat
    /// face: the plate slid 4 cm towards the camera and turned a little, so that the observed
    /// front-face points lie behind its back face, and the lines leave through its front face
    /// away from the edges.
    #[test]
    fn the_term_with_lines_of_sight_matches_finite_differences_on_a_flat_face() {
        let (problem, truth) = plate_problem(0.1);
        let slid = Pose {
            translation: truth.translation - DVec3::new(0.003, -0.002, 0.04),
            ..truth
        }
        .retract(DVec3::new(0.01, -0.02, 0.015), DVec3::ZERO);
        let settings = ObjectiveSettings::default();
        let max = sight_range(&settings).expect("on by default");
        let object = &problem.objects[0];
        let along = object.frames[0]
            .points
            .iter()
            .filter(|y| {
                line_of_sight(
                    &object.sdf,
                    &settings,
                    &slid,
                    **y,
                    slid.apply_inverse(**y),
                    0.0,
                    max,
                )
                .is_some_and(|s| s.distance > 0.02 && s.distance < max)
            })
            .count();
        assert_eq!(
            along,
            object.frames[0].points.len(),
            "every point along its line"
        );
        for level in [Level::Object, Level::Part] {
            let term = Fit3d { level };
            let (value, error) = crate::terms::testing::finite_difference_error(
                &term,
                &problem,
                &vec![vec![slid]],
                &settings,
                1e-6,
            );
            assert!(value > 1e-4, "{level:?}: {value}");
            assert!(error < 1e-4, "{level:?}: relative error {error:.2e}");
        }
    }

    /// A 4 cm bar across the line of sight, observed on the middle 2.4 cm of its face towards
    /// the camera with depth noise of ±1.2 cm (each point once in front of the face, once behind
    /// it). A point behind the face is inside the bar, and its nearest model point is on a side:
    /// the nearest-point distance under-reports it, so the bar's best depth moves towards the
    /// camera. Measured against the face its line of sight leaves through, the best depth is the
    /// truth's.
    #[test]
    fn depth_noise_no_longer_pulls_a_thin_bar_towards_the_camera() {
        let half = Vec3::new(0.2, 0.02, 0.02);
        let grid = signed_box_grid(half, 0.25, 64);
        let half = half.as_dvec3();
        let spacing = 0.004;
        let mut model = Vec::new();
        let steps = |extent: f64| (2.0 * extent / spacing).round() as usize;
        for axis in 0..3 {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            for sign in [-1.0, 1.0] {
                for i in 0..=steps(half[a]) {
                    for j in 0..=steps(half[b]) {
                        let mut p = DVec3::ZERO;
                        p[axis] = sign * half[axis];
                        p[a] = -half[a] + 2.0 * half[a] * i as f64 / steps(half[a]) as f64;
                        p[b] = -half[b] + 2.0 * half[b] * j as f64 / steps(half[b]) as f64;
                        model.push(p);
                    }
                }
            }
        }
        let truth = Pose {
            rotation: glam::DMat3::IDENTITY,
            translation: DVec3::new(0.0, 0.0, 3.0),
        };
        let noise = 0.012;
        let seen: Vec<DVec3> = model
            .iter()
            .filter(|p| p.z < -0.0199 && p.x.abs() < 0.15 && p.y.abs() < 0.0121)
            .flat_map(|p| {
                let y = truth.apply(*p);
                [
                    y * (1.0 + noise / y.length()),
                    y * (1.0 - noise / y.length()),
                ]
            })
            .collect();
        let problem = one_frame_problem("bar", model, grid, &seen);
        // The best depth offset, to the millimetre, within ±1 cm.
        let best = |line_of_sight: bool| {
            (-10i32..=10)
                .map(|mm| {
                    let pose = Pose {
                        translation: truth.translation + DVec3::new(0.0, 0.0, mm as f64 * 1e-3),
                        ..truth
                    };
                    (mm, object_fit(&problem, pose, line_of_sight))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(mm, _)| mm)
                .expect("offsets")
        };
        let (nearest, along) = (best(false), best(true));
        assert!(nearest <= -2, "nearest points: {nearest} mm");
        assert!(along.abs() <= 1, "lines of sight: {along} mm");
    }

    /// A 5 cm plate facing the camera, observed on its front face only: slid towards the camera
    /// by its thickness, its back face fits those points as well as the true pose's front face
    /// does under the nearest-point distance; measured along the lines of sight, the slid pose
    /// costs what a 5 cm miss costs.
    #[test]
    fn a_plate_slid_by_its_thickness_no_longer_fits_its_front_face() {
        let (problem, truth) = plate_problem(0.2);
        let slid = Pose {
            translation: truth.translation - DVec3::new(0.0, 0.0, 0.05),
            ..truth
        };
        let cost = |pose: Pose, line_of_sight: bool| object_fit(&problem, pose, line_of_sight);
        // Nearest points: the slid plate fits as well as the true one (both exact).
        assert!(cost(truth, false) < 1e-12 && cost(slid, false) < 1e-12);
        // Along the lines of sight the slid one misses by 5 cm: ρ²s²/(s² + ρ²) = ρ²/2 at ρ = s.
        assert!(cost(truth, true) < 1e-12, "{}", cost(truth, true));
        let missed = 0.05f64 * 0.05 / 2.0;
        assert!(
            (cost(slid, true) / missed - 1.0).abs() < 0.05,
            "{}",
            cost(slid, true)
        );
    }
}
