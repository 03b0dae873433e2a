//! The objective's terms, one file each, every one with its value and analytic gradient side by
//! side. Names follow the reference code (`object_cd3d`, `nocontact`, …) so values can be
//! compared with it; `docs/objective.md` gives the formulas.

mod contact;
mod fit2d;
mod fit3d;
mod observation;
mod penetration;
mod smooth;

pub use contact::{
    BodyReduction, ContactDrift, ContactGroup, ContactQuery, NoContact, contact_groups,
};
pub(crate) use contact::{body_reduction, contact_tolerance, tolerated};
pub use fit2d::Fit2d;
pub use fit3d::Fit3d;
pub use observation::{ObservationOffsetPrior, ObservationScalePrior};
pub use penetration::Penetration;
pub use smooth::{SmoothRotation, SmoothTranslation};

use crate::problem::Problem;
use crate::settings::{DistanceBackend, ObjectiveSettings};
use crate::state::{ObservationCorrection, PoseGradient, Poses};
use geom::query::NearestHit;
use glam::DVec3;

/// Whether a fitting term compares whole objects or their parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// The whole object's points.
    Object,
    /// Each part's points against that part's observations.
    Part,
}

/// What a term sees when evaluated.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The problem.
    pub problem: &'a Problem,
    /// Current poses, `[object][frame]`.
    pub poses: &'a Poses,
    /// Switches that choose between hoipage's and the reference's behaviour.
    pub settings: &'a ObjectiveSettings,
    /// Contact groups computed once per evaluation and shared by the contact terms.
    pub contact_cache: Option<&'a std::sync::OnceLock<Vec<ContactGroup>>>,
    /// The corrections the observed 3D points are taken with, `[object][frame]`; `None`: the
    /// points as observed.
    pub observation: Option<&'a [Vec<ObservationCorrection>]>,
}

impl Context<'_> {
    /// The correction of object `o`'s observed 3D points in frame `t` (zero without any).
    #[inline]
    pub fn observation_correction(&self, o: usize, t: usize) -> ObservationCorrection {
        self.observation
            .and_then(|s| s.get(o)?.get(t).copied())
            .unwrap_or_default()
    }
}

/// One term of the objective.
pub trait Term: Send + Sync {
    /// The reference's name of the term.
    fn name(&self) -> &'static str;

    /// The unweighted value; adds `scale × ∂value/∂pose` to `grad`.
    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64;
}

/// The Geman–McClure function ρ²r²/(r² + ρ²) and its derivative.
pub(crate) fn geman_mcclure(r: f64, rho: f64) -> (f64, f64) {
    let (r2, p2) = (r * r, rho * rho);
    let d = r2 + p2;
    (p2 * r2 / d, 2.0 * p2 * p2 * r / (d * d))
}

/// The step that takes at most `budget` of `len` items (every one when the budget is 0).
pub(crate) fn budget_stride(len: usize, budget: usize) -> usize {
    match budget {
        0 => 1,
        m => len.div_ceil(m).max(1),
    }
}

/// The set a distance query searches: an object's points or a part's, with its grid.
#[inline]
fn query_set(
    problem: &Problem,
    object: usize,
    part: Option<usize>,
) -> (&geom::query::KdTree<3>, Option<&geom::DistanceGrid>) {
    let o = &problem.objects[object];
    match part {
        None => (&o.index.all, o.index.all_grid.as_ref()),
        Some(p) => (&o.index.part_trees[p], o.index.part_grids[p].as_ref()),
    }
}

/// Squared distance from canonical point `q` to an object's points (or a part's), and its
/// gradient with respect to `q`; `None` when the set is empty.
#[inline]
pub(crate) fn squared_distance(
    problem: &Problem,
    settings: &ObjectiveSettings,
    object: usize,
    part: Option<usize>,
    q: DVec3,
) -> Option<(f64, DVec3)> {
    squared_distance_from(problem, settings, object, part, q, &mut None)
}

/// [`squared_distance`] for a run of spatially coherent queries: `hint` carries the previous
/// query's nearest point, which bounds the next exact search from its first node (the answer is
/// the same). The grids ignore it.
#[inline]
pub(crate) fn squared_distance_from(
    problem: &Problem,
    settings: &ObjectiveSettings,
    object: usize,
    part: Option<usize>,
    q: DVec3,
    hint: &mut Option<NearestHit<3>>,
) -> Option<(f64, DVec3)> {
    let (tree, grid) = query_set(problem, object, part);
    match (settings.distance, grid) {
        (DistanceBackend::Grid, Some(g)) => Some(g.sample_with_gradient(q)),
        _ => {
            let hit = match hint {
                Some(h) => tree.nearest_point_from(&q.to_array(), h),
                None => tree.closest(q)?,
            };
            *hint = Some(hit);
            Some((hit.distance_squared, (q - hit.position()) * 2.0))
        }
    }
}

