//! The total objective: a weighted sum over a list of terms, each weight ramping from a start to
//! an end value over the steps. An ablation removes terms from the list.

use crate::problem::Problem;
use crate::settings::{ObjectiveSettings, PixelUnit, WeightRamp};
use crate::state::{ObservationCorrection, PoseGradient, Poses};
use crate::terms::{
    ContactDrift, ContactGroup, Context, Fit2d, Fit3d, Level, NoContact, ObservationOffsetPrior,
    ObservationScalePrior, Penetration, SmoothRotation, SmoothTranslation, Term,
};
use rayon::prelude::*;

/// A term's weight at the first and the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TermWeight {
    /// Weight at step 0.
    pub start: f64,
    /// Weight at the last step.
    pub end: f64,
}

/// Terms with their weights, and the switches they share.
pub struct Objective {
    /// The terms.
    pub terms: Vec<(Box<dyn Term>, TermWeight)>,
    /// Shared switches.
    pub settings: ObjectiveSettings,
}

/// One evaluation: the weighted total and every term's unweighted value and weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Σ weight × value.
    pub total: f64,
    /// (name, unweighted value, weight at this step).
    pub terms: Vec<(&'static str, f64, f64)>,
}

/// The contact groups of one evaluation kept for the next ones of a run
/// ([`crate::SolverSettings::contact_refresh`]). Resolving them is what chooses the body side of
/// an edge under [`crate::settings::ContactSide::Closer`], from every frame's distances to both
/// hands: on the standard scene (four such edges) a fifth of a coarse evaluation, for a choice
/// that poses moving by millimetres per step rarely change.
#[derive(Debug, Clone, Default)]
pub struct ContactReuse {
    /// Evaluations that share one resolution (0 or 1: each resolves its own).
    pub every: usize,
    /// The last groups and how many evaluations have used them.
    kept: Option<(usize, Vec<ContactGroup>)>,
}

impl ContactReuse {
    /// Reuse over `every` evaluations.
    pub fn every(every: usize) -> ContactReuse {
        ContactReuse { every, kept: None }
    }

    /// The kept groups if fewer than `every` evaluations have used them (counting this one).
    fn take_fresh(&mut self) -> Option<Vec<ContactGroup>> {
        match self.kept.as_mut() {
            Some((used, groups)) if *used < self.every => {
                *used += 1;
                Some(groups.clone())
            }
            _ => {
                self.kept = None;
                None
            }
        }
    }

    /// Keeps an evaluation's groups: a new resolution starts its count at one.
    fn keep(&mut self, groups: Option<Vec<ContactGroup>>) {
        match (&self.kept, groups) {
            (Some(_), _) | (None, None) => {}
            (None, Some(g)) => self.kept = Some((1, g)),
        }
    }
}

/// The paper's ablations (HOI-PAGE Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ablation {
    /// "w/o PF": no part-level fitting (`object_part_cd3d`, `object_part_cd2d`).
    NoPartFitting,
    /// "w/o PC": no part-level contact, neither its continuity (`nocontact`) nor its dynamics
    /// (`contact_drift`), HOI-PAGE §3.4 "Part-Level Contact", nor the observation scales that
    /// the contacts pin (the pipeline also leaves the contacts out of the pose search's scores).
    NoPartContact,
    /// "w/o OMS": motion flags ignored by the smoothness terms.
    NoMotionStates,
}

