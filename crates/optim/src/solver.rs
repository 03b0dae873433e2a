//! Adam over per-frame SE(3) poses with restarts: each restart starts from its own initial
//! rotations, all run in parallel, and the best final loss wins (the released reference code
//! never picks one).
//!
//! A step evaluates the objective, flattens the gradient (δ then t for every object and frame),
//! takes an Adam step in that tangent space and retracts: `R ← exp(δ)·R`, `t ← t + Δt`.

use crate::adam::{Adam, AdamSettings};
use crate::objective::{ContactReuse, Evaluation, Objective};
use crate::problem::Problem;
use crate::so3::{Pose, exp};
use crate::state::{ObservationCorrections, PoseGradient, Poses, zero_corrections};
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// How long and how fast to optimise.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverSettings {
    /// Adam steps per restart (the reference: 600).
    pub steps: usize,
    /// Adam's constants (the reference: learning rate 1e-2, PyTorch defaults otherwise).
    pub adam: AdamSettings,
    /// How the learning rate changes over the steps.
    pub schedule: LearningRateSchedule,
    /// Give an object that the PAG says does not rotate (translate) a single rotation
    /// (translation) for all frames, instead of per-frame values held together only by the
    /// smoothness penalty (the reference); see docs/objective.md.
    pub tie_static_motion: bool,
    /// Successive halving of the restarts: after a first stretch, only the most promising go on.
    pub screening: Screening,
    /// Coarse-to-fine: the first steps fit fewer points and pixels (none for a result written
    /// before it).
    #[serde(default)]
    pub coarse: CoarseBudgets,
    /// Steps between two resolutions of the contact groups (which body side an edge takes
    /// under `ContactSide::Closer`, from the current poses); the steps between reuse the last
    /// one. 1: every evaluation resolves its own (the reference's per-step choice, and results
    /// written before this setting).
    #[serde(default = "every_step")]
    pub contact_refresh: usize,
    /// Share of the steps, in [0, 1), during which the observation corrections (each frame's
    /// scale and offset of an object's observed points) stay at zero: the poses first settle on
    /// the points as observed, and only then do the corrections take the drift that contacts and
    /// masks contradict (by default the second half, as the learning rate decays). Fitted from
    /// the first step, they co-adapt with poses still far from the answer and can hold a thin
    /// object in a turned valley (docs/objective.md, "When the corrections are fitted"). 0: from
    /// the first step (results written before this setting).
    #[serde(default)]
    pub corrections_from: f64,
}

fn every_step() -> usize {
    1
}

/// Coarse-to-fine budgets: the first `fraction` of the steps evaluate the fitting terms on at
/// most this many observed points and mask pixels per frame (and part), the rest on the
/// objective's own budgets. The early steps move the poses by centimetres, which a tenth of the
/// points settles as well as all of them; the last steps, which set the millimetres, see every
/// point. Never finer than the objective's budgets.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoarseBudgets {
    /// Share of the steps run coarse, in [0, 1] (0: none).
    pub fraction: f64,
    /// Mask pixels (and projected model points) per frame and part while coarse.
    pub max_2d_pixels: usize,
    /// Observed 3D points per frame and part while coarse.
    pub max_3d_points: usize,
    /// Projected model points per frame and part of the 2D terms while coarse.
    #[serde(default)]
    pub max_2d_model_points: usize,
}

impl CoarseBudgets {
    /// Every step at the objective's budgets.
    pub const NONE: CoarseBudgets = CoarseBudgets {
        fraction: 0.0,
        max_2d_pixels: 0,
        max_3d_points: 0,
        max_2d_model_points: 0,
    };

    /// Whether step `step` of `steps` runs coarse.
    pub fn applies(&self, step: usize, steps: usize) -> bool {
        (step as f64) < self.fraction * steps as f64
    }

    /// The objective's settings with these budgets where they are tighter.
    pub fn tighten(
        &self,
        full: &crate::settings::ObjectiveSettings,
    ) -> crate::settings::ObjectiveSettings {
        // 0 means no budget: the tighter of two budgets is the smaller non-zero one.
        let tighter = |a: usize, b: usize| match (a, b) {
            (0, b) => b,
            (a, 0) => a,
            (a, b) => a.min(b),
        };
        crate::settings::ObjectiveSettings {
            max_2d_pixels: tighter(full.max_2d_pixels, self.max_2d_pixels),
            max_3d_points: tighter(full.max_3d_points, self.max_3d_points),
            max_2d_model_points: tighter(full.max_2d_model_points, self.max_2d_model_points),
            ..*full
        }
    }
}

impl Default for CoarseBudgets {
    fn default() -> Self {
        CoarseBudgets::NONE
    }
}

/// Successive halving: every restart runs `steps` steps, then per interaction component (on the
/// component's own loss, with the final weights) the best restart and at most `keep` − 1 more
/// run to the end; the others stop there, marked screened out. A further restart goes on only
/// when it is not a duplicate of one kept (its poses within [`DUPLICATE_DEG`] and
/// [`DUPLICATE_M`] in the median frame: the same basin, which would end at the same answer) and
/// its loss is within `margin` of the best (relatively). `keep` = 0 (or no more restarts than
/// `keep`) runs every restart to the end.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Screening {
    /// Steps every restart takes before the choice.
    pub steps: usize,
    /// At most this many restarts kept per interaction component.
    pub keep: usize,
    /// A restart after the best is kept only within this relative loss of the best, and never
    /// as a duplicate of a kept one (`None`: the best `keep`, as a result written before it).
    #[serde(default)]
    pub margin: Option<f64>,
}

/// Two restarts whose poses are this close (degrees, in the median frame of every object of
/// the component) and [`DUPLICATE_M`] are in one basin after the screening's steps.
pub const DUPLICATE_DEG: f64 = 2.0;
/// See [`DUPLICATE_DEG`]: metres.
pub const DUPLICATE_M: f64 = 0.02;

impl Screening {
    /// Every restart to the end.
    pub const NONE: Screening = Screening {
        steps: 0,
        keep: 0,
        margin: None,
    };

    /// Whether `restarts` restarts of `steps` steps are screened.
    pub fn applies(&self, restarts: usize, steps: usize) -> bool {
        self.keep > 0 && restarts > self.keep && self.steps > 0 && self.steps < steps
    }
}

/// The learning rate over the steps.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LearningRateSchedule {
    /// Constant (the reference).
    Constant,
    /// Constant until `start` (a fraction of the steps), then a cosine down to `final_factor`
    /// times the rate at the last step. With a constant rate Adam's steps stay about the rate in
    /// size, so the poses jitter by about a centimetre around the optimum.
    CosineTail {
        /// Fraction of the steps after which the decay starts.
        start: f64,
        /// Rate at the last step, relative to the initial rate.
        final_factor: f64,
    },
}

impl LearningRateSchedule {
    /// The factor on the learning rate at `step` of `steps`.
    pub fn factor(self, step: usize, steps: usize) -> f64 {
        match self {
            LearningRateSchedule::Constant => 1.0,
            LearningRateSchedule::CosineTail {
                start,
                final_factor,
            } => {
                let x = step as f64 / (steps.max(2) - 1) as f64;
                if x <= start {
                    1.0
                } else {
                    let u = ((x - start) / (1.0 - start)).min(1.0);
                    final_factor
                        + (1.0 - final_factor) * 0.5 * (1.0 + (std::f64::consts::PI * u).cos())
                }
            }
        }
    }
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            steps: 600,
            adam: AdamSettings::default(),
            schedule: LearningRateSchedule::CosineTail {
                start: 0.5,
                final_factor: 0.02,
            },
            tie_static_motion: true,
            screening: Screening {
                steps: 50,
                keep: 2,
                margin: Some(0.03),
            },
            coarse: CoarseBudgets {
                fraction: 2.0 / 3.0,
                max_2d_pixels: 100,
                max_3d_points: 200,
                max_2d_model_points: 800,
            },
            contact_refresh: 10,
            corrections_from: 0.5,
        }
    }
}

impl SolverSettings {
    /// Whether the solver fits object `o`'s per-frame observation scales with the poses: the
    /// objective fits scales ([`Objective::fits_observation_scales`]) and the object's are pinned
    /// ([`Problem::fits_observation_scale`]; a tied translation pins them too).
    pub fn fits_observation_scale(
        &self,
        problem: &Problem,
        objective: &Objective,
        o: usize,
    ) -> bool {
        let tied = self.ties_motion(&objective.settings)
            && problem
                .objects
                .get(o)
                .is_some_and(|obj| !obj.is_translational);
        objective.fits_observation_scales() && problem.fits_observation_scale(o, tied)
    }