/// [`squared_distance`] only when it is strictly below `bound`: a minimum over many queries
/// asks each one to beat the best so far, which an exact search proves for most of them at its
/// first node.
#[inline]
pub(crate) fn squared_distance_below(
    problem: &Problem,
    settings: &ObjectiveSettings,
    object: usize,
    part: Option<usize>,
    q: DVec3,
    bound: f64,
) -> Option<(f64, DVec3)> {
    let (tree, grid) = query_set(problem, object, part);
    match (settings.distance, grid) {
        (DistanceBackend::Grid, Some(g)) => Some(g.sample_with_gradient(q)).filter(|x| x.0 < bound),
        _ => {
            let hit = tree.nearest_point_below(&q.to_array(), bound)?;
            Some((hit.distance_squared, (q - hit.position()) * 2.0))
        }
    }
}

#[cfg(test)]
pub(crate) mod testing;

#[cfg(test)]
mod tests {
    use super::testing::{finite_difference_error, random_problem};
    use crate::objective::Objective;
    use crate::problem::IndexSettings;
    use crate::settings::ObjectiveSettings;

    /// Every term of the objective against central differences on random boxes. The 3D fit's
    /// line-of-sight distance holds the exit's tangent plane in its derivative, which the
    /// interpolated field of these coarse boxes bends near every edge: it is checked where it is
    /// exact, on flat faces, in `fit3d`'s tests (point by point and the whole term).
    fn check(settings: ObjectiveSettings, index: IndexSettings) {
        let settings = ObjectiveSettings {
            line_of_sight: false,
            ..settings
        };
        let objective = Objective::standard(settings);
        let mut failures = Vec::new();
        let mut nonzero = std::collections::BTreeMap::new();
        for seed in 0..4 {
            for objects in [1, 2] {
                let (problem, poses) = random_problem(seed, objects, 5, index);
                for (term, _) in &objective.terms {
                    let (value, err) =
                        finite_difference_error(term.as_ref(), &problem, &poses, &settings, 1e-6);
                    if value != 0.0 {
                        *nonzero.entry(term.name()).or_insert(0) += 1;
                    }
                    if err > 1e-4 {
                        failures.push(format!("{} seed {seed} objects {objects}: relative error {err:.2e} (value {value:.3e})", term.name()));
                    }
                }
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
        // Every term was exercised with a non-zero value somewhere.
        for (term, _) in &objective.terms {
            assert!(
                nonzero.get(term.name()).copied().unwrap_or(0) > 0,
                "{} was always zero",
                term.name()
            );
        }
    }

    /// The exact terms' warm-started searches along the space-filling order give the value and
    /// the gradient the stored order gives, up to the order of the sums.
    #[test]
    fn exact_terms_do_not_depend_on_the_order_of_the_queries() {
        let settings = ObjectiveSettings::reference();
        let objective = Objective::standard(settings);
        for seed in 0..4 {
            let (problem, poses) = random_problem(seed, 2, 5, IndexSettings::exact());
            let mut stored = problem.clone();
            for o in &mut stored.objects {
                o.index.observed_order.clear();
            }
            for (term, _) in &objective.terms {
                let (a, ga) = objective
                    .evaluate_term(term.name(), &problem, &poses)
                    .expect("a term");
                let (b, gb) = objective
                    .evaluate_term(term.name(), &stored, &poses)
                    .expect("a term");
                let close =
                    |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-9);
                assert!(close(a, b), "{} seed {seed}: {a} vs {b}", term.name());
                let pairs = ga
                    .rotation
                    .iter()
                    .chain(&ga.translation)
                    .flatten()
                    .zip(gb.rotation.iter().chain(&gb.translation).flatten());
                for (x, y) in pairs {
                    let tol = 1e-10 * (1.0 + x.abs().max_element());
                    assert!((*x - *y).abs().max_element() <= tol, "{}", term.name());
                }
            }
        }
    }

    #[test]
    fn every_term_matches_finite_differences_with_reference_settings() {
        check(ObjectiveSettings::reference(), IndexSettings::exact());
    }

    #[test]
    fn every_term_matches_finite_differences_with_default_settings() {
        check(ObjectiveSettings::default(), IndexSettings::default());
    }

    #[test]
    fn every_term_matches_finite_differences_with_closest_fraction_hand_contact() {
        check(
            ObjectiveSettings {
                contact_fraction: 0.25,
                distance: crate::settings::DistanceBackend::Exact,
                ..ObjectiveSettings::default()
            },
            IndexSettings::exact(),
        );
    }

    #[test]
    fn every_term_matches_finite_differences_with_a_wide_contact_tolerance() {
        // 5 cm: some frames' contacts inside the tolerance, others beyond it.
        check(
            ObjectiveSettings {
                contact_tolerance: 0.05,
                distance: crate::settings::DistanceBackend::Exact,
                ..ObjectiveSettings::default()
            },
            IndexSettings::exact(),
        );
    }

    #[test]
    fn every_term_matches_finite_differences_with_a_wide_mask_tolerance_in_pixels() {
        // 3 px on masks a few pixels off: some pixels inside the tolerance, others beyond it;
        // in pixels², so without the kernel.
        check(
            ObjectiveSettings {
                mask_tolerance_px: 3.0,
                pixel_unit: crate::settings::PixelUnit::Pixel,
                ..ObjectiveSettings::default()
            },
            IndexSettings::default(),
        );
    }

    #[test]
    fn every_term_matches_finite_differences_with_gripping_hands() {
        // Every hand edge a grip: the distance of the hand's centroid.
        check(
            ObjectiveSettings {
                grip_ratio: 100.0,
                distance: crate::settings::DistanceBackend::Exact,
                ..ObjectiveSettings::default()
            },
            IndexSettings::exact(),
        );
    }

    #[test]
    fn every_term_matches_finite_differences_with_smoothness_relative_to_the_holder() {
        check(
            ObjectiveSettings {
                smooth_frame: crate::settings::SmoothFrame::Holder,
                ..ObjectiveSettings::default()
            },
            IndexSettings::default(),
        );
    }

    #[test]
    fn every_term_matches_finite_differences_with_point_and_pixel_budgets() {
        check(
            ObjectiveSettings {
                max_2d_pixels: 3,
                max_3d_points: 3,
                max_2d_model_points: 7,
                ..ObjectiveSettings::default()
            },
            IndexSettings::default(),
        );
    }

    /// The terms run in parallel: the total and its gradient are still the weighted sums of
    /// the terms evaluated alone, whatever the threads did.
    #[test]
    fn the_total_is_the_weighted_sum_of_the_terms_alone() {
        let (problem, poses) = random_problem(4, 2, 5, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let mut grad = crate::state::PoseGradient::zeros_like(&poses);
        let (step, steps) = (200, 600);
        let eval = objective.evaluate(&problem, &poses, step, steps, &mut grad);
        let mut sum = 0.0;
        let mut sum_grad = crate::state::PoseGradient::zeros_like(&poses);
        for ((term, w), (name, value, weight)) in objective.terms.iter().zip(&eval.terms) {
            let (alone, g) = objective
                .evaluate_term(term.name(), &problem, &poses)
                .expect("a term");
            assert_eq!(term.name(), *name);
            assert_eq!(*weight, objective.weight(*w, step, steps));
            assert_eq!(alone, *value, "{name}");
            sum += weight * alone;
            sum_grad.add_scaled(&g, *weight);
        }
        assert!(
            (sum - eval.total).abs() <= 1e-12 * eval.total.abs(),
            "{sum} vs {}",
            eval.total
        );
        let scale = grad.norm();
        sum_grad.add_scaled(&grad, -1.0);
        assert!(sum_grad.norm() <= 1e-9 * scale, "{}", sum_grad.norm());
        // And it is the same every time.
        let mut again = crate::state::PoseGradient::zeros_like(&poses);
        assert_eq!(
            objective.evaluate(&problem, &poses, step, steps, &mut again),
            eval
        );
        assert_eq!(again.rotation, grad.rotation);
        assert_eq!(again.translation, grad.translation);
    }

    #[test]
    fn the_total_matches_finite_differences() {
        let (problem, poses) = random_problem(9, 2, 5, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let mut grad = crate::state::PoseGradient::zeros_like(&poses);
        objective.evaluate(&problem, &poses, 300, 600, &mut grad);
        let scale = grad.norm();
        let h = 1e-6;
        let mut g2 = grad.clone();
        let mut worst = 0.0f64;
        for o in 0..poses.len() {
            for t in 0..poses[o].len() {
                for k in 0..3 {
                    let mut e = glam::DVec3::ZERO;
                    e[k] = h;
                    let mut p = poses.clone();
                    let mut m = poses.clone();
                    p[o][t] = p[o][t].retract(glam::DVec3::ZERO, e);
                    m[o][t] = m[o][t].retract(glam::DVec3::ZERO, -e);
                    let fd = (objective.evaluate(&problem, &p, 300, 600, &mut g2).total
                        - objective.evaluate(&problem, &m, 300, 600, &mut g2).total)
                        / (2.0 * h);
                    worst = worst.max((fd - grad.translation[o][t][k]).abs() / scale);
                }
            }
        }
        assert!(worst < 1e-4, "{worst}");
    }
}