impl Objective {
    /// Every term of the reference with its weights (docs/reference.md §5); the 2D terms' weights
    /// follow the settings' pixel unit (docs/objective.md).
    pub fn standard(settings: ObjectiveSettings) -> Objective {
        let w = |start: f64, end: f64| TermWeight { start, end };
        // The reference weighs pixels² by 1e-4 at both levels; in metres² at the observed depth
        // the 2D terms weigh as the 3D terms of their level (docs/objective.md).
        let (w2d, w2d_part) = match settings.pixel_unit {
            PixelUnit::Pixel => (1e-4, 1e-4),
            PixelUnit::ObservedDepth => (1e3, 1e2),
        };
        let terms: Vec<(Box<dyn Term>, TermWeight)> = vec![
            (
                Box::new(Fit3d {
                    level: Level::Object,
                }),
                w(1e3, 1e3),
            ),
            (
                Box::new(Fit2d {
                    level: Level::Object,
                }),
                w(w2d, w2d),
            ),
            (Box::new(Fit3d { level: Level::Part }), w(1e2, 1e2)),
            (
                Box::new(Fit2d { level: Level::Part }),
                w(w2d_part, w2d_part),
            ),
            (Box::new(SmoothTranslation), w(1e3, 1e3)),
            (Box::new(SmoothRotation), w(1e3, 1e3)),
            (Box::new(Penetration), w(0.0, 10.0)),
            (Box::new(NoContact), w(1e3, 1e3)),
            (Box::new(ContactDrift), w(10.0, 1e3)),
        ];
        let mut terms = terms;
        if settings.observation_scale {
            terms.push((Box::new(ObservationScalePrior), w(1e2, 1e2)));
        }
        if settings.observation_offset {
            terms.push((Box::new(ObservationOffsetPrior), w(1e2, 1e2)));
        }
        Objective { terms, settings }
    }

    /// Applies an ablation.
    pub fn ablate(mut self, ablation: Ablation) -> Objective {
        match ablation {
            Ablation::NoPartFitting => self
                .terms
                .retain(|(t, _)| !matches!(t.name(), "object_part_cd3d" | "object_part_cd2d")),
            Ablation::NoPartContact => self
                .terms
                // The observation scales exist for the contacts too (docs/objective.md).
                .retain(|(t, _)| {
                    !matches!(
                        t.name(),
                        "nocontact" | "contact_drift" | "observation_scale" | "observation_offset"
                    )
                }),
            Ablation::NoMotionStates => self.settings.ignore_motion_flags = true,
        }
        self
    }

    /// Removes a term by name; returns whether it was there.
    pub fn remove(&mut self, name: &str) -> bool {
        let before = self.terms.len();
        self.terms.retain(|(t, _)| t.name() != name);
        self.terms.len() != before
    }

    /// Sets a term's weight by name; returns whether it was there.
    pub fn set_weight(&mut self, name: &str, weight: TermWeight) -> bool {
        match self.terms.iter_mut().find(|(t, _)| t.name() == name) {
            Some((_, w)) => {
                *w = weight;
                true
            }
            None => false,
        }
    }

    /// A term's weight at `step` of `steps`.
    pub fn weight(&self, w: TermWeight, step: usize, steps: usize) -> f64 {
        let f = match self.settings.ramp {
            WeightRamp::EndInclusive if steps > 1 => step as f64 / (steps - 1) as f64,
            WeightRamp::EndInclusive => 1.0,
            WeightRamp::Reference => step as f64 / steps.max(1) as f64,
        };
        w.start + (w.end - w.start) * f
    }

    /// Whether the solver fits the observation scales with the poses: the setting is on, the
    /// world is the camera's frame (the scales are about the camera centre), and the prior that
    /// holds them is among the terms.
    pub fn fits_observation_scales(&self) -> bool {
        self.fits_with_prior(self.settings.observation_scale, "observation_scale")
    }

    /// Whether the solver fits the observation offsets with the poses: as
    /// [`Objective::fits_observation_scales`], for the setting and the prior of the offsets.
    pub fn fits_observation_offsets(&self) -> bool {
        self.fits_with_prior(self.settings.observation_offset, "observation_offset")
    }

    /// A correction's setting is `on`, the world is the camera's frame and its prior `prior` is
    /// among the terms.
    fn fits_with_prior(&self, on: bool, prior: &str) -> bool {
        on && self.settings.projection == crate::settings::Projection::Direct
            && self.terms.iter().any(|(t, _)| t.name() == prior)
    }