    /// Whether the solver fits object `o`'s per-frame observation offsets with the poses: the
    /// objective fits offsets ([`Objective::fits_observation_offsets`]) and a continuous contact
    /// ties the object to a person ([`Problem::has_continuous_body_contact`]), which with the
    /// masks pins where the object is while its points shift. A still object's offsets would
    /// leave its one translation to the masks and contacts alone: nothing but the point map
    /// measures its depth, so it keeps its points' observed position.
    pub fn fits_observation_offset(
        &self,
        problem: &Problem,
        objective: &Objective,
        o: usize,
    ) -> bool {
        objective.fits_observation_offsets() && problem.has_continuous_body_contact(o)
    }

    /// Whether an object the PAG says does not rotate (translate) gets one rotation
    /// (translation) for all frames: the setting is on and the objective reads the motion flags.
    pub fn ties_motion(&self, objective: &crate::settings::ObjectiveSettings) -> bool {
        self.tie_static_motion && !objective.ignore_motion_flags
    }

    /// Checks the step count, Adam's constants and the schedule.
    pub fn validate(&self) -> Result<(), crate::settings::SettingsError> {
        use crate::settings::check;
        check(self.steps >= 1, "steps", self.steps as f64, "at least 1")?;
        let c = self.coarse.fraction;
        check(
            (0.0..=1.0).contains(&c),
            "coarse.fraction",
            c,
            "a fraction in [0, 1]",
        )?;
        let c = self.corrections_from;
        check(
            (0.0..1.0).contains(&c),
            "corrections_from",
            c,
            "a fraction in [0, 1)",
        )?;
        let a = &self.adam;
        let lr = a.learning_rate;
        check(
            lr.is_finite() && lr > 0.0,
            "learning_rate",
            lr,
            "a positive number",
        )?;
        for (name, b) in [("adam.beta1", a.beta1), ("adam.beta2", a.beta2)] {
            check((0.0..1.0).contains(&b), name, b, "a number in [0, 1)")?;
        }
        let e = a.epsilon;
        check(
            e.is_finite() && e > 0.0,
            "adam.epsilon",
            e,
            "a positive number",
        )?;
        if let LearningRateSchedule::CosineTail {
            start,
            final_factor,
        } = self.schedule
        {
            check(
                (0.0..=1.0).contains(&start),
                "schedule.start",
                start,
                "a fraction in [0, 1]",
            )?;
            let f = final_factor;
            check(
                f.is_finite() && f > 0.0,
                "schedule.final_factor",
                f,
                "a positive number",
            )?;
        }
        Ok(())
    }

    /// The reference's solver: 600 steps of Adam at a constant 1e-2.
    pub fn reference() -> SolverSettings {
        SolverSettings {
            steps: 600,
            adam: AdamSettings::default(),
            schedule: LearningRateSchedule::Constant,
            tie_static_motion: false,
            screening: Screening::NONE,
            coarse: CoarseBudgets::NONE,
            contact_refresh: 1,
            corrections_from: 0.0,
        }
    }
}

/// The loss of every step of one restart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LossHistory {
    /// Weighted total per step (evaluated before the step's update).
    pub total: Vec<f64>,
    /// Each term's unweighted value per step, in objective order.
    pub terms: Vec<(&'static str, Vec<f64>)>,
}

/// One finished (or interrupted) restart.
#[derive(Debug, Clone)]
pub struct RestartResult {
    /// Restart index.
    pub index: usize,
    /// Final poses.
    pub poses: Poses,
    /// The objective at the final poses with the last step's weights.
    pub final_evaluation: Evaluation,
    /// Loss per step.
    pub history: LossHistory,
    /// Steps taken.
    pub steps_done: usize,
    /// Stopped by the screening (successive halving) after its steps: never chosen.
    pub screened_out: bool,
    /// The final observation corrections (scales and offsets, `[object][frame]`) when the
    /// objective fits any ([`crate::ObjectiveSettings::observation_scale`],
    /// [`crate::ObjectiveSettings::observation_offset`]); the final evaluation is at these.
    pub observation_corrections: Option<ObservationCorrections>,
}

/// Where restart `k` starts: rotations per object.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialRotations {
    /// `rotations[k][object]`.
    pub rotations: Vec<Vec<DMat3>>,
}

/// An orthonormal frame given by its up and forward directions (forward made perpendicular to up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UprightFrame {
    /// Up.
    pub up: DVec3,
    /// Forward (the front of an object; towards the camera for the world).
    pub forward: DVec3,
}

impl UprightFrame {
    /// The world's: up is the camera's up (−y in OpenCV axes), forward points at the camera
    /// (−z), so that an object at yaw 0 shows its front to the camera.
    pub const OPENCV_WORLD: UprightFrame = UprightFrame {
        up: DVec3::NEG_Y,
        forward: DVec3::NEG_Z,
    };

    /// Columns forward, up, forward × up.
    fn matrix(&self) -> DMat3 {
        let up = self.up.normalize();
        let f = (self.forward - up * self.forward.dot(up)).normalize();
        DMat3::from_cols(f, up, f.cross(up))
    }
}

/// The rotation that stands an object upright facing the world's forward: it turns the
/// object's up onto the world's up and its forward onto the world's forward.
pub fn upright(object: UprightFrame, world: UprightFrame) -> DMat3 {
    world.matrix() * object.matrix().transpose()
}

impl InitialRotations {
    /// Yaw candidates: each object stood upright facing the world's forward ([`upright`]),
    /// then turned by `yaw_deg[k][object]` degrees about world up (right-handed about the up
    /// direction).
    pub fn from_yaws(
        yaw_deg: &[Vec<f64>],
        objects: &[UprightFrame],
        world: UprightFrame,
    ) -> InitialRotations {
        InitialRotations {
            rotations: yaw_deg
                .iter()
                .map(|per_object| {
                    per_object
                        .iter()
                        .zip(objects)
                        .map(|(&y, &object)| {
                            exp(world.up.normalize() * y.to_radians()) * upright(object, world)
                        })
                        .collect()
                })
                .collect(),
        }
    }
}

/// Initial poses for one restart (docs/reference.md §6): R_t = R for every frame and
/// t_t = c_t − R·S, with S the bounding-box centre of the object's canonical points and c_t that
/// of its observed points in frame t (frames without points copy the nearest frame with some;
/// an object never observed starts at S mapped to the origin's 2 m ahead).
pub fn initial_poses(problem: &Problem, rotations: &[DMat3]) -> Poses {
    problem
        .objects
        .iter()
        .zip(rotations)
        .map(|(obj, &r)| {
            let centres: Vec<Option<DVec3>> = obj
                .frames
                .iter()
                .map(|f| {
                    if f.points.is_empty() {
                        return None;
                    }
                    robust_box_centre(&f.points)
                })
                .collect();
            let s = obj.centre();
            (0..problem.frame_count)
                .map(|t| {
                    let nearest = (0..problem.frame_count)
                        .filter(|&u| centres[u].is_some())
                        .min_by_key(|&u| (u as i64 - t as i64).abs());
                    let c = nearest
                        .and_then(|u| centres[u])
                        .unwrap_or(DVec3::new(0.0, 0.0, 2.0));
                    Pose {
                        rotation: r,
                        translation: c - r * s,
                    }
                })
                .collect()
        })
        .collect()
}

/// The bounding-box centre of `points` after dropping outliers: points farther than 3 median
/// absolute deviations from the median on any axis (flying pixels of a point map). On clean
/// surface samples nothing is dropped (a uniform spread ends at 2 MADs), so this is the plain
/// bounding-box centre there.
pub(crate) fn robust_box_centre(points: &[DVec3]) -> Option<DVec3> {
    let median = |mut v: Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut m = DVec3::ZERO;
    let mut mad = DVec3::ZERO;
    for axis in 0..3 {
        let vals: Vec<f64> = points.iter().map(|p| p[axis]).collect();
        m[axis] = median(vals.clone());
        mad[axis] = median(vals.iter().map(|x| (x - m[axis]).abs()).collect());
    }
    let keep = |p: &DVec3| (0..3).all(|a| (p[a] - m[a]).abs() <= 3.0 * mad[a] + 1e-9);
    let (lo, hi) = points.iter().filter(|p| keep(p)).fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    (lo.x <= hi.x).then_some((lo + hi) * 0.5)
}

