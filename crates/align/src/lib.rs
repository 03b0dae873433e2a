//! Point-map alignment (HOI-PAGE appendix "Point Map Alignment"; docs/reference.md §7): monocular point
//! maps come in their own, per-frame-drifting scale and frame. A per-frame similarity
//! `M_t = [e^σ·R | τ]` maps each frame's point map onto the fixed human meshes, by
//!
//! - a one-directional 3D term: Geman–McClure of the mean squared distance from the aligned
//!   human points to the human vertices, and
//! - a 2D term: the mean squared pixel distance from the human mask pixels to the vertices
//!   mapped back by `M_t⁻¹` and projected,
//!
//! minimised by Adam with analytic gradients ([`terms`]), optionally with a temporal smoothness
//! term across frames. The transforms then carry every object point set into the world.

pub mod terms;

use geom::{KdTree, PinholeCamera};
use glam::{DVec2, DVec3};
pub use optim::Similarity;
use optim::{Adam, AdamSettings};
use rayon::prelude::*;
use serde::Serialize;
pub use terms::{FrameParams, FrameTerms, frame_terms};

/// One person in one frame, everything the terms need.
#[derive(Debug, Clone, Default)]
pub struct PersonFrame {
    /// Observed points in the point-map frame (subsampled).
    pub points: Vec<DVec3>,
    /// Mask pixels `[column, row]` (subsampled).
    pub pixels: Vec<DVec2>,
    /// The person's mesh vertices in the world.
    pub vertices: Vec<DVec3>,
}

/// The alignment problem: per frame, the camera and every person's observations and mesh.
#[derive(Debug, Clone)]
pub struct AlignProblem {
    /// Per frame.
    pub frames: Vec<AlignFrame>,
}

/// One frame of the problem.
#[derive(Debug, Clone)]
pub struct AlignFrame {
    /// The camera (pixel intrinsics) of the point map.
    pub camera: PinholeCamera,
    /// Per person.
    pub people: Vec<PersonFrame>,
}

/// Weights and schedule. Defaults are the reference's (300 Adam steps at 1e-2, 3D weight 1e3,
/// 2D weight 1e-3, ρ = 0.2) plus this crate's temporal smoothness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlignSettings {
    /// Adam steps.
    pub steps: usize,
    /// Adam step size.
    pub learning_rate: f64,
    /// Weight of the 3D term.
    pub weight_3d: f64,
    /// Weight of the 2D term.
    pub weight_2d: f64,
    /// Geman–McClure scale ρ (applied to a mean squared distance, m²).
    pub rho: f64,
    /// Weight of the temporal smoothness term (0: every frame on its own, as the reference).
    pub smoothness: f64,
    /// Start each frame from the best scale about the camera centre (a sweep over 0.6–1.6×)
    /// instead of the identity (the reference); docs/align.md has the measurements.
    pub scale_sweep: bool,
}

impl Default for AlignSettings {
    fn default() -> Self {
        AlignSettings {
            steps: 300,
            learning_rate: 1e-2,
            weight_3d: 1e3,
            weight_2d: 1e-3,
            rho: 0.2,
            smoothness: 0.0,
            scale_sweep: true,
        }
    }
}

/// What alignment found, per frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReport {
    /// The frame.
    pub frame: usize,
    /// Whether any person had points or pixels in this frame; if not, the frame copies the
    /// transform of the nearest frame that had (`copied_from`).
    pub observed: bool,
    /// The frame whose transform was copied, for unobserved frames.
    pub copied_from: Option<usize>,
    /// Scale.
    pub scale: f64,
    /// Rotation angle, degrees.
    pub rotation_deg: f64,
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Root-mean-square 3D distance from the points to the meshes, untransformed and aligned (m).
    pub rms_3d: [f64; 2],
    /// Root-mean-square pixel distance from mask pixels to projected vertices, untransformed and
    /// aligned.
    pub rms_2d: [f64; 2],
}

/// The result.
#[derive(Debug, Clone)]
pub struct Alignment {
    /// One transform per frame, point-map frame → world.
    pub transforms: Vec<Similarity>,
    /// Per frame.
    pub frames: Vec<FrameReport>,
    /// Total loss every step.
    pub loss_history: Vec<f64>,
    /// Whether the run was interrupted.
    pub interrupted: bool,
}

/// Scales tried by [`initial_scales`]: 41 steps, evenly in log, from 0.6 to 1.6.
const SWEEP: (f64, f64, usize) = (0.6, 1.6, 41);
/// Points per person and frame the sweep uses (evenly strided).
const SWEEP_POINTS: usize = 250;