    /// Whether the solver fits any per-frame correction of the observed points (a scale, an
    /// offset or both).
    pub fn fits_observation_corrections(&self) -> bool {
        self.fits_observation_scales() || self.fits_observation_offsets()
    }

    /// Evaluates the objective at `poses` for `step` of `steps`, writing the gradient of the
    /// weighted total into `grad` (cleared first).
    pub fn evaluate(
        &self,
        problem: &Problem,
        poses: &Poses,
        step: usize,
        steps: usize,
        grad: &mut PoseGradient,
    ) -> Evaluation {
        self.evaluate_with(&self.settings, problem, poses, step, steps, grad)
    }

    /// [`Objective::evaluate`] with other switches than the objective's own (e.g. coarser
    /// budgets for the first steps); the weights are the objective's.
    pub fn evaluate_with(
        &self,
        settings: &ObjectiveSettings,
        problem: &Problem,
        poses: &Poses,
        step: usize,
        steps: usize,
        grad: &mut PoseGradient,
    ) -> Evaluation {
        self.evaluate_reusing(
            settings,
            problem,
            poses,
            None,
            step,
            steps,
            grad,
            &mut ContactReuse::default(),
        )
    }

    /// [`Objective::evaluate_with`] at the observation corrections `corrections` (`None`: the
    /// points as observed, and no gradient for them), taking the contact groups from `reuse`
    /// while they are fresh enough and leaving this evaluation's there (resolved anew when they
    /// were not).
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_reusing(
        &self,
        settings: &ObjectiveSettings,
        problem: &Problem,
        poses: &Poses,
        corrections: Option<&[Vec<ObservationCorrection>]>,
        step: usize,
        steps: usize,
        grad: &mut PoseGradient,
        reuse: &mut ContactReuse,
    ) -> Evaluation {
        grad.clear();
        let cache = std::sync::OnceLock::new();
        if let Some(groups) = reuse.take_fresh() {
            let _ = cache.set(groups);
        }
        let ctx = Context {
            problem,
            poses,
            settings,
            contact_cache: Some(&cache),
            observation: corrections,
        };
        // The contact groups first, so that the terms sharing them never wait on each other.
        crate::terms::contact_groups(&ctx);
        // The terms run in parallel, each into a gradient of its own; the values and gradients
        // are then summed in the terms' order, so the result does not depend on the threads.
        // One restart alone (or fewer restarts than cores) thereby uses every core.
        let parts: Vec<(f64, f64, PoseGradient)> = self
            .terms
            .par_iter()
            .with_max_len(1)
            .map(|(term, w)| {
                let weight = self.weight(*w, step, steps);
                let mut g = PoseGradient::zeros_like(poses);
                // A zero weight still reports the value (the gradient contribution is zero).
                let value = term.evaluate(&ctx, weight, &mut g);
                (value, weight, g)
            })
            .collect();
        reuse.keep(cache.into_inner());
        let mut total = 0.0;
        let mut terms = Vec::with_capacity(self.terms.len());
        for ((term, _), (value, weight, g)) in self.terms.iter().zip(&parts) {
            grad.add_scaled(g, 1.0);
            total += weight * value;
            terms.push((term.name(), *value, *weight));
        }
        Evaluation { total, terms }
    }

    /// Evaluates one term alone: its unweighted value and gradient.
    pub fn evaluate_term(
        &self,
        name: &str,
        problem: &Problem,
        poses: &Poses,
    ) -> Option<(f64, PoseGradient)> {
        self.evaluate_term_sharing(name, problem, poses, None)
    }

    /// The contact groups that an evaluation at `poses` resolves first and its terms share.
    pub fn contact_groups(&self, problem: &Problem, poses: &Poses) -> Vec<ContactGroup> {
        let ctx = Context {
            problem,
            poses,
            settings: &self.settings,
            contact_cache: None,
            observation: None,
        };
        crate::terms::contact_groups(&ctx)
    }