/// Runs Adam from `initial` for `settings.steps` steps. `on_step(step, total)` is called after
/// every evaluation; `cancel` stops the run early (the poses reached so far are kept).
pub fn optimize(
    problem: &Problem,
    objective: &Objective,
    initial: Poses,
    settings: &SolverSettings,
    cancel: &AtomicBool,
    on_step: &(dyn Fn(usize, f64) + Sync),
) -> (Poses, LossHistory, usize) {
    let mut run = Run::new(problem, objective, initial, settings);
    run.advance(
        problem,
        objective,
        settings,
        settings.steps,
        cancel,
        on_step,
    );
    (run.poses, run.history, run.done)
}

/// The nearest observed depth (m) at which an observation scale's step is taken in metres
/// ([`Run::advance`]): nearer, a step would scale the points by more than a learning rate.
const MIN_SCALE_DEPTH: f64 = 0.5;

/// The largest observation offset the solver fits (metres): an alignment to the people leaves
/// millimetres; a larger disagreement between the points and the contacts is the pose's to
/// resolve, and early in a fit, while the pose is still far off, an unbounded offset would take
/// it instead.
pub const MAX_OBSERVATION_OFFSET: f64 = 0.02;

/// One restart's Adam run, resumable: what successive halving pauses between its stretches.
struct Run {
    poses: Poses,
    /// The observation corrections fitted with the poses, when the objective has them.
    corrections: Option<ObservationCorrections>,
    layout: ParameterLayout,
    adam: Adam,
    grad: PoseGradient,
    flat: Vec<f64>,
    step_vec: Vec<f64>,
    history: LossHistory,
    done: usize,
    contacts: ContactReuse,
}

impl Run {
    fn new(
        problem: &Problem,
        objective: &Objective,
        initial: Poses,
        settings: &SolverSettings,
    ) -> Run {
        let corrections = objective
            .fits_observation_corrections()
            .then(|| zero_corrections(&initial));
        let layout = ParameterLayout::new(problem, objective, settings, &initial);
        Run {
            corrections,
            adam: Adam::new(layout.len, settings.adam),
            grad: PoseGradient::zeros_like(&initial),
            flat: vec![0.0; layout.len],
            step_vec: vec![0.0; layout.len],
            history: LossHistory {
                total: Vec::with_capacity(settings.steps),
                terms: objective
                    .terms
                    .iter()
                    .map(|(t, _)| (t.name(), Vec::with_capacity(settings.steps)))
                    .collect(),
            },
            poses: initial,
            layout,
            done: 0,
            contacts: ContactReuse::every(settings.contact_refresh),
        }
    }

    /// Takes steps until `until` (at most `settings.steps`), weights and learning rate as in a
    /// run of `settings.steps` steps; stops early when cancelled.
    fn advance(
        &mut self,
        problem: &Problem,
        objective: &Objective,
        settings: &SolverSettings,
        until: usize,
        cancel: &AtomicBool,
        on_step: &(dyn Fn(usize, f64) + Sync),
    ) {
        for step in self.done..until.min(settings.steps) {
            if cancel.load(Ordering::Relaxed) {
                break;
            }
            let coarse;
            let switches = if settings.coarse.applies(step, settings.steps) {
                coarse = settings.coarse.tighten(&objective.settings);
                &coarse
            } else {
                &objective.settings
            };
            let eval = objective.evaluate_reusing(
                switches,
                problem,
                &self.poses,
                self.corrections.as_deref(),
                step,
                settings.steps,
                &mut self.grad,
                &mut self.contacts,
            );
            self.history.total.push(eval.total);
            for ((_, values), (_, v, _)) in self.history.terms.iter_mut().zip(&eval.terms) {
                values.push(*v);
            }
            on_step(step, eval.total);
            self.flat.fill(0.0);
            for (o, frames) in self.poses.iter().enumerate() {
                for t in 0..frames.len() {
                    let (r, tr) = self.layout.slots(o, t);
                    for k in 0..3 {
                        self.flat[r + k] += self.grad.rotation[o][t][k];
                        self.flat[tr + k] += self.grad.translation[o][t][k];
                    }
                    let c = &self.grad.observation[o][t];
                    if let Some(slot) = self.layout.scale_slot(o, t) {
                        self.flat[slot] += c.log_scale;
                    }
                    if let Some(slot) = self.layout.offset_slot(o, t) {
                        for k in 0..3 {
                            self.flat[slot + k] += c.offset[k];
                        }
                    }
                }
            }
            if (step as f64) < settings.corrections_from * settings.steps as f64 {
                // A zero gradient leaves Adam's moments, and so the corrections, at zero.
                self.layout.clear_corrections(&mut self.flat);
            }
            self.adam.set_learning_rate(
                settings.adam.learning_rate * settings.schedule.factor(step, settings.steps),
            );
            self.adam.step(&self.flat, &mut self.step_vec);
            for (o, pose_list) in self.poses.iter_mut().enumerate() {
                for (t, pose) in pose_list.iter_mut().enumerate() {
                    let (r, tr) = self.layout.slots(o, t);
                    *pose = pose.retract(
                        DVec3::from_slice(&self.step_vec[r..r + 3]),
                        DVec3::from_slice(&self.step_vec[tr..tr + 3]),
                    );
                }
            }
            if let Some(corrections) = self.corrections.as_mut() {
                for (o, frames) in corrections.iter_mut().enumerate() {
                    let depths = &problem.objects[o].index.observed_depth;
                    for (t, c) in frames.iter_mut().enumerate() {
                        if let Some(slot) = self.layout.scale_slot(o, t) {
                            // Adam's step is a learning rate whatever the gradient's size; a
                            // scale's moves the points by the depth times it, so it is taken in
                            // metres at the frame's observed depth, as a translation's is.
                            let depth = depths.get(t).copied().unwrap_or(1.0).max(MIN_SCALE_DEPTH);
                            c.log_scale += self.step_vec[slot] / depth;
                        }
                        if let Some(slot) = self.layout.offset_slot(o, t) {
                            c.offset += DVec3::from_slice(&self.step_vec[slot..slot + 3]);
                            c.offset = c.offset.clamp_length_max(MAX_OBSERVATION_OFFSET);
                        }
                    }
                }
            }
            self.done = step + 1;
        }
    }
}

/// Where each object's rotation and translation steps live in Adam's vector. An object the PAG
/// says does not rotate (or translate) gets one shared rotation (or translation) step for all
/// frames when tying is on, so it moves as one rigid sequence.
struct ParameterLayout {
    /// Per object: offset of its rotation block and whether it is shared; same for translation.
    objects: Vec<(usize, bool, usize, bool)>,
    /// Per object, the offset of its observation scales (one per frame), when they are fitted
    /// ([`SolverSettings::fits_observation_scale`]).
    scales: Vec<Option<usize>>,
    /// Per object, the offset of its observation offsets (three per frame), when they are
    /// fitted ([`SolverSettings::fits_observation_offset`]).
    offsets: Vec<Option<usize>>,
    frames: usize,
    len: usize,
}

impl ParameterLayout {
    fn new(
        problem: &Problem,
        objective: &Objective,
        settings: &SolverSettings,
        poses: &Poses,
    ) -> ParameterLayout {
        let mut len = 0;
        let objects = problem
            .objects
            .iter()
            .zip(poses)
            .map(|(o, p)| {
                let tie = settings.ties_motion(&objective.settings);
                let (tie_r, tie_t) = (tie && !o.is_rotational, tie && !o.is_translational);
                let r = len;
                len += if tie_r { 3 } else { 3 * p.len() };
                let t = len;
                len += if tie_t { 3 } else { 3 * p.len() };
                (r, tie_r, t, tie_t)
            })
            .collect();
        let frames = problem.frame_count;
        let mut block = |fitted: bool, width: usize| {
            fitted.then(|| {
                len += width * frames;
                len - width * frames
            })
        };
        let scales = (0..poses.len())
            .map(|o| block(settings.fits_observation_scale(problem, objective, o), 1))
            .collect();
        let offsets = (0..poses.len())
            .map(|o| block(settings.fits_observation_offset(problem, objective, o), 3))
            .collect();
        ParameterLayout {
            objects,
            scales,
            offsets,
            frames,
            len,
        }
    }