/// Per frame, the scale about the camera centre that brings the people's points closest to their
/// meshes (mean squared distance), from a sweep over 0.6–1.6×; 1 for frames without points.
///
/// A monocular point map's error is mostly its scale, and a scale about the camera centre leaves
/// the projection (the 2D term) unchanged; starting there keeps the nearest-neighbour matching of
/// the 3D term out of the local minima that a start 10 % or more off in scale falls into (the
/// reference starts from the identity).
fn initial_scales(problem: &AlignProblem, trees: &[Vec<Option<KdTree<3>>>]) -> Vec<f64> {
    let (lo, hi, n) = SWEEP;
    problem
        .frames
        .par_iter()
        .zip(trees.par_iter())
        .map(|(f, trees)| {
            let mut best = (f64::INFINITY, 1.0);
            for k in 0..n {
                let s = (lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1) as f64).exp();
                let (mut sum, mut count) = (0.0, 0usize);
                for (p, tree) in f.people.iter().zip(trees) {
                    let Some(tree) = tree else { continue };
                    // a few hundred points place the scale to well within one sweep step;
                    // queries far from the mesh are the slow ones, so this matters
                    let stride = p.points.len().div_ceil(SWEEP_POINTS).max(1);
                    for x in p.points.iter().step_by(stride) {
                        if let Some((_, d2)) = tree.nearest(&(*x * s).to_array()) {
                            sum += d2;
                            count += 1;
                        }
                    }
                }
                if count > 0 && sum / (count as f64) < best.0 {
                    best = (sum / count as f64, s);
                }
            }
            best.1
        })
        .collect()
}

/// Per person and frame, the nearest-neighbour structure of the fixed vertices.
struct Indexed {
    trees: Vec<Vec<Option<KdTree<3>>>>,
}

