//! Global pose search: where the gradient refinement starts, per object and frame.
//!
//! Adam only finds the basin it starts in, and the fitting kernel barely pulls points that are
//! 20 cm away, so a frame that starts more than about 45° off stays there. This module searches
//! each frame's rotation over all of SO(3) before any gradient step:
//!
//! 1. **Score** a uniform rotation set ([`uniform_rotations`], a super-Fibonacci spiral) in every
//!    observed frame: the translation follows from the observed points by a few robust
//!    point-to-point steps, and the score is the objective's own 3D fit (object and parts, its
//!    kernel and weights) plus the planned contacts (how close the PAG's object part can be to
//!    its body part in that frame, with the objective's reduction).
//! 2. **Keep** the best few per frame that are at least `separation_deg` apart and polish each
//!    by a local descent on the same score.
//! 3. **Choose** one hypothesis per frame by dynamic programming over the clip (Viterbi), paying
//!    for rotation change (squared geodesic angle) and translation change between frames. An
//!    object whose PAG motion flags say it does not rotate gets one rotation for all frames,
//!    scored on all of them together.
//!
//! The result is a few paths per object (the best, then the best that keeps away from it in
//! every frame), each a full per-frame pose sequence. `docs/search.md` gives the figures.

use crate::problem::{ContactOther, Problem};
use crate::settings::{ContactSide, ObjectiveSettings};
use crate::so3::{Pose, angle_between, exp};
use crate::state::Poses;
use crate::terms::{BodyReduction, body_reduction, contact_tolerance, squared_distance, tolerated};
use glam::{DMat3, DQuat, DVec3};
use pag::{BodyPart, Side};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Translation steps of the fine scores (the coarse pass takes 3).
const FINE_STEPS: usize = 10;
/// Translation steps per trial rotation of the local polish.
const POLISH_STEPS: usize = 5;

/// How widely and finely to search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SearchSettings {
    /// Rotations scored per frame (a uniform set over SO(3); 2,048 are about 15° apart).
    pub rotations: usize,
    /// Observed points per frame used to score every rotation (taken evenly).
    pub coarse_points: usize,
    /// Rotations per frame re-scored with more points after the coarse pass.
    pub rescored: usize,
    /// Observed points per frame (object, and again per part) of the finer scores.
    pub fine_points: usize,
    /// Body vertices per contact edge and frame (taken evenly).
    pub contact_points: usize,
    /// Hypotheses kept per frame.
    pub keep: usize,
    /// Kept hypotheses of a frame are at least this far apart, degrees.
    pub separation_deg: f64,
    /// Cost per frame of a rotation change of one radian (squared), in the score's units.
    pub rotation_change_weight: f64,
    /// Cost per frame of a translation change of one metre (squared).
    pub translation_change_weight: f64,
    /// Paths returned per object.
    pub paths: usize,
    /// Whether the PAG's contacts score hypotheses (false under the paper's "w/o PC" ablation,
    /// which leaves the fit with no part-contact knowledge at all).
    pub contacts: bool,
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            rotations: 2048,
            coarse_points: 32,
            rescored: 128,
            fine_points: 128,
            contact_points: 32,
            keep: 10,
            separation_deg: 30.0,
            rotation_change_weight: 0.001,
            translation_change_weight: 0.01,
            paths: 2,
            contacts: true,
        }
    }
}

/// One object's search outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSearch {
    /// Per path, the pose of every frame.
    pub paths: Vec<Vec<Pose>>,
    /// The score of each path (unary scores plus change costs), lowest first.
    pub path_costs: Vec<f64>,
    /// Whether the object was observed at all (an unobserved object keeps the default start).
    pub observed: bool,
}

/// Every object's search outcome, in problem order.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchOutcome {
    /// Per object.
    pub objects: Vec<ObjectSearch>,
}

impl SearchOutcome {
    /// Start poses of restart `k`: every object's path `k` (its best when it has fewer).
    pub fn start(&self, k: usize) -> Poses {
        self.objects
            .iter()
            .map(|o| o.paths[k.min(o.paths.len() - 1)].clone())
            .collect()
    }

    /// Number of distinct starts: the most paths any object has.
    pub fn starts(&self) -> usize {
        self.objects
            .iter()
            .map(|o| o.paths.len())
            .max()
            .unwrap_or(1)
    }
}