    /// Offset of object `o`'s observation scale in frame `t`, when it is fitted.
    #[inline]
    fn scale_slot(&self, o: usize, t: usize) -> Option<usize> {
        let offset = (*self.scales.get(o)?)?;
        (t < self.frames).then_some(offset + t)
    }

    /// Offset of object `o`'s observation offset in frame `t` (three slots), when it is fitted.
    #[inline]
    fn offset_slot(&self, o: usize, t: usize) -> Option<usize> {
        let offset = (*self.offsets.get(o)?)?;
        (t < self.frames).then_some(offset + 3 * t)
    }

    /// Zeroes the observation corrections' slots of `flat`.
    fn clear_corrections(&self, flat: &mut [f64]) {
        for offset in self.scales.iter().flatten() {
            flat[*offset..*offset + self.frames].fill(0.0);
        }
        for offset in self.offsets.iter().flatten() {
            flat[*offset..*offset + 3 * self.frames].fill(0.0);
        }
    }

    /// Offsets of frame `t`'s rotation and translation steps of object `o`.
    #[inline]
    fn slots(&self, o: usize, t: usize) -> (usize, usize) {
        let (r, tie_r, tr, tie_t) = self.objects[o];
        (
            if tie_r { r } else { r + 3 * t },
            if tie_t { tr } else { tr + 3 * t },
        )
    }
}

/// Objects whose translation is tied (the PAG says they do not move) start from one translation
/// for all frames, the per-axis median of the per-frame starts: a tied step keeps whatever
/// spread the start had.
fn tie_initial_translations(
    problem: &Problem,
    objective: &Objective,
    settings: &SolverSettings,
    poses: &mut Poses,
) {
    if !settings.ties_motion(&objective.settings) {
        return;
    }
    for (o, p) in problem.objects.iter().zip(poses.iter_mut()) {
        if o.is_translational || p.is_empty() {
            continue;
        }
        let mut m = DVec3::ZERO;
        for axis in 0..3 {
            let mut v: Vec<f64> = p.iter().map(|q| q.translation[axis]).collect();
            v.sort_by(f64::total_cmp);
            m[axis] = v[v.len() / 2];
        }
        for q in p.iter_mut() {
            q.translation = m;
        }
    }
}

/// Runs every restart in parallel and returns them in order; the best is
/// [`best_restart`]. `on_step(restart, step, total)` reports progress.
pub fn optimize_restarts(
    problem: &Problem,
    objective: &Objective,
    inits: &InitialRotations,
    settings: &SolverSettings,
    cancel: &AtomicBool,
    on_step: &(dyn Fn(usize, usize, f64) + Sync),
) -> Vec<RestartResult> {
    let starts: Vec<Poses> = inits
        .rotations
        .iter()
        .map(|rotations| initial_poses(problem, rotations))
        .collect();
    optimize_starts(problem, objective, starts, settings, cancel, on_step)
}

/// Runs one restart from each of `starts` (per-frame poses, e.g. the global search's paths) in
/// parallel and returns them in order. Objects whose translation is tied start from the median of
/// their per-frame translations. With [`SolverSettings::screening`] only the most promising
/// restarts of each interaction component run past the screening's steps (successive halving:
/// the full objective, 2D and penetration terms included, ranks the search's hypotheses).
pub fn optimize_starts(
    problem: &Problem,
    objective: &Objective,
    starts: Vec<Poses>,
    settings: &SolverSettings,
    cancel: &AtomicBool,
    on_step: &(dyn Fn(usize, usize, f64) + Sync),
) -> Vec<RestartResult> {
    let mut runs: Vec<Run> = starts
        .into_par_iter()
        .map(|mut initial| {
            tie_initial_translations(problem, objective, settings, &mut initial);
            tie_initial_rotations(problem, objective, settings, &mut initial);
            Run::new(problem, objective, initial, settings)
        })
        .collect();
    let screening = settings.screening;
    let mut going = vec![true; runs.len()];
    if screening.applies(runs.len(), settings.steps) {
        runs.par_iter_mut().enumerate().for_each(|(k, run)| {
            run.advance(
                problem,
                objective,
                settings,
                screening.steps,
                cancel,
                &|s, v| on_step(k, s, v),
            );
        });
        if !cancel.load(Ordering::Relaxed) {
            going = screened(problem, objective, &runs, settings.steps, screening);
        }
    }
    runs.par_iter_mut()
        .enumerate()
        .filter(|(k, _)| going[*k])
        .for_each(|(k, run)| {
            run.advance(
                problem,
                objective,
                settings,
                settings.steps,
                cancel,
                &|s, v| on_step(k, s, v),
            );
        });
    runs.into_par_iter()
        .enumerate()
        .map(|(k, run)| {
            let mut grad = PoseGradient::zeros_like(&run.poses);
            let last = settings.steps.saturating_sub(1);
            let final_evaluation = objective.evaluate_reusing(
                &objective.settings,
                problem,
                &run.poses,
                run.corrections.as_deref(),
                last,
                settings.steps,
                &mut grad,
                &mut ContactReuse::default(),
            );
            RestartResult {
                index: k,
                poses: run.poses,
                final_evaluation,
                history: run.history,
                steps_done: run.done,
                screened_out: !going[k],
                observation_corrections: run.corrections,
            }
        })
        .collect()
}

/// Which runs go on after the screening: per interaction component, the run with the lowest
/// loss on that component alone (final weights) and up to `keep` − 1 more as [`Screening`]
/// says; a run goes on when any component keeps it.
fn screened(
    problem: &Problem,
    objective: &Objective,
    runs: &[Run],
    steps: usize,
    screening: Screening,
) -> Vec<bool> {
    let mut going = vec![false; runs.len()];
    for objects in crate::components::interaction_components(problem) {
        let mut losses: Vec<(usize, f64)> = runs
            .par_iter()
            .enumerate()
            .map(|(k, run)| {
                let (loss, _) = crate::components::restricted_loss(
                    problem,
                    objective,
                    &objects,
                    &run.poses,
                    run.corrections.as_ref(),
                    steps,
                );
                (
                    k,
                    if loss.is_finite() {
                        loss
                    } else {
                        f64::INFINITY
                    },
                )
            })
            .collect();
        losses.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut kept: Vec<usize> = Vec::with_capacity(screening.keep);
        for &(k, loss) in &losses {
            if kept.len() == screening.keep {
                break;
            }
            if let (Some(margin), false) = (screening.margin, kept.is_empty()) {
                let best_loss = losses[0].1;
                let behind = loss > best_loss + margin * best_loss.abs();
                let duplicate = kept
                    .iter()
                    .any(|&j| same_basin(&objects, &runs[j].poses, &runs[k].poses));
                if behind || duplicate {
                    continue;
                }
            }
            kept.push(k);
        }
        for k in kept {
            going[k] = true;
        }
    }
    if !going.contains(&true) {
        going.fill(true);
    }
    going
}

/// Whether two runs' poses of `objects` are within [`DUPLICATE_DEG`] and [`DUPLICATE_M`] of
/// each other in the median frame, for every one of the objects.
fn same_basin(objects: &[usize], a: &Poses, b: &Poses) -> bool {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    objects.iter().all(|&o| {
        let angles = a[o]
            .iter()
            .zip(&b[o])
            .map(|(p, q)| crate::so3::log(p.rotation * q.rotation.transpose()).length())
            .collect();
        let shifts = a[o]
            .iter()
            .zip(&b[o])
            .map(|(p, q)| (p.translation - q.translation).length())
            .collect();
        median(angles) <= DUPLICATE_DEG.to_radians() && median(shifts) <= DUPLICATE_M
    })
}

/// Objects whose rotation is tied start from one rotation for all frames (their first frame's):
/// a tied step keeps whatever spread the start had.
fn tie_initial_rotations(
    problem: &Problem,
    objective: &Objective,
    settings: &SolverSettings,
    poses: &mut Poses,
) {
    if !settings.ties_motion(&objective.settings) {
        return;
    }
    for (o, p) in problem.objects.iter().zip(poses.iter_mut()) {
        if o.is_rotational || p.is_empty() {
            continue;
        }
        let r = p[0].rotation;
        for q in p.iter_mut() {
            q.rotation = r;
        }
    }
}