/// Fits the transforms. `progress(step, loss)` is called after every step and returns `false`
/// to stop early (Ctrl-C); the transforms so far are returned.
pub fn align(
    problem: &AlignProblem,
    settings: &AlignSettings,
    progress: &(dyn Fn(usize, f64) -> bool + Sync),
) -> Alignment {
    let t = problem.frames.len();
    let indexed = Indexed {
        trees: problem
            .frames
            .par_iter()
            .map(|f| {
                f.people
                    .iter()
                    .map(|p| {
                        (!p.points.is_empty() && !p.vertices.is_empty()).then(|| {
                            KdTree::new(
                                &p.vertices.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
                            )
                        })
                    })
                    .collect()
            })
            .collect(),
    };
    // The reference averages each term over the frames that have it, then over people.
    let people = problem
        .frames
        .iter()
        .map(|f| f.people.len())
        .max()
        .unwrap_or(0);
    let mut counts_3d = vec![0usize; people];
    let mut counts_2d = vec![0usize; people];
    for f in &problem.frames {
        for (h, p) in f.people.iter().enumerate() {
            counts_3d[h] += usize::from(!p.points.is_empty());
            counts_2d[h] += usize::from(!p.pixels.is_empty());
        }
    }
    let people_3d = counts_3d.iter().filter(|&&c| c > 0).count().max(1) as f64;
    let people_2d = counts_2d.iter().filter(|&&c| c > 0).count().max(1) as f64;
    let frame_weights: Vec<Vec<(f64, f64)>> = problem
        .frames
        .iter()
        .map(|f| {
            (0..f.people.len())
                .map(|h| {
                    (
                        settings.weight_3d / (counts_3d[h].max(1) as f64 * people_3d),
                        settings.weight_2d / (counts_2d[h].max(1) as f64 * people_2d),
                    )
                })
                .collect()
        })
        .collect();

    let mut params = vec![FrameParams::IDENTITY; t];
    if settings.scale_sweep {
        for (p, s) in params
            .iter_mut()
            .zip(initial_scales(problem, &indexed.trees))
        {
            p.log_scale = s.ln();
        }
    }
    let mut adam = Adam::new(
        7 * t,
        AdamSettings {
            learning_rate: settings.learning_rate,
            ..Default::default()
        },
    );
    let evaluate = |params: &[FrameParams]| -> (f64, Vec<f64>, Vec<FrameTerms>) {
        let per_frame: Vec<FrameTerms> = problem
            .frames
            .par_iter()
            .zip(params.par_iter())
            .enumerate()
            .map(|(f, (frame, p))| {
                frame_terms(frame, &indexed.trees[f], &frame_weights[f], p, settings.rho)
            })
            .collect();
        let mut grad = vec![0.0; 7 * t];
        let mut loss = 0.0;
        for (f, ft) in per_frame.iter().enumerate() {
            loss += ft.loss;
            grad[7 * f..7 * f + 7].copy_from_slice(&ft.gradient);
        }
        if settings.smoothness > 0.0 && t > 1 {
            loss += terms::smoothness(params, settings.smoothness, &mut grad);
        }
        (loss, grad, per_frame)
    };
    // "Before" is the point map as it came (the identity), whatever the start.
    let (_, _, before) = evaluate(&vec![FrameParams::IDENTITY; t]);
    let mut loss_history = Vec::with_capacity(settings.steps);
    let mut step = vec![0.0; 7 * t];
    let mut interrupted = false;
    for i in 0..settings.steps {
        let (loss, grad, _) = evaluate(&params);
        adam.step(&grad, &mut step);
        for (f, p) in params.iter_mut().enumerate() {
            p.add(&step[7 * f..7 * f + 7]);
        }
        loss_history.push(loss);
        if !progress(i + 1, loss) {
            interrupted = i + 1 < settings.steps;
            break;
        }
    }
    let (_, _, after) = evaluate(&params);
    // Frames nobody was seen in take the transform of the nearest frame that had observations.
    let observed: Vec<bool> = problem
        .frames
        .iter()
        .map(|f| {
            f.people
                .iter()
                .any(|p| !p.points.is_empty() || !p.pixels.is_empty())
        })
        .collect();
    let mut frames = Vec::with_capacity(t);
    let mut transforms = Vec::with_capacity(t);
    for f in 0..t {
        let source = if observed[f] {
            Some(f)
        } else {
            (1..t).find_map(|d| {
                [f.checked_sub(d), Some(f + d)]
                    .into_iter()
                    .flatten()
                    .find(|&g| g < t && observed[g])
            })
        };
        let p = source.map_or(FrameParams::IDENTITY, |s| params[s]);
        let x = p.transform();
        transforms.push(x);
        frames.push(FrameReport {
            frame: f,
            observed: observed[f],
            copied_from: source.filter(|&s| s != f),
            scale: x.scale,
            rotation_deg: p.rotation.length().to_degrees(),
            translation: x.translation.to_array(),
            rms_3d: [before[f].rms_3d, after[f].rms_3d],
            rms_2d: [before[f].rms_2d, after[f].rms_2d],
        });
    }
    Alignment {
        transforms,
        frames,
        loss_history,
        interrupted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geom::Rng;

    /// A person as a blob of vertices at 3 m and a point map that sees part of it at 1/1.3 of its
    /// scale (about the camera centre): far outside what 300 steps from the identity recover.
    fn drifted(scale: f64) -> AlignProblem {
        let mut rng = Rng::new(11);
        let vertices: Vec<DVec3> = (0..2000)
            .map(|_| {
                DVec3::new(
                    rng.uniform(-0.25, 0.25),
                    rng.uniform(-0.9, 0.9),
                    3.0 + rng.uniform(-0.15, 0.15),
                )
            })
            .collect();
        let points = vertices.iter().step_by(3).map(|v| *v / scale).collect();
        let camera = geom::PinholeCamera {
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
        };
        let pixels = vertices
            .iter()
            .step_by(5)
            .filter_map(|v| camera.project(*v))
            .map(|p| DVec2::new(p.x.round(), p.y.round()))
            .collect();
        AlignProblem {
            frames: vec![AlignFrame {
                camera,
                people: vec![PersonFrame {
                    points,
                    pixels,
                    vertices,
                }],
            }],
        }
    }

    #[test]
    fn the_scale_sweep_finds_the_drift_and_the_fit_recovers_it() {
        let problem = drifted(1.3);
        let trees = vec![vec![Some(KdTree::new(
            &problem.frames[0].people[0]
                .vertices
                .iter()
                .map(|v| v.to_array())
                .collect::<Vec<_>>(),
        ))]];
        let s = initial_scales(&problem, &trees)[0];
        assert!((s / 1.3 - 1.0).abs() < 0.025, "sweep found {s}");
        let fit = align(&problem, &AlignSettings::default(), &|_, _| true);
        let x = fit.transforms[0];
        assert!((x.scale / 1.3 - 1.0).abs() < 0.01, "scale {}", x.scale);
        assert!(fit.frames[0].rms_3d[1] < 0.5 * fit.frames[0].rms_3d[0]);
        let loss = &fit.loss_history;
        assert!(loss[loss.len() - 1] < loss[0], "the loss goes down");
    }
}