/// `n` rotations spread evenly over SO(3): the super-Fibonacci spiral (Alexa, CVPR 2022), a
/// deterministic low-discrepancy set of unit quaternions.
pub fn uniform_rotations(n: usize) -> Vec<DMat3> {
    const PHI: f64 = std::f64::consts::SQRT_2;
    const PSI: f64 = 1.533_751_168_755_204_3;
    let tau = std::f64::consts::TAU;
    (0..n)
        .map(|i| {
            let s = i as f64 + 0.5;
            let r = (s / n as f64).sqrt();
            let big = (1.0 - s / n as f64).max(0.0).sqrt();
            let (a, b) = (tau * s / PHI, tau * s / PSI);
            let q = DQuat::from_xyzw(r * a.sin(), r * a.cos(), big * b.sin(), big * b.cos());
            DMat3::from_quat(q.normalize())
        })
        .collect()
}

/// What one frame's score reads: evenly thinned observations and contact vertices.
#[derive(Debug, Clone, Default)]
struct FrameData {
    coarse: Vec<DVec3>,
    points: Vec<DVec3>,
    /// (part, its observed points).
    parts: Vec<(usize, Vec<DVec3>)>,
    contacts: Vec<ContactSet>,
    centre: DVec3,
    /// The line of sight through the centre (from the camera at the origin).
    view: DVec3,
    /// The observed surface's near side along `view`: a low percentile of the depths.
    front: f64,
}

/// A continuous body contact edge of the searched object: its person, object part, candidate
/// vertex sets (thinned) and the fraction averaged.
#[derive(Debug, Clone)]
struct BodyEdge {
    human: usize,
    part: usize,
    sides: Vec<Vec<u32>>,
    reduction: BodyReduction,
}

/// One continuous body contact edge in one frame: its object part, the candidate vertex sets
/// (one, or both sides when the side is chosen by distance) and the fraction averaged.
#[derive(Debug, Clone)]
struct ContactSet {
    part: usize,
    sides: Vec<Vec<DVec3>>,
    /// The objective's reduction of this edge.
    reduction: BodyReduction,
}

/// Every `len / n`-th element (all of them when there are at most `n`).
fn thin<T: Copy>(v: &[T], n: usize) -> Vec<T> {
    if v.len() <= n || n == 0 {
        return v.to_vec();
    }
    (0..n).map(|i| v[i * v.len() / n]).collect()
}

/// The scorer of one object.
struct Scorer<'a> {
    problem: &'a Problem,
    settings: &'a ObjectiveSettings,
    object: usize,
    centre: DVec3,
    rho2: f64,
    /// An even subset of the canonical points, for the nearest point along a line of sight.
    front_points: Vec<DVec3>,
    /// The mean of each part's canonical points.
    part_centres: Vec<DVec3>,
}