/// Index of the restart with the lowest final loss (NaN and screened-out restarts never win).
pub fn best_restart(results: &[RestartResult]) -> Option<usize> {
    results
        .iter()
        .filter(|r| r.final_evaluation.total.is_finite() && !r.screened_out)
        .min_by(|a, b| {
            a.final_evaluation
                .total
                .total_cmp(&b.final_evaluation.total)
        })
        .map(|r| r.index)
}

#[cfg(test)]
mod settings_tests {
    use super::*;
    use crate::settings::ObjectiveSettings;

    #[test]
    fn settings_validate_and_name_the_bad_one() {
        assert!(SolverSettings::default().validate().is_ok());
        assert!(SolverSettings::reference().validate().is_ok());
        assert!(ObjectiveSettings::default().validate().is_ok());
        assert!(ObjectiveSettings::reference().validate().is_ok());
        let mut s = SolverSettings::default();
        s.adam.learning_rate = f64::NAN;
        let e = s.validate().expect_err("NaN learning rate");
        assert_eq!(e.setting, "learning_rate");
        s = SolverSettings {
            steps: 0,
            ..SolverSettings::default()
        };
        assert_eq!(s.validate().expect_err("no steps").setting, "steps");
        for bad in [1.0, -0.1, f64::NAN] {
            s = SolverSettings {
                corrections_from: bad,
                ..SolverSettings::default()
            };
            let e = s.validate().expect_err("corrections from outside [0, 1)");
            assert_eq!(e.setting, "corrections_from");
        }
        let o = ObjectiveSettings {
            contact_fraction: 1.5,
            ..ObjectiveSettings::default()
        };
        let e = o.validate().expect_err("fraction above 1");
        assert_eq!(e.setting, "contact_fraction");
        assert!(e.to_string().contains("(0, 1]"), "{e}");
        for bad in [-0.01, 0.6, f64::NAN, f64::INFINITY] {
            let o = ObjectiveSettings {
                contact_penetration: bad,
                ..ObjectiveSettings::default()
            };
            let e = o
                .validate()
                .expect_err("a penetration allowance outside [0, 0.5] m");
            assert_eq!(e.setting, "contact_penetration");
        }
    }

    /// A result written before the contact penetration allowance has no `contact_penetration`:
    /// its settings parse with every vertex pushing, as then.
    #[test]
    fn settings_written_before_the_penetration_allowance_parse_with_none() {
        let mut v = serde_json::to_value(ObjectiveSettings::default()).expect("serialisable");
        assert_eq!(v["contact_penetration"], 0.03);
        v.as_object_mut()
            .expect("an object")
            .remove("contact_penetration");
        let back: ObjectiveSettings = serde_json::from_value(v).expect("parses");
        assert_eq!(back.contact_penetration, 0.0);
    }

    /// A result written before the observation offsets has no `observation_offset`: its
    /// settings still parse, with the offsets off.
    #[test]
    fn settings_written_before_the_observation_offsets_parse_with_them_off() {
        let mut v = serde_json::to_value(ObjectiveSettings::default()).expect("serialisable");
        assert_eq!(v["observation_offset"], true);
        v.as_object_mut()
            .expect("an object")
            .remove("observation_offset");
        let back: ObjectiveSettings = serde_json::from_value(v).expect("parses");
        assert!(!back.observation_offset);
    }