    /// [`Objective::evaluate_term`] with the contact groups already resolved (by
    /// [`Objective::contact_groups`] at the same poses), as an evaluation's terms get them: the
    /// term's own cost, without the resolution's.
    pub fn evaluate_term_sharing(
        &self,
        name: &str,
        problem: &Problem,
        poses: &Poses,
        groups: Option<Vec<ContactGroup>>,
    ) -> Option<(f64, PoseGradient)> {
        let (term, _) = self.terms.iter().find(|(t, _)| t.name() == name)?;
        let cache = std::sync::OnceLock::new();
        if let Some(groups) = groups {
            let _ = cache.set(groups);
        }
        let ctx = Context {
            problem,
            poses,
            settings: &self.settings,
            contact_cache: Some(&cache),
            observation: None,
        };
        let mut grad = PoseGradient::zeros_like(poses);
        let value = term.evaluate(&ctx, 1.0, &mut grad);
        Some((value, grad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::IndexSettings;
    use crate::settings::ContactSide;
    use crate::terms::testing::random_problem;
    use glam::DVec3;

    /// The terms and their groups run on whatever threads are free; the values and gradients
    /// are summed in a fixed order, so one thread and three give the same bits.
    #[test]
    fn an_evaluation_does_not_depend_on_the_thread_count() {
        let (problem, poses) = random_problem(3, 2, 6, IndexSettings::default());
        for settings in [ObjectiveSettings::default(), ObjectiveSettings::reference()] {
            let objective = Objective::standard(settings);
            let on = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                pool.install(|| {
                    let mut grad = PoseGradient::zeros_like(&poses);
                    let e = objective.evaluate(&problem, &poses, 3, 10, &mut grad);
                    (e.total, e.terms, grad)
                })
            };
            let (one, three) = (on(1), on(3));
            assert!(one.0.is_finite() && one.0 > 0.0, "{}", one.0);
            assert_eq!(one, three);
        }
    }

    #[test]
    fn reused_contact_groups_last_their_evaluations_then_follow_the_poses() {
        // The test person's hands are 0.4 m apart in x; object 0 starts at the left one.
        let (problem, poses) = random_problem(5, 1, 3, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings {
            contact_side: ContactSide::Closer,
            ..Default::default()
        });
        let mut moved = poses.clone();
        for pose in &mut moved[0] {
            pose.translation += DVec3::new(0.4, 0.0, 0.0);
        }
        assert_ne!(
            objective.contact_groups(&problem, &poses),
            objective.contact_groups(&problem, &moved),
            "the closer side follows the poses"
        );
        let mut grad = PoseGradient::zeros_like(&poses);
        let mut fresh = |p: &Poses| objective.evaluate(&problem, p, 2, 10, &mut grad).total;
        let (at_start, at_moved) = (fresh(&poses), fresh(&moved));
        let mut reuse = ContactReuse::every(3);
        let mut grad = PoseGradient::zeros_like(&poses);
        let mut reusing = |p: &Poses, reuse: &mut ContactReuse| {
            objective
                .evaluate_reusing(
                    &objective.settings,
                    &problem,
                    p,
                    None,
                    2,
                    10,
                    &mut grad,
                    reuse,
                )
                .total
        };
        assert_eq!(reusing(&poses, &mut reuse), at_start);
        // The next two evaluations keep the start's sides.
        let stale = reusing(&moved, &mut reuse);
        assert_ne!(stale, at_moved);
        assert_eq!(reusing(&moved, &mut reuse), stale);
        // The fourth resolves at its own poses, and keeps those.
        assert_eq!(reusing(&moved, &mut reuse), at_moved);
        assert_eq!(reusing(&moved, &mut reuse), at_moved);
        // Every evaluation resolves its own with 1 (and 0).
        for every in [0, 1] {
            let mut reuse = ContactReuse::every(every);
            assert_eq!(reusing(&poses, &mut reuse), at_start);
            assert_eq!(reusing(&moved, &mut reuse), at_moved);
        }
    }
}