impl<'a> Scorer<'a> {
    fn new(problem: &'a Problem, settings: &'a ObjectiveSettings, object: usize) -> Scorer<'a> {
        // The objective's kernel scale (the reference kernel has none per point: 5 cm).
        let rho = match settings.fit_kernel {
            crate::settings::FitKernel::PointwiseGemanMcClure { rho } => rho,
            crate::settings::FitKernel::ReferenceMeanGemanMcClure => 0.05,
        };
        Scorer {
            problem,
            settings,
            object,
            centre: problem.objects[object].centre(),
            rho2: rho * rho,
            front_points: thin(&problem.objects[object].points, 512),
            part_centres: (0..problem.objects[object].parts.len())
                .map(|p| {
                    let pts = problem.objects[object].part_points(p);
                    pts.iter().copied().sum::<DVec3>() / pts.len().max(1) as f64
                })
                .collect(),
        }
    }

    /// The score at rotation `r`, starting the translation at `t` and improving it by
    /// `iterations` robust point-to-point steps; returns the score and the translation.
    fn score(
        &self,
        data: &FrameData,
        r: DMat3,
        mut t: DVec3,
        iterations: usize,
        coarse: bool,
    ) -> (f64, DVec3) {
        let points = if coarse { &data.coarse } else { &data.points };
        for i in 0..=iterations {
            let mut acc = Accumulator::default();
            // The steps start with a wide kernel (points far off still pull) and narrow to the
            // objective's; the value is always the objective's kernel.
            let left = iterations - i;
            let step_rho2 = (self.rho2.sqrt() * (1u32 << left.min(2)) as f64).powi(2);
            self.fit(&mut acc, points, None, r, t, 1.0, step_rho2);
            if !coarse {
                let parts = data.parts.len().max(1) as f64;
                for (p, ys) in &data.parts {
                    self.fit(&mut acc, ys, Some(*p), r, t, 0.1 / parts, step_rho2);
                }
            }
            let sets = data.contacts.len().max(1) as f64;
            for c in &data.contacts {
                self.contact(&mut acc, c, r, t, 1.0 / sets);
            }
            if i == iterations || acc.weight <= 0.0 {
                return (acc.value, t);
            }
            t += r * (acc.step / acc.weight);
        }
        unreachable!("the loop returns on its last iteration")
    }

    /// Adds the robust fit of `ys` (world points) to the object (or a part) at `(r, t)`.
    #[allow(clippy::too_many_arguments)]
    fn fit(
        &self,
        acc: &mut Accumulator,
        ys: &[DVec3],
        part: Option<usize>,
        r: DMat3,
        t: DVec3,
        w: f64,
        step_rho2: f64,
    ) {
        if ys.is_empty() {
            return;
        }
        let w = w / ys.len() as f64;
        let rt = r.transpose();
        for y in ys {
            let q = rt * (*y - t);
            let Some((d, g)) = squared_distance(self.problem, self.settings, self.object, part, q)
            else {
                return;
            };
            let s = d.max(0.0);
            acc.value += w * self.rho2 * s / (s + self.rho2);
            // Iteratively reweighted least squares: the kernel's slope weights each residual.
            let slope = step_rho2 * step_rho2 / ((s + step_rho2) * (s + step_rho2));
            acc.weight += w * slope;
            acc.step += g * (0.5 * w * slope);
        }
    }

    /// Where the translation starts for rotation `r`: the observed points' centre laterally and,
    /// along the line of sight, the model's nearest point at the observed surface's front (the
    /// camera sees only the near side, so matching centres would put the object too close).
    ///
    /// When the frame has contacts, the pose that puts each contact's part centre at its body
    /// part's centre is a second candidate (a partly seen object's observed centre can be half
    /// its size away; a held object's handle is in the hand); the one the coarse score prefers
    /// wins.
    fn start(&self, data: &FrameData, r: DMat3) -> DVec3 {
        let seen = self.start_from_observations(data, r);
        let mut best = (self.score(data, r, seen, 0, true).0, seen);
        for c in &data.contacts {
            let Some(side) = c.sides.iter().find(|s| !s.is_empty()) else {
                continue;
            };
            let hand = side.iter().copied().sum::<DVec3>() / side.len() as f64;
            let t = hand - r * self.part_centres[c.part];
            let score = self.score(data, r, t, 0, true).0;
            if score < best.0 {
                best = (score, t);
            }
        }
        best.1
    }

    fn start_from_observations(&self, data: &FrameData, r: DMat3) -> DVec3 {
        let lateral = data.centre - r * self.centre;
        let dir = data.view;
        let local = r.transpose() * dir;
        let front = self
            .front_points
            .iter()
            .map(|x| x.dot(local))
            .fold(f64::INFINITY, f64::min);
        if !front.is_finite() {
            return lateral;
        }
        lateral + dir * (data.front - front - lateral.dot(dir))
    }

    /// Adds one contact edge's distance (the closer side when there are two).
    fn contact(&self, acc: &mut Accumulator, c: &ContactSet, r: DMat3, t: DVec3, w: f64) {
        let rt = r.transpose();
        let mut best: Option<(f64, DVec3, f64)> = None;
        for side in &c.sides {
            if side.is_empty() {
                continue;
            }
            let (value, step) = if c.reduction == BodyReduction::Centroid {
                let centre = side.iter().copied().sum::<DVec3>() / side.len() as f64;
                let axis = &self.problem.objects[self.object].index.part_axis[c.part];
                match axis.squared_distance(rt * (centre - t)) {
                    Some((d, g)) => (d, g * 0.5),
                    None => continue,
                }
            } else {
                let mut d: Vec<(f64, DVec3)> = side
                    .iter()
                    .filter_map(|h| {
                        squared_distance(
                            self.problem,
                            self.settings,
                            self.object,
                            Some(c.part),
                            rt * (*h - t),
                        )
                    })
                    .collect();
                if d.is_empty() {
                    continue;
                }
                let k = match c.reduction {
                    BodyReduction::ClosestMean(f) => {
                        ((f * d.len() as f64).ceil() as usize).clamp(1, d.len())
                    }
                    _ => 1,
                };
                d.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                (
                    d[..k].iter().map(|x| x.0).sum::<f64>() / k as f64,
                    d[..k].iter().map(|x| x.1).sum::<DVec3>() * (0.5 / k as f64),
                )
            };
            if best.is_none_or(|b| value < b.0) {
                best = Some((value, step, 1.0));
            }
        }
        if let Some((value, step, weight)) = best {
            let radius = (c.reduction == BodyReduction::Centroid)
                .then(|| self.problem.objects[self.object].index.part_axis[c.part].radius);
            let tolerance = contact_tolerance(self.settings, radius);
            let (value, factor) = tolerated(value, tolerance);
            let step = step * factor;
            acc.value += w * value;
            acc.weight += w * weight;
            acc.step += step * w;
        }
    }
}

#[derive(Debug, Default)]
struct Accumulator {
    value: f64,
    weight: f64,
    step: DVec3,
}