    #[test]
    fn settings_serialise_with_names_a_reader_can_parse_back() {
        let s = ObjectiveSettings::default();
        let v = serde_json::to_value(s).expect("serialisable");
        assert_eq!(v["distance"], "grid");
        assert_eq!(v["fit_kernel"]["pointwise_geman_mc_clure"]["rho"], 0.05);
        let back: ObjectiveSettings = serde_json::from_value(v).expect("round trip");
        assert_eq!(back, s);
        let solver = SolverSettings::default();
        let back: SolverSettings =
            serde_json::from_value(serde_json::to_value(solver).expect("serialisable"))
                .expect("round trip");
        assert_eq!(back, solver);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::IndexSettings;
    use crate::settings::ObjectiveSettings;
    use crate::so3::angle_between;
    use crate::terms::testing::random_problem;

    #[test]
    fn upright_turns_up_to_up_and_forward_to_forward() {
        let world = UprightFrame::OPENCV_WORLD;
        for (up, forward) in [
            (DVec3::Y, DVec3::Z),
            (DVec3::Z, -DVec3::Y),
            (-DVec3::Y, DVec3::Z),
            (DVec3::X, DVec3::Z),
            (DVec3::new(1.0, 2.0, 3.0), DVec3::new(-1.0, 0.5, 0.0)),
        ] {
            let r = upright(UprightFrame { up, forward }, world);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((r * up.normalize() - world.up).length() < 1e-12);
            let f = (forward - up.normalize() * forward.dot(up.normalize())).normalize();
            assert!((r * f - world.forward).length() < 1e-12);
        }
        // An object already upright and facing the camera is not turned; yaw about OpenCV up
        // (−y) by θ is then Ry(−θ), the reference's candidate.
        let facing = UprightFrame {
            up: -DVec3::Y,
            forward: -DVec3::Z,
        };
        let r = InitialRotations::from_yaws(&[vec![0.0]], &[facing], world).rotations[0][0];
        assert!(r.abs_diff_eq(DMat3::IDENTITY, 1e-12));
        let r = InitialRotations::from_yaws(&[vec![30.0]], &[facing], world).rotations[0][0];
        assert!(r.abs_diff_eq(DMat3::from_rotation_y((-30f64).to_radians()), 1e-12));
        // A y-up glTF object (front +z) at yaw 90° faces image right (+x): right-handed about up.
        let gltf = UprightFrame {
            up: DVec3::Y,
            forward: DVec3::Z,
        };
        let r = InitialRotations::from_yaws(&[vec![90.0]], &[gltf], world).rotations[0][0];
        assert!((r * DVec3::Z - DVec3::X).length() < 1e-12);
        assert!((r * DVec3::Y - world.up).length() < 1e-12);
    }

    /// The drift of [`drifted_held_box`]'s point map per frame: its points are scaled about the
    /// camera by 1 + this.
    const DRIFT: [f64; 6] = [0.02, -0.015, 0.01, -0.02, 0.015, 0.0];

    /// One restart of `settings` from the poses `start` of the single object.
    fn fit_from(
        problem: &Problem,
        start: &[Pose],
        objective: &Objective,
        settings: &SolverSettings,
    ) -> RestartResult {
        let cancel = AtomicBool::new(false);
        optimize_starts(
            problem,
            objective,
            vec![vec![start.to_vec()]],
            settings,
            &cancel,
            &|_, _, _| {},
        )
        .remove(0)
    }

    /// The 400 steps, one restart, that the drifted boxes' fits take (the observation
    /// corrections in the second half, as by default).
    fn drifted_box_settings() -> SolverSettings {
        SolverSettings {
            steps: 400,
            screening: Screening::NONE,
            ..Default::default()
        }
    }

    /// The worst frame's distance of a fit's translations from the truth, as `measure` takes it.
    fn worst_translation_error(
        r: &RestartResult,
        truth: &[Pose],
        measure: impl Fn(DVec3) -> f64,
    ) -> f64 {
        r.poses[0]
            .iter()
            .zip(truth)
            .map(|(p, q)| measure(p.translation - q.translation))
            .fold(0.0, f64::max)
    }

    /// A box held by a hand 6 m from the camera, whose observed points each frame are scaled
    /// about the camera by [`DRIFT`] (up to ±2 %, 12 cm along the line of sight), the hand's
    /// contact continuous; and the true poses.
    fn drifted_held_box() -> (Problem, Vec<Pose>) {
        drifted_box(false, DRIFT, [DVec3::ZERO; 6])
    }

    /// Lateral shifts of the point map (camera frame, metres), up to 1 cm: what an alignment to
    /// the people leaves, and what the masks see.
    const SHIFT: [DVec3; 6] = [
        DVec3::new(0.01, 0.0, 0.0),
        DVec3::new(-0.006, 0.008, 0.0),
        DVec3::new(0.0, -0.01, 0.0),
        DVec3::new(0.008, 0.006, 0.0),
        DVec3::new(-0.01, -0.004, 0.0),
        DVec3::new(0.0, 0.0, 0.0),
    ];

    /// A box 6 m from the camera whose observed points each frame are scaled about the camera by
    /// `1 + scales[t]` and then shifted by `shifts[t]`: held by a hand (a continuous contact), or
    /// with `still` standing at one pose for the whole clip (the PAG says it neither moves nor
    /// turns) with no contact at all; and the true poses.
    fn drifted_box(still: bool, scales: [f64; 6], shifts: [DVec3; 6]) -> (Problem, Vec<Pose>) {
        use crate::problem::{ContactEdge, ContactOther, HumanTrack, ObjectFrame, ObjectModel};
        use geom::{DistanceGrid, MeshSdf, PinholeCamera};
        use glam::{DVec2, Vec3};
        let half = DVec3::new(0.2, 0.15, 0.1);
        let mesh = geom::shapes::box_mesh(Vec3::ZERO, half.as_vec3(), 4);
        let (grid, _) = DistanceGrid::signed_from_mesh(
            &MeshSdf::new(&mesh),
            DVec3::splat(-0.35),
            DVec3::splat(0.35),
            [32, 32, 32],
        )
        .expect("grid");
        // Model points on every face; part 1 is the top face (the handle).
        let mut model = Vec::new();
        let n = 12;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                for i in 0..=n {
                    for j in 0..=n {
                        let (a, b) = (
                            i as f64 / n as f64 * 2.0 - 1.0,
                            j as f64 / n as f64 * 2.0 - 1.0,
                        );
                        let mut p = DVec3::ZERO;
                        p[axis] = sign;
                        p[(axis + 1) % 3] = a;
                        p[(axis + 2) % 3] = b;
                        model.push(p * half);
                    }
                }
            }
        }
        let labels: Vec<i32> = model.iter().map(|p| i32::from(p.y < -0.149)).collect();
        let camera = PinholeCamera {
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
        };
        let truth: Vec<Pose> = (0..scales.len())
            .map(|t| if still { 0 } else { t })
            .map(|t| Pose {
                rotation: exp(DVec3::new(0.1, 0.5 + 0.05 * t as f64, 0.0)),
                translation: DVec3::new(-0.3 + 0.1 * t as f64, 0.2, 6.0),
            })
            .collect();
        let mut frames = Vec::new();
        let mut hand = Vec::new();
        for ((pose, d), shift) in truth.iter().zip(scales).zip(shifts) {
            // The faces towards the camera, their points scaled about it by 1 + d, then shifted.
            let seen: Vec<(DVec3, i32)> = model
                .iter()
                .zip(&labels)
                .filter(|(p, _)| {
                    let normal = pose.rotation * (**p / half).round().normalize_or_zero();
                    normal.dot(-pose.apply(**p)) > 0.0
                })
                .map(|(p, &l)| (pose.apply(*p), l))
                .collect();
            let points: Vec<DVec3> = seen.iter().map(|(y, _)| *y * (1.0 + d) + shift).collect();
            let parts: Vec<i32> = seen.iter().map(|(_, l)| *l).collect();
            let pixels: Vec<DVec2> = seen
                .iter()
                .map(|(y, _)| camera.project(*y).expect("in front").round())
                .collect();
            frames.push(ObjectFrame::from_labelled(
                2, &points, &parts, &pixels, &parts,
            ));
            // The hand: a patch of vertices 5 mm above the top face's centre.
            for i in 0..16 {
                let (a, b) = ((i % 4) as f64 * 0.02 - 0.03, (i / 4) as f64 * 0.02 - 0.03);
                hand.push(pose.apply(DVec3::new(a, -half.y - 0.005, b)));
            }
        }
        let object = ObjectModel::new(
            "box".into(),
            vec!["body".into(), "handle".into()],
            model.clone(),
            labels,
            grid,
            !still,
            !still,
            frames,
            IndexSettings::default(),
        )
        .expect("object");
        let person = HumanTrack::new(
            "person 1".into(),
            hand,
            16,
            vec![pag::BodyPart::RightHand.code(); 16],
        )
        .expect("person");
        let problem = Problem {
            frame_count: scales.len(),
            cameras: vec![camera; scales.len()],
            alignment: vec![crate::problem::Similarity::IDENTITY; scales.len()],
            objects: vec![object],
            humans: vec![person],
            edges: match still {
                true => Vec::new(),
                false => vec![ContactEdge {
                    object: 0,
                    part: 1,
                    other: ContactOther::Body {
                        human: 0,
                        part: pag::BodyPart::RightHand,
                    },
                    is_continuous: true,
                    is_rel_static: true,
                }],
            },
            image_size: None,
            silhouettes: Default::default(),
        };
        problem.validate().expect("valid");
        (problem, truth)
    }

    /// The observation corrections one default-objective restart from `start` ends with.
    fn corrections_after(
        problem: &Problem,
        start: &[Pose],
        settings: &SolverSettings,
    ) -> ObservationCorrections {
        let objective = Objective::standard(ObjectiveSettings::default());
        fit_from(problem, start, &objective, settings)
            .observation_corrections
            .expect("fitted")
    }

    /// The corrections stay exactly at zero for their share of the steps (the poses settle on
    /// the points as observed) and are fitted in the steps after it.
    #[test]
    fn observation_corrections_wait_for_their_share_of_the_steps() {
        let (problem, truth) = drifted_held_box();
        let run = |steps: usize, corrections_from: f64| {
            let settings = SolverSettings {
                steps,
                screening: Screening::NONE,
                corrections_from,
                ..Default::default()
            };
            corrections_after(&problem, &truth, &settings)
        };
        let moved = |c: &ObservationCorrections| {
            c[0].iter()
                .filter(|c| c.log_scale != 0.0 || c.offset != DVec3::ZERO)
                .count()
        };
        // Steps 0–3 of 4 all come before 0.99 of them; steps 2 and 3 of 4 after half.
        assert_eq!(moved(&run(4, 0.99)), 0);
        let fitted = moved(&run(4, 0.5));
        assert!(fitted > 0, "no correction moved after the share");
        assert_eq!(
            fitted,
            moved(&run(4, 0.0)),
            "the same frames move either way"
        );
    }

    /// Adam's first step is the learning rate whatever the gradient's size; an observation
    /// scale's is taken in metres at the frame's observed depth, so it changes σ by the rate
    /// over that depth (6 m here: 1/600 instead of 1/100), and the points move as far as a
    /// translation's step moves them.
    #[test]
    fn an_observation_scale_steps_in_metres_at_the_observed_depth() {
        let (problem, truth) = drifted_held_box();
        let settings = SolverSettings {
            steps: 1,
            screening: Screening::NONE,
            corrections_from: 0.0,
            ..Default::default()
        };
        let corrections = corrections_after(&problem, &truth, &settings);
        let rate = settings.adam.learning_rate;
        let scales = corrections[0].iter().map(|c| c.log_scale);
        for (t, (sigma, d)) in scales.zip(DRIFT).enumerate() {
            let depth = problem.objects[0].index.observed_depth[t];
            assert!((5.7..6.3).contains(&depth), "frame {t}: depth {depth}");
            if d != 0.0 {
                // a drifted frame has a gradient: a full step, undoing the drift
                assert!(
                    (sigma.abs() * depth - rate).abs() < 1e-6 && sigma * d < 0.0,
                    "frame {t}: σ {sigma} at {depth} m for a drift {d}"
                );
            } else {
                assert!(sigma.abs() * depth <= rate + 1e-9, "frame {t}: σ {sigma}");
            }
        }
    }

    /// A box held by a hand 6 m from the camera, whose observed points each frame are scaled
    /// about the camera by up to ±2 % (12 cm along the line of sight): with the observation
    /// scales fitted, the hand's contact pins the box and the scales take the drift; with the
    /// points at their observed scale, the 3D fit drags the box along the drift.
    #[test]
    fn fitted_observation_scales_take_a_point_map_drift_that_a_contact_contradicts() {
        let (problem, truth) = drifted_held_box();
        let drift = DRIFT;
        assert!(problem.has_continuous_body_contact(0));
        let settings = drifted_box_settings();
        let fit = |objective: &Objective| fit_from(&problem, &truth, objective, &settings);
        let error = |r: &RestartResult| worst_translation_error(r, &truth, |d| d.length());
        let scaled = Objective::standard(ObjectiveSettings::default());
        assert!(scaled.fits_observation_scales());
        let mut fixed = Objective::standard(ObjectiveSettings::default());
        assert!(fixed.remove("observation_scale") && fixed.remove("observation_offset"));
        assert!(!fixed.fits_observation_corrections());
        let (with, without) = (fit(&scaled), fit(&fixed));
        assert!(without.observation_corrections.is_none());
        let corrections = with.observation_corrections.as_ref().expect("fitted");
        for (sigma, d) in corrections[0].iter().map(|c| c.log_scale).zip(drift) {
            let undone = sigma.exp() * (1.0 + d);
            assert!(
                (undone - 1.0).abs() < 4e-3,
                "scale {} for a drift {d}",
                sigma.exp()
            );
        }
        let (e_with, e_without) = (error(&with), error(&without));
        assert!(
            e_with < 0.02 && e_with < 0.3 * e_without,
            "{e_with} vs {e_without}"
        );
    }

    /// A held box whose point map is shifted sideways by up to 1 cm from frame to frame: with the
    /// observation offsets fitted, the masks and the hand keep the box where it is and the offsets
    /// take the shift (within 3 mm); with the points as observed, the 3D fit drags the box along
    /// (measured: 1.2 mm sideways at worst against 7.1 mm).
    #[test]
    fn fitted_observation_offsets_take_a_point_map_shift_that_masks_and_contact_contradict() {
        let (problem, truth) = drifted_box(false, [0.0; 6], SHIFT);
        let settings = drifted_box_settings();
        let fit = |objective: &Objective| fit_from(&problem, &truth, objective, &settings);
        // Sideways: in the image plane, where the masks measure.
        let error =
            |r: &RestartResult| worst_translation_error(r, &truth, |d| d.truncate().length());
        let shifted = Objective::standard(ObjectiveSettings::default());
        assert!(shifted.fits_observation_offsets());
        let mut fixed = Objective::standard(ObjectiveSettings::default());
        assert!(fixed.remove("observation_offset"));
        assert!(!fixed.fits_observation_offsets() && fixed.fits_observation_scales());
        let (with, without) = (fit(&shifted), fit(&fixed));
        let corrections = with.observation_corrections.as_ref().expect("fitted");
        for (t, (c, shift)) in corrections[0].iter().zip(SHIFT).enumerate() {
            let left = (c.offset + shift).truncate().length();
            assert!(
                left < 3e-3,
                "frame {t}: offset {} for a shift {shift}",
                c.offset
            );
        }
        assert!(
            without.observation_corrections.as_ref().expect("scales")[0]
                .iter()
                .all(|c| c.offset == DVec3::ZERO)
        );
        let (e_with, e_without) = (error(&with), error(&without));
        assert!(
            e_with < 0.25 * e_without && e_without > 2e-3,
            "sideways {e_with} with offsets vs {e_without} without"
        );
    }

    /// A box that stands still for the whole clip cannot explain a frame's depth shift: its
    /// per-frame scales are fitted too, and take out the drift from frame to frame (their mean,
    /// which only the prior decides, stays near the observed scale). With them the box's one
    /// pose fits every frame's points: its 3D fit is under a fifth of the fixed scales' (0.11
    /// measured).
    #[test]
    fn a_still_object_fits_its_scales_against_each_other() {
        let (problem, truth) = drifted_box(true, DRIFT, [DVec3::ZERO; 6]);
        assert!(!problem.has_continuous_body_contact(0));
        let settings = drifted_box_settings();
        let objective = Objective::standard(ObjectiveSettings::default());
        assert!(settings.fits_observation_scale(&problem, &objective, 0));
        let untied = SolverSettings {
            tie_static_motion: false,
            ..settings
        };
        assert!(!untied.fits_observation_scale(&problem, &objective, 0));
        let fit = |objective: &Objective| fit_from(&problem, &truth, objective, &settings);
        let mut fixed = Objective::standard(ObjectiveSettings::default());
        assert!(fixed.remove("observation_scale"));
        let (with, without) = (fit(&objective), fit(&fixed));
        let corrections = with.observation_corrections.as_ref().expect("fitted");
        // Its offsets are not fitted: only the point map measures where it stands.
        assert!(!settings.fits_observation_offset(&problem, &objective, 0));
        assert!(corrections[0].iter().all(|c| c.offset == DVec3::ZERO));
        // σ_t + ln(1 + d_t) is the scale left after undoing the drift: the same in every frame.
        let left: Vec<f64> = corrections[0]
            .iter()
            .map(|c| c.log_scale)
            .zip(DRIFT)
            .map(|(sigma, d)| sigma + (1.0 + d).ln())
            .collect();
        let mean = left.iter().sum::<f64>() / left.len() as f64;
        for (t, l) in left.iter().enumerate() {
            assert!((l - mean).abs() < 2e-3, "frame {t}: {l} against {mean}");
        }
        assert!(mean.abs() < 5e-3, "{mean}");
        let fit3d = |r: &RestartResult| {
            r.final_evaluation
                .terms
                .iter()
                .find(|(name, _, _)| *name == "object_cd3d")
                .map(|(_, value, _)| *value)
                .expect("term")
        };
        assert!(
            fit3d(&with) < 0.2 * fit3d(&without),
            "{} vs {}",
            fit3d(&with),
            fit3d(&without)
        );
        assert!(with.poses[0].windows(2).all(|w| w[0] == w[1]), "one pose");
    }

    #[test]
    fn reusing_pose_independent_contact_groups_changes_nothing() {
        // Named sides do not depend on the poses: any refresh gives the same bits.
        let (problem, truth) = random_problem(4, 2, 5, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let inits = InitialRotations {
            rotations: vec![vec![truth[0][0].rotation, truth[1][0].rotation]],
        };
        let cancel = AtomicBool::new(false);
        let run = |contact_refresh: usize| {
            let settings = SolverSettings {
                steps: 30,
                contact_refresh,
                ..Default::default()
            };
            optimize_restarts(
                &problem,
                &objective,
                &inits,
                &settings,
                &cancel,
                &|_, _, _| {},
            )
            .remove(0)
        };
        let (every, reused) = (run(1), run(7));
        assert_eq!(every.history.total, reused.history.total);
        assert_eq!(every.poses, reused.poses);
    }

    #[test]
    fn adam_reduces_the_loss_and_restarts_pick_the_lowest() {
        let (problem, truth) = random_problem(3, 1, 6, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let inits = InitialRotations {
            rotations: vec![
                vec![truth[0][0].rotation],
                vec![exp(DVec3::new(0.0, 3.0, 0.0)) * truth[0][0].rotation],
            ],
        };
        let cancel = AtomicBool::new(false);
        let results = optimize_restarts(
            &problem,
            &objective,
            &inits,
            // The random scene's object turns although its flag says it does not: no tying.
            &SolverSettings {
                steps: 150,
                tie_static_motion: false,
                ..Default::default()
            },
            &cancel,
            &|_, _, _| {},
        );
        for r in &results {
            assert!(
                r.history.total.last().unwrap() < &r.history.total[0],
                "restart {} did not descend",
                r.index
            );
            assert_eq!(r.steps_done, 150);
        }
        let best = best_restart(&results).unwrap();
        let min = results
            .iter()
            .map(|r| r.final_evaluation.total)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(results[best].final_evaluation.total, min);
        // Started near the truth, the first restart stays near it.
        let err = angle_between(results[0].poses[0][2].rotation, truth[0][2].rotation);
        assert!(err < 0.5, "{err}");
    }

    #[test]
    fn screening_runs_the_best_restart_of_each_component_to_the_end_unchanged() {
        let (mut problem, truth) = random_problem(3, 2, 6, IndexSettings::default());
        problem
            .edges
            .retain(|e| !matches!(e.other, crate::problem::ContactOther::ObjectPart { .. }));
        let objective = Objective::standard(ObjectiveSettings::default());
        let turned = |o: usize| -> Vec<Pose> {
            truth[o]
                .iter()
                .map(|p| Pose {
                    rotation: exp(DVec3::new(0.0, 3.0, 0.0)) * p.rotation,
                    ..*p
                })
                .collect()
        };
        // Right for both objects; right for one only (each way); right for neither.
        let starts = vec![
            truth.clone(),
            vec![truth[0].clone(), turned(1)],
            vec![turned(0), truth[1].clone()],
            vec![turned(0), turned(1)],
        ];
        let settings = SolverSettings {
            steps: 120,
            tie_static_motion: false,
            screening: Screening {
                steps: 30,
                keep: 1,
                margin: None,
            },
            ..Default::default()
        };
        let cancel = AtomicBool::new(false);
        let screened = optimize_starts(
            &problem,
            &objective,
            starts.clone(),
            &settings,
            &cancel,
            &|_, _, _| {},
        );
        let steps: Vec<usize> = screened.iter().map(|r| r.steps_done).collect();
        assert_eq!(steps, vec![120, 30, 30, 30]);
        let out: Vec<bool> = screened.iter().map(|r| r.screened_out).collect();
        assert_eq!(out, vec![false, true, true, true]);
        assert_eq!(best_restart(&screened), Some(0));
        // The kept restart is exactly what it would have been without a pause.
        let full = optimize_starts(
            &problem,
            &objective,
            starts,
            &SolverSettings {
                screening: Screening::NONE,
                ..settings
            },
            &cancel,
            &|_, _, _| {},
        );
        assert!(full.iter().all(|r| r.steps_done == 120 && !r.screened_out));
        assert_eq!(full[0].poses, screened[0].poses);
        assert_eq!(full[0].history.total, screened[0].history.total);
        // Per component the screened-out restarts are never chosen.
        let crate::components::Combination { choices, .. } =
            crate::components::choose_per_component(&problem, &objective, &screened, 120).unwrap();
        assert!(choices.iter().all(|c| c.restart == 0), "{choices:?}");
    }

    #[test]
    fn screening_keeps_neither_a_duplicate_of_the_best_nor_a_restart_far_behind_it() {
        let (problem, truth) = random_problem(3, 1, 6, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let settings = SolverSettings {
            steps: 120,
            tie_static_motion: false,
            ..Default::default()
        };
        let turned: Vec<Pose> = truth[0]
            .iter()
            .map(|p| Pose {
                rotation: exp(DVec3::new(0.0, 3.0, 0.0)) * p.rotation,
                ..*p
            })
            .collect();
        // A hair off the truth in every frame: the truth's basin.
        let nudged: Vec<Pose> = truth[0]
            .iter()
            .map(|p| Pose {
                translation: p.translation + DVec3::new(0.005, 0.0, 0.0),
                ..*p
            })
            .collect();
        let runs: Vec<Run> = [truth.clone(), vec![nudged], vec![turned]]
            .into_iter()
            .map(|p| Run::new(&problem, &objective, p, &settings))
            .collect();
        let keep = |margin: Option<f64>| {
            let screening = Screening {
                steps: 30,
                keep: 2,
                margin,
            };
            screened(&problem, &objective, &runs, 120, screening)
        };
        // Without a margin the best two, duplicate or not.
        assert_eq!(keep(None), vec![true, true, false]);
        // With one the duplicate (whichever of the two is behind) gives way to the next restart
        // within the margin.
        let k = keep(Some(1e9));
        assert!(k[0] != k[1] && k[2], "{k:?}");
        // The turned restart is far behind: only the best goes on.
        let k = keep(Some(0.03));
        assert!(k[0] != k[1] && !k[2], "{k:?}");
        assert!(same_basin(&[0], &runs[0].poses, &runs[1].poses));
        assert!(!same_basin(&[0], &runs[0].poses, &runs[2].poses));
    }

    #[test]
    fn coarse_steps_fit_the_coarse_budgets_and_the_rest_the_objective_s() {
        let full = ObjectiveSettings {
            max_2d_pixels: 500,
            max_3d_points: 0,
            ..ObjectiveSettings::default()
        };
        let coarse = CoarseBudgets {
            fraction: 0.8,
            max_2d_pixels: 100,
            max_3d_points: 200,
            max_2d_model_points: 400,
        };
        let c = coarse.tighten(&full);
        let budgets =
            |c: &ObjectiveSettings| (c.max_2d_pixels, c.max_3d_points, c.max_2d_model_points);
        assert_eq!(budgets(&c), (100, 200, 400));
        // Never finer than the objective's own budgets.
        let tight = ObjectiveSettings {
            max_2d_pixels: 50,
            max_3d_points: 20,
            max_2d_model_points: 300,
            ..full
        };
        assert_eq!(budgets(&coarse.tighten(&tight)), (50, 20, 300));
        assert!(coarse.applies(479, 600) && !coarse.applies(480, 600));
        assert!(!CoarseBudgets::NONE.applies(0, 600));

        // A run's first steps evaluate the coarse objective, its last the full one.
        let (problem, truth) = random_problem(3, 1, 6, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let tiny = CoarseBudgets {
            fraction: 0.5,
            max_2d_pixels: 2,
            max_3d_points: 2,
            max_2d_model_points: 5,
        };
        let settings = SolverSettings {
            steps: 4,
            tie_static_motion: false,
            screening: Screening::NONE,
            coarse: tiny,
            ..Default::default()
        };
        let advance = |run: &mut Run, until: usize| {
            let cancel = AtomicBool::new(false);
            run.advance(&problem, &objective, &settings, until, &cancel, &|_, _| {});
        };
        let mut run = Run::new(&problem, &objective, truth.clone(), &settings);
        advance(&mut run, 4);
        let mut g = PoseGradient::zeros_like(&truth);
        let coarse_settings = tiny.tighten(&objective.settings);
        let at_coarse = objective.evaluate_with(&coarse_settings, &problem, &truth, 0, 4, &mut g);
        let at_full = objective.evaluate(&problem, &truth, 0, 4, &mut g);
        assert_eq!(run.history.total[0], at_coarse.total);
        assert_ne!(at_coarse.total, at_full.total);
        // Step 2 of 4 is past the coarse half: the full objective.
        let mut later = Run::new(&problem, &objective, truth.clone(), &settings);
        advance(&mut later, 2);
        let at_step2 = objective.evaluate_reusing(
            &objective.settings,
            &problem,
            &later.poses,
            later.corrections.as_deref(),
            2,
            4,
            &mut g,
            &mut ContactReuse::default(),
        );
        advance(&mut later, 3);
        assert_eq!(later.history.total[2], at_step2.total);
    }

    #[test]
    fn tied_objects_keep_one_rotation_for_all_frames() {
        let (problem, truth) = random_problem(6, 1, 5, IndexSettings::default());
        assert!(!problem.objects[0].is_rotational && problem.objects[0].is_translational);
        let objective = Objective::standard(ObjectiveSettings::default());
        let start: Poses = vec![
            truth[0]
                .iter()
                .map(|p| Pose {
                    rotation: truth[0][0].rotation,
                    ..*p
                })
                .collect(),
        ];
        let cancel = AtomicBool::new(false);
        let (poses, _, _) = optimize(
            &problem,
            &objective,
            start,
            &SolverSettings {
                steps: 40,
                ..Default::default()
            },
            &cancel,
            &|_, _| {},
        );
        for p in &poses[0] {
            assert!(p.rotation.abs_diff_eq(poses[0][0].rotation, 1e-12));
        }
        assert!(
            poses[0][0].translation != poses[0][1].translation,
            "translations stay per frame"
        );
    }

    #[test]
    fn cancelling_stops_early_and_keeps_the_poses() {
        let (problem, truth) = random_problem(4, 1, 4, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let cancel = AtomicBool::new(false);
        let stop_at = 7;
        let (poses, history, done) = optimize(
            &problem,
            &objective,
            truth.clone(),
            &SolverSettings::default(),
            &cancel,
            &|s, _| {
                if s + 1 == stop_at {
                    cancel.store(true, Ordering::Relaxed);
                }
            },
        );
        assert_eq!(done, stop_at);
        assert_eq!(history.total.len(), stop_at);
        assert_eq!(poses.len(), 1);
    }

    #[test]
    fn the_same_inputs_give_the_same_result() {
        let (problem, truth) = random_problem(5, 2, 4, IndexSettings::default());
        let objective = Objective::standard(ObjectiveSettings::default());
        let cancel = AtomicBool::new(false);
        let s = SolverSettings {
            steps: 30,
            ..Default::default()
        };
        let a = optimize(&problem, &objective, truth.clone(), &s, &cancel, &|_, _| {});
        let b = optimize(&problem, &objective, truth, &s, &cancel, &|_, _| {});
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
    }
}