/// The search's score of object `o` at `poses` (one per frame; `None` for frames without
/// observations), the translation kept as given: what the search compares hypotheses by.
pub fn frame_scores(
    problem: &Problem,
    settings: &ObjectiveSettings,
    search: &SearchSettings,
    o: usize,
    poses: &[Pose],
) -> Vec<Option<f64>> {
    let data = frame_data(problem, settings, search, o);
    let scorer = Scorer::new(problem, settings, o);
    data.iter()
        .zip(poses)
        .map(|(d, p)| {
            d.as_ref()
                .map(|d| scorer.score(d, p.rotation, p.translation, 0, false).0)
        })
        .collect()
}

/// Searches every object's poses. Returns `None` when cancelled.
pub fn search_poses(
    problem: &Problem,
    settings: &ObjectiveSettings,
    search: &SearchSettings,
    tie_static_motion: bool,
    cancel: &AtomicBool,
) -> Option<SearchOutcome> {
    let rotations = uniform_rotations(search.rotations.max(1));
    let mut objects = Vec::with_capacity(problem.objects.len());
    for o in 0..problem.objects.len() {
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        objects.push(search_object(
            problem,
            settings,
            search,
            tie_static_motion,
            o,
            &rotations,
            cancel,
        )?);
    }
    Some(SearchOutcome { objects })
}

/// The frame data of object `o`: thinned observations and the continuous body contacts.
fn frame_data(
    problem: &Problem,
    settings: &ObjectiveSettings,
    search: &SearchSettings,
    o: usize,
) -> Vec<Option<FrameData>> {
    let obj = &problem.objects[o];
    // Continuous body edges of this object: (part, vertex sets, fraction).
    let mut edges: Vec<BodyEdge> = Vec::new();
    for e in problem
        .edges
        .iter()
        .filter(|e| search.contacts && e.object == o && e.is_continuous)
    {
        let ContactOther::Body { human, part } = e.other else {
            continue;
        };
        if obj.part_points(e.part).is_empty() {
            continue;
        }
        let h = &problem.humans[human];
        let kind = part.kind();
        let sides = match settings.contact_side {
            ContactSide::Closer if kind.is_sided() => vec![
                h.part_vertices(BodyPart::from_kind(kind, Some(Side::Left))),
                h.part_vertices(BodyPart::from_kind(kind, Some(Side::Right))),
            ],
            _ => vec![h.part_vertices(part)],
        };
        let reduction = if kind.contact_uses_mean() {
            body_reduction(problem, settings, o, e.part, human, &sides[0])
        } else {
            BodyReduction::Min
        };
        let sides = sides
            .into_iter()
            .map(|s| thin(&s, search.contact_points))
            .collect();
        edges.push(BodyEdge {
            human,
            part: e.part,
            sides,
            reduction,
        });
    }
    (0..problem.frame_count)
        .map(|t| {
            let f = &obj.frames[t];
            if f.points.is_empty() {
                return None;
            }
            let centre = crate::solver::robust_box_centre(&f.points)?;
            let parts = f
                .part_points
                .iter()
                .enumerate()
                .filter(|(p, ys)| !ys.is_empty() && !obj.part_points(*p).is_empty())
                .map(|(p, ys)| (p, thin(ys, search.fine_points)))
                .collect();
            let contacts = edges
                .iter()
                .map(|edge| {
                    let verts = problem.humans[edge.human].frame(t);
                    ContactSet {
                        part: edge.part,
                        sides: edge
                            .sides
                            .iter()
                            .map(|s| s.iter().map(|&v| verts[v as usize]).collect())
                            .collect(),
                        reduction: edge.reduction,
                    }
                })
                .collect();
            let view = centre.normalize_or(DVec3::Z);
            let mut depths: Vec<f64> = f.points.iter().map(|y| y.dot(view)).collect();
            let k = depths.len() / 20;
            depths.select_nth_unstable_by(k, f64::total_cmp);
            Some(FrameData {
                view,
                front: depths[k],
                coarse: thin(&f.points, search.coarse_points),
                points: thin(&f.points, search.fine_points),
                parts,
                contacts,
                centre,
            })
        })
        .collect()
}

/// A scored pose.
#[derive(Debug, Clone, Copy)]
struct Hypothesis {
    pose: Pose,
    cost: f64,
}

/// Indices of the best `keep` items (lowest cost first) whose rotations are `separation` apart.
fn spread_best(rotations: &[DMat3], costs: &[f64], keep: usize, separation: f64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
    let mut kept: Vec<usize> = Vec::with_capacity(keep);
    for i in order {
        if kept.len() == keep {
            break;
        }
        if kept
            .iter()
            .all(|&k| angle_between(rotations[k], rotations[i]) >= separation)
        {
            kept.push(i);
        }
    }
    kept
}

/// The best `keep` hypotheses that are `separation` apart, lowest cost first.
fn non_maximum_suppression(
    scored: Vec<Hypothesis>,
    keep: usize,
    separation: f64,
) -> Vec<Hypothesis> {
    let rotations: Vec<DMat3> = scored.iter().map(|h| h.pose.rotation).collect();
    let costs: Vec<f64> = scored.iter().map(|h| h.cost).collect();
    spread_best(&rotations, &costs, keep, separation)
        .into_iter()
        .map(|i| scored[i])
        .collect()
}

/// Local descent on the rotation (steps about the world axes, halving), the translation
/// re-estimated at each trial; `cost(r, t)` scores a rotation from a starting translation.
fn polish(start: Hypothesis, cost: &dyn Fn(DMat3, DVec3) -> (f64, DVec3)) -> Hypothesis {
    let mut best = start;
    for step_deg in [8.0f64, 4.0, 2.0, 1.0, 0.5] {
        let step = step_deg.to_radians();
        loop {
            let mut improved = false;
            for axis in [
                DVec3::X,
                DVec3::Y,
                DVec3::Z,
                -DVec3::X,
                -DVec3::Y,
                -DVec3::Z,
            ] {
                let r = exp(axis * step) * best.pose.rotation;
                let (c, t) = cost(r, best.pose.translation);
                if c < best.cost {
                    best = Hypothesis {
                        pose: Pose {
                            rotation: r,
                            translation: t,
                        },
                        cost: c,
                    };
                    improved = true;
                }
            }
            if !improved {
                break;
            }
        }
    }
    best
}

fn search_object(
    problem: &Problem,
    settings: &ObjectiveSettings,
    search: &SearchSettings,
    tie_static_motion: bool,
    o: usize,
    rotations: &[DMat3],
    cancel: &AtomicBool,
) -> Option<ObjectSearch> {
    let obj = &problem.objects[o];
    let data = frame_data(problem, settings, search, o);
    let observed: Vec<usize> = (0..problem.frame_count)
        .filter(|&t| data[t].is_some())
        .collect();
    if observed.is_empty() {
        return Some(ObjectSearch {
            paths: vec![
                crate::solver::initial_poses(
                    problem,
                    &vec![DMat3::IDENTITY; problem.objects.len()],
                )
                .swap_remove(o),
            ],
            path_costs: vec![0.0],
            observed: false,
        });
    }
    let scorer = Scorer::new(problem, settings, o);
    let separation = search.separation_deg.to_radians();
    let tie = tie_static_motion && !settings.ignore_motion_flags && !obj.is_rotational;
    let (paths, path_costs) = if tie {
        static_paths(&scorer, &data, &observed, search, rotations, separation)
    } else {
        // Coarse scores of every rotation in every observed frame, then the best re-scored finely.
        let per_frame: Vec<Vec<Hypothesis>> = observed
            .par_iter()
            .map(|&t| {
                if cancel.load(Ordering::Relaxed) {
                    return Vec::new();
                }
                let d = data[t].as_ref().expect("observed");
                let mut coarse: Vec<(usize, f64, DVec3)> = rotations
                    .iter()
                    .enumerate()
                    .map(|(i, &r)| {
                        let (c, tr) = scorer.score(d, r, scorer.start(d, r), 3, true);
                        (i, c, tr)
                    })
                    .collect();
                let n = search.rescored.min(coarse.len()).max(1);
                coarse.select_nth_unstable_by(n - 1, |a, b| a.1.total_cmp(&b.1));
                coarse.truncate(n);
                coarse
                    .into_iter()
                    .map(|(i, _, tr)| {
                        let r = rotations[i];
                        let (c, tr) = scorer.score(d, r, tr, FINE_STEPS, false);
                        Hypothesis {
                            pose: Pose {
                                rotation: r,
                                translation: tr,
                            },
                            cost: c,
                        }
                    })
                    .collect()
            })
            .collect();
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        let states: Vec<Vec<Hypothesis>> = per_frame
            .into_par_iter()
            .zip(observed.par_iter())
            .map(|(scored, &t)| {
                let d = data[t].as_ref().expect("observed");
                non_maximum_suppression(scored, search.keep, separation)
                    .into_iter()
                    .map(|h| polish(h, &|r, tr| scorer.score(d, r, tr, POLISH_STEPS, false)))
                    .collect()
            })
            .collect();
        viterbi_paths(problem.frame_count, &observed, &states, search, separation)
    };
    Some(ObjectSearch {
        paths,
        path_costs,
        observed: true,
    })
}

/// An object with one rotation for all frames: each rotation is scored on all observed frames
/// together (its translation still per frame), the best few are polished jointly.
fn static_paths(
    scorer: &Scorer,
    data: &[Option<FrameData>],
    observed: &[usize],
    search: &SearchSettings,
    rotations: &[DMat3],
    separation: f64,
) -> (Vec<Vec<Pose>>, Vec<f64>) {
    let joint = |r: DMat3, coarse: bool, from: Option<&[DVec3]>| -> (f64, Vec<DVec3>) {
        let mut total = 0.0;
        let mut ts = Vec::with_capacity(observed.len());
        for (i, &t) in observed.iter().enumerate() {
            let d = data[t].as_ref().expect("observed");
            let t0 = from.map_or_else(|| scorer.start(d, r), |f| f[i]);
            let (c, tr) = scorer.score(
                d,
                r,
                t0,
                if from.is_some() {
                    POLISH_STEPS
                } else {
                    FINE_STEPS
                },
                coarse,
            );
            total += c;
            ts.push(tr);
        }
        (total / observed.len() as f64, ts)
    };
    // Coarse on a thinned set of frames, so long clips stay cheap.
    let frames_step = (observed.len() / 12).max(1);
    // Indices into `observed`.
    let coarse_frames: Vec<usize> = (0..observed.len()).step_by(frames_step).collect();
    let mut scored: Vec<(usize, f64)> = rotations
        .par_iter()
        .enumerate()
        .map(|(i, &r)| {
            let c = coarse_frames
                .iter()
                .map(|&i| {
                    let d = data[observed[i]].as_ref().expect("observed");
                    scorer.score(d, r, scorer.start(d, r), 3, true).0
                })
                .sum::<f64>();
            (i, c)
        })
        .collect();
    let n = search.rescored.min(scored.len()).max(1);
    scored.select_nth_unstable_by(n - 1, |a, b| a.1.total_cmp(&b.1));
    scored.truncate(n);
    let fine: Vec<(DMat3, f64, Vec<DVec3>)> = scored
        .par_iter()
        .map(|&(i, _)| {
            let (c, ts) = joint(rotations[i], false, None);
            (rotations[i], c, ts)
        })
        .collect();
    let fine_rotations: Vec<DMat3> = fine.iter().map(|f| f.0).collect();
    let fine_costs: Vec<f64> = fine.iter().map(|f| f.1).collect();
    let kept = spread_best(
        &fine_rotations,
        &fine_costs,
        search.paths.max(1),
        separation,
    );
    let mut out: Vec<(f64, Vec<Pose>)> = kept
        .par_iter()
        .map(|&i| {
            let (r0, _, ts0) = &fine[i];
            // Polished on the coarse pass's dozen frames (one rotation: a dozen spread frames
            // settle it as well as all of them, at a quarter of the cost), from the fine pass's
            // translations; the refinement takes it from there.
            let cost = |r: DMat3| {
                let total: f64 = coarse_frames
                    .iter()
                    .map(|&i| {
                        let d = data[observed[i]].as_ref().expect("observed");
                        scorer.score(d, r, ts0[i], POLISH_STEPS, false).0
                    })
                    .sum();
                total / coarse_frames.len() as f64
            };
            let polished = polish(
                Hypothesis {
                    pose: Pose {
                        rotation: *r0,
                        translation: DVec3::ZERO,
                    },
                    cost: cost(*r0),
                },
                &|r, _| (cost(r), DVec3::ZERO),
            );
            let (c, ts) = joint(polished.pose.rotation, false, Some(ts0));
            let per_observed: Vec<Pose> = ts
                .iter()
                .map(|&tr| Pose {
                    rotation: polished.pose.rotation,
                    translation: tr,
                })
                .collect();
            (c, fill_frames(data.len(), observed, &per_observed))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    (
        out.iter().map(|x| x.1.clone()).collect(),
        out.iter().map(|x| x.0).collect(),
    )
}

/// Poses for every frame from poses of the observed frames: a frame without observations takes
/// the nearest observed frame's.
fn fill_frames(frames: usize, observed: &[usize], poses: &[Pose]) -> Vec<Pose> {
    (0..frames)
        .map(|t| {
            let i = match observed.binary_search(&t) {
                Ok(i) => i,
                Err(0) => 0,
                Err(i) if i >= observed.len() => observed.len() - 1,
                Err(i) => {
                    if t - observed[i - 1] <= observed[i] - t {
                        i - 1
                    } else {
                        i
                    }
                }
            };
            poses[i]
        })
        .collect()
}

/// The best path through the per-frame hypotheses, then paths that keep `separation` away from
/// the earlier ones in every frame where they can.
fn viterbi_paths(
    frames: usize,
    observed: &[usize],
    states: &[Vec<Hypothesis>],
    search: &SearchSettings,
    separation: f64,
) -> (Vec<Vec<Pose>>, Vec<f64>) {
    let pair = |a: &Hypothesis, b: &Hypothesis, gap: usize| {
        let g = gap.max(1) as f64;
        let theta = angle_between(a.pose.rotation, b.pose.rotation);
        // A gap of g frames spreads the change over g steps.
        (search.rotation_change_weight * theta * theta
            + search.translation_change_weight
                * (a.pose.translation - b.pose.translation).length_squared())
            / g
    };
    let mut paths = Vec::new();
    let mut costs = Vec::new();
    let mut banned: Vec<Vec<bool>> = states.iter().map(|s| vec![false; s.len()]).collect();
    for _ in 0..search.paths.max(1) {
        // acc[i][j]: best cost of a path ending in state j of observed frame i.
        let mut acc: Vec<Vec<f64>> = Vec::with_capacity(states.len());
        let mut back: Vec<Vec<usize>> = Vec::with_capacity(states.len());
        for (i, s) in states.iter().enumerate() {
            let row: Vec<(f64, usize)> = s
                .iter()
                .enumerate()
                .map(|(j, h)| {
                    if banned[i][j] {
                        return (f64::INFINITY, 0);
                    }
                    if i == 0 {
                        return (h.cost, 0);
                    }
                    let gap = observed[i] - observed[i - 1];
                    states[i - 1]
                        .iter()
                        .enumerate()
                        .map(|(k, p)| (acc[i - 1][k] + pair(p, h, gap) + h.cost, k))
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                        .unwrap_or((f64::INFINITY, 0))
                })
                .collect();
            acc.push(row.iter().map(|r| r.0).collect());
            back.push(row.iter().map(|r| r.1).collect());
        }
        let last = acc.len() - 1;
        let Some((mut j, &total)) = acc[last]
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
        else {
            break;
        };
        if !total.is_finite() {
            break;
        }
        let mut chosen = vec![0; states.len()];
        for i in (0..states.len()).rev() {
            chosen[i] = j;
            j = back[i][j];
        }
        let poses: Vec<Pose> = chosen
            .iter()
            .enumerate()
            .map(|(i, &j)| states[i][j].pose)
            .collect();
        // Ban the states near this path, unless a frame would have none left.
        for (i, s) in states.iter().enumerate() {
            let near: Vec<bool> = s
                .iter()
                .map(|h| angle_between(h.pose.rotation, poses[i].rotation) < separation)
                .collect();
            if near.iter().zip(&banned[i]).any(|(n, b)| !n && !b) {
                for (b, n) in banned[i].iter_mut().zip(near) {
                    *b |= n;
                }
            }
        }
        paths.push(fill_frames(frames, observed, &poses));
        costs.push(total / states.len() as f64);
    }
    (paths, costs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, ObjectFrame, ObjectModel};
    use geom::{DistanceGrid, PinholeCamera};

    /// An asymmetric object (an L of two boxes' surface points) turning `turn_deg` about a
    /// tilted axis over `frames` frames, observed on its near half only, with noise.
    fn turning_object(turn_deg: f64, frames: usize, rotational: bool) -> (Problem, Vec<Pose>) {
        let mut rng = geom::Rng::new(11);
        let mut points = Vec::new();
        for (c, h) in [
            (DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.2, 0.05, 0.05)),
            (DVec3::new(0.15, 0.12, 0.0), DVec3::new(0.05, 0.08, 0.05)),
        ] {
            for _ in 0..700 {
                let mut p = DVec3::new(
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                );
                let a = rng.below(3);
                p[a] = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                points.push(c + p * h);
            }
        }
        let labels = vec![-1; points.len()];
        let (sdf, _) = DistanceGrid::squared_from_points(
            &points,
            DVec3::splat(-0.4),
            DVec3::splat(0.4),
            [8, 8, 8],
        )
        .expect("grid");
        let axis = DVec3::new(0.3, -1.0, 0.2).normalize();
        let start = exp(DVec3::new(0.4, 1.0, -0.3));
        let truth: Vec<Pose> = (0..frames)
            .map(|t| Pose {
                rotation: exp(axis * (turn_deg.to_radians() * t as f64 / (frames - 1) as f64))
                    * start,
                translation: DVec3::new(0.1 * t as f64 / frames as f64, 0.2, 2.0),
            })
            .collect();
        let observed: Vec<ObjectFrame> = truth
            .iter()
            .map(|pose| {
                let world: Vec<DVec3> = points.iter().map(|x| pose.apply(*x)).collect();
                let mid = pose.translation.z;
                let near: Vec<DVec3> = world
                    .into_iter()
                    .filter(|y| y.z < mid)
                    .map(|y| y + DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.003)
                    .collect();
                ObjectFrame {
                    points: near,
                    ..Default::default()
                }
            })
            .collect();
        let object = ObjectModel::new(
            "l".into(),
            Vec::new(),
            points,
            labels,
            sdf,
            true,
            rotational,
            observed,
            IndexSettings::default(),
        )
        .expect("object");
        let problem = Problem {
            frame_count: frames,
            cameras: vec![
                PinholeCamera {
                    fx: 500.0,
                    fy: 500.0,
                    cx: 320.0,
                    cy: 240.0
                };
                frames
            ],
            alignment: vec![crate::problem::Similarity::IDENTITY; frames],
            objects: vec![object],
            humans: Vec::new(),
            edges: Vec::new(),
            image_size: None,
            silhouettes: Default::default(),
        };
        (problem, truth)
    }

    #[test]
    fn the_search_follows_an_object_turning_150_degrees_in_every_frame() {
        let (problem, truth) = turning_object(150.0, 24, true);
        let cancel = AtomicBool::new(false);
        let found = search_poses(
            &problem,
            &ObjectiveSettings::default(),
            &SearchSettings::default(),
            true,
            &cancel,
        )
        .expect("not cancelled");
        let path = &found.objects[0].paths[0];
        let worst = path
            .iter()
            .zip(&truth)
            .map(|(a, b)| angle_between(a.rotation, b.rotation).to_degrees())
            .fold(0.0, f64::max);
        let worst_t = path
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a.translation - b.translation).length())
            .fold(0.0, f64::max);
        let sc = |p: &[Pose]| {
            frame_scores(
                &problem,
                &ObjectiveSettings::default(),
                &SearchSettings::default(),
                0,
                p,
            )
        };
        // Within Adam's reach (~45°) everywhere; in fact a few degrees.
        assert!(
            worst < 8.0,
            "worst frame {worst:.1}°; scores truth {:?} found {:?}",
            sc(&truth),
            sc(path)
        );
        assert!(worst_t < 0.03, "worst frame {:.1} cm", worst_t * 100.0);
        // One start rotation for all frames, as the yaw restarts give, is ≥ 75° off somewhere.
        let one = truth[0].rotation;
        assert!(
            truth
                .iter()
                .any(|p| angle_between(p.rotation, one).to_degrees() > 75.0)
        );
        // The second path keeps away from the first.
        let second = &found.objects[0].paths[1];
        assert!(
            second
                .iter()
                .zip(path)
                .any(|(a, b)| angle_between(a.rotation, b.rotation) > 0.5)
        );
    }

    #[test]
    fn a_static_object_gets_one_rotation_for_all_frames() {
        let (problem, truth) = turning_object(0.0, 10, false);
        let cancel = AtomicBool::new(false);
        let found = search_poses(
            &problem,
            &ObjectiveSettings::default(),
            &SearchSettings::default(),
            true,
            &cancel,
        )
        .expect("not cancelled");
        let path = &found.objects[0].paths[0];
        assert!(path.iter().all(|p| p.rotation == path[0].rotation));
        let err = angle_between(path[0].rotation, truth[0].rotation).to_degrees();
        let sc = |p: &[Pose]| {
            frame_scores(
                &problem,
                &ObjectiveSettings::default(),
                &SearchSettings::default(),
                0,
                p,
            )
        };
        assert!(
            err < 5.0,
            "{err:.1}°; scores truth {:?} found {:?}",
            sc(&truth)[0],
            sc(path)[0]
        );
        // Cancelled before it starts: nothing.
        cancel.store(true, Ordering::Relaxed);
        assert!(
            search_poses(
                &problem,
                &ObjectiveSettings::default(),
                &SearchSettings::default(),
                true,
                &cancel
            )
            .is_none()
        );
    }

    #[test]
    fn the_rotation_set_covers_so3_evenly() {
        let set = uniform_rotations(2048);
        // Every one of 300 random rotations is close to some member of the set.
        let mut rng = geom::Rng::new(7);
        let mut worst = 0.0f64;
        for _ in 0..300 {
            let q = DQuat::from_xyzw(rng.normal(), rng.normal(), rng.normal(), rng.normal())
                .normalize();
            let r = DMat3::from_quat(q);
            let nearest = set
                .iter()
                .map(|s| angle_between(*s, r))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
        }
        assert!(
            worst.to_degrees() < 16.0,
            "covering radius {:.1}°",
            worst.to_degrees()
        );
        // ... and the members are not bunched: no two closer than 3°.
        let closest = (0..200)
            .flat_map(|i| ((i + 1)..set.len()).map(move |j| (i, j)))
            .map(|(i, j)| angle_between(set[i], set[j]))
            .fold(f64::INFINITY, f64::min);
        assert!(closest.to_degrees() > 3.0, "{:.2}°", closest.to_degrees());
    }
}
