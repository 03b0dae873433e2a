//! The paper's evaluation metrics (HOI-PAGE §4 "Evaluation Metrics", appendix "Part-level Contact
//! Metrics") and pose errors against ground truth. Definitions, formulas and the choices made
//! where the paper is ambiguous: `docs/metrics.md`.
//!
//! Everything is computed from a [`Problem`] (objects, people, contact edges, as the optimiser
//! saw them) and object poses; lengths in metres, angles in degrees.

pub mod symmetry;

use geom::{DistanceQuery, KdTree, MeshSdf, TriMesh};
use glam::{DMat3, DVec3};
use optim::Poses;
use optim::problem::{ContactOther, Problem};
use rayon::prelude::*;
use serde::Serialize;

/// Contact thresholds of the part-level contact accuracy, metres.
pub const PART_CONTACT_THRESHOLDS: [f64; 3] = [0.01, 0.03, 0.05];
/// A frame is "in contact" when some body vertex is this close to an object (our reading of the
/// paper's contact score; `docs/metrics.md`).
pub const CONTACT_DISTANCE: f64 = 0.01;

/// Every metric of one result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean distance of body vertices from the midpoint of their neighbours in time, metres.
    pub human_smoothness: f64,
    /// The same for the 8 corners of every object's bounding box, metres.
    pub object_smoothness: f64,
    /// Mean over frames and people of the fraction of body vertices outside every object.
    pub non_collision: f64,
    /// The same per frame (mean over people).
    pub non_collision_per_frame: Vec<f64>,
    /// Fraction of frames in which some body vertex is within 1 cm of (or inside) an object.
    pub contact: f64,
    /// Fraction of frames in which some body vertex is inside an object (the paper's words
    /// taken literally).
    pub contact_colliding: f64,
    /// Part-level contact accuracy at 1, 3 and 5 cm.
    pub part_contact_accuracy: [f64; 3],
    /// Mean part-level minimum distance, metres.
    pub part_contact_distance: f64,
    /// Each PAG edge: its name and per-frame minimum distance.
    pub edges: Vec<EdgeDistances>,
    /// Pose errors per object, when ground truth is known.
    pub pose_errors: Option<Vec<PoseErrors>>,
}

/// One edge's part-level distances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EdgeDistances {
    /// "suitcase, handle – person 1, right hand".
    pub name: String,
    /// Whether the edge is continuous (every frame counts) or not (its closest frame counts).
    pub continuous: bool,
    /// Minimum distance per frame, metres.
    pub per_frame: Vec<f64>,
}

/// Pose errors of one object against ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseErrors {
    /// Object name.
    pub object: String,
    /// Rotation error per frame, degrees (geodesic angle of R_trueᵀ R).
    pub rotation_deg: Vec<f64>,
    /// Angle between the true and the estimated up axis per frame, degrees (blind to turns
    /// about the up axis, which a body of revolution cannot show).
    pub tilt_deg: Vec<f64>,
    /// Translation error per frame, centimetres.
    pub translation_cm: Vec<f64>,
    /// Median and max of the rotation error.
    pub rotation_median_deg: f64,
    /// Max rotation error.
    pub rotation_max_deg: f64,
    /// Median tilt error.
    pub tilt_median_deg: f64,
    /// Median translation error.
    pub translation_median_cm: f64,
    /// Max translation error.
    pub translation_max_cm: f64,
    /// The symmetries the errors below forgive, and whether the bundle declared them or they
    /// were detected from the object's points.
    pub symmetry: Vec<symmetry::SymmetryGenerator>,
    /// `"declared"` or `"detected"`.
    pub symmetry_source: &'static str,
    /// Rotation error modulo the symmetries per frame, degrees.
    pub rotation_sym_deg: Vec<f64>,
    /// Its median.
    pub rotation_sym_median_deg: f64,
    /// Its max.
    pub rotation_sym_max_deg: f64,
    /// ADD-S per frame (mean closest-point distance of the posed model to the true one), cm.
    pub add_s_cm: Vec<f64>,
    /// Its median.
    pub add_s_median_cm: f64,
    /// MSSD per frame (largest point distance under the best symmetry, BOP), cm.
    pub mssd_cm: Vec<f64>,
    /// Its median.
    pub mssd_median_cm: f64,
    /// Its max.
    pub mssd_max_cm: f64,
}

/// What the metrics need of each object besides the problem: its mesh (for exact signed
/// distances) and canonical up axis.
pub struct ObjectGeometry<'a> {
    /// The mesh in canonical coordinates (metres).
    pub mesh: &'a TriMesh,
    /// Canonical up axis.
    pub up: DVec3,
    /// The symmetries the bundle declares (`None`: detected from the object's points).
    pub symmetry: Option<symmetry::SymmetryGroup>,
}

/// Closest-point tolerance of symmetry detection beyond the points' own spacing, metres.
pub const SYMMETRY_TOLERANCE: f64 = 0.002;

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

/// The 8 corners of the bounding box of `points`.
fn box_corners(points: &[DVec3]) -> [DVec3; 8] {
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    std::array::from_fn(|i| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

fn second_difference(series: &[Vec<DVec3>]) -> (f64, usize) {
    let mut sum = 0.0;
    let mut n = 0;
    for t in 1..series.len().saturating_sub(1) {
        for ((a, b), c) in series[t - 1].iter().zip(&series[t]).zip(&series[t + 1]) {
            sum += (*b - (*a + *c) * 0.5).length();
            n += 1;
        }
    }
    (sum, n)
}

/// Geodesic angle between two rotations, degrees.
pub fn rotation_angle_deg(a: DMat3, b: DMat3) -> f64 {
    let m = a.transpose() * b;
    ((m.x_axis.x + m.y_axis.y + m.z_axis.z - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Evaluates `poses` on `problem`; `truth` adds pose errors.
pub fn evaluate(
    problem: &Problem,
    geometry: &[ObjectGeometry<'_>],
    poses: &Poses,
    truth: Option<&Poses>,
) -> Metrics {
    let t_count = problem.frame_count;
    // Smoothness.
    let humans: Vec<Vec<Vec<DVec3>>> = problem
        .humans
        .iter()
        .map(|h| (0..t_count).map(|t| h.frame(t).to_vec()).collect())
        .collect();
    let (hs, hn) = humans
        .iter()
        .map(|h| second_difference(h))
        .fold((0.0, 0), |(s, n), (a, b)| (s + a, n + b));
    let corners: Vec<Vec<Vec<DVec3>>> = problem
        .objects
        .iter()
        .zip(poses)
        .map(|(o, ps)| {
            let c = box_corners(&o.points);
            ps.iter()
                .map(|p| c.iter().map(|&x| p.apply(x)).collect())
                .collect()
        })
        .collect();
    let (os, on) = corners
        .iter()
        .map(|c| second_difference(c))
        .fold((0.0, 0), |(s, n), (a, b)| (s + a, n + b));

    // Collision and contact from exact signed distances to the meshes.
    let sdfs: Vec<(MeshSdf, DVec3, DVec3)> = geometry
        .iter()
        .map(|g| {
            let (lo, hi) = g.mesh.bounds();
            (MeshSdf::new(g.mesh), lo.as_dvec3(), hi.as_dvec3())
        })
        .collect();
    // per frame: (fraction outside per person, closest signed distance over people/objects)
    let per_frame: Vec<(Vec<f64>, f64)> = (0..t_count)
        .into_par_iter()
        .map(|t| {
            let mut fractions = Vec::new();
            let mut closest = f64::INFINITY;
            for h in &problem.humans {
                let verts = h.frame(t);
                let mut outside = 0usize;
                for v in verts {
                    let mut inside = false;
                    for (o, (sdf, lo, hi)) in sdfs.iter().enumerate() {
                        let p = &poses[o][t];
                        let x = p.apply_inverse(*v);
                        // outside the box grown by the contact distance: no query needed
                        let margin = DVec3::splat(CONTACT_DISTANCE);
                        if x.cmplt(*lo - margin).any() || x.cmpgt(*hi + margin).any() {
                            continue;
                        }
                        let d = sdf.distance_to_point(x);
                        closest = closest.min(d);
                        if d < 0.0 {
                            inside = true;
                        }
                    }
                    if !inside {
                        outside += 1;
                    }
                }
                fractions.push(outside as f64 / verts.len().max(1) as f64);
            }
            (fractions, closest)
        })
        .collect();
    let nc: Vec<f64> = per_frame
        .iter()
        .flat_map(|(f, _)| f.iter().copied())
        .collect();
    let non_collision = nc.iter().sum::<f64>() / nc.len().max(1) as f64;
    let non_collision_per_frame = per_frame
        .iter()
        .map(|(f, _)| f.iter().sum::<f64>() / f.len().max(1) as f64)
        .collect();
    let frames = t_count.max(1) as f64;
    let contact = per_frame
        .iter()
        .filter(|(_, c)| *c < CONTACT_DISTANCE)
        .count() as f64
        / frames;
    let contact_colliding = per_frame.iter().filter(|(_, c)| *c < 0.0).count() as f64 / frames;

    // Part-level contact.
    let edges: Vec<EdgeDistances> = problem
        .edges
        .iter()
        .map(|e| {
            let obj = &problem.objects[e.object];
            let part_pts: Vec<DVec3> = obj.part_points(e.part).to_vec();
            let tree = KdTree::<3>::new(&part_pts.iter().map(|p| p.to_array()).collect::<Vec<_>>());
            let (other_name, per_frame) = match e.other {
                ContactOther::Body { human, part } => {
                    let h = &problem.humans[human];
                    let idx = h.part_vertices(part);
                    let d = (0..t_count)
                        .map(|t| {
                            let p = &poses[e.object][t];
                            let verts = h.frame(t);
                            idx.iter()
                                .map(|&i| tree.distance_to_point_posed(p, verts[i as usize]))
                                .fold(f64::INFINITY, f64::min)
                        })
                        .collect();
                    (format!("{}, {}", h.name, part.name()), d)
                }
                ContactOther::ObjectPart { object, part } => {
                    let other = &problem.objects[object];
                    let pts = other.part_points(part);
                    let d = (0..t_count)
                        .map(|t| {
                            let p = &poses[e.object][t];
                            let q = &poses[object][t];
                            pts.iter()
                                .map(|&y| tree.distance_to_point_posed(p, q.apply(y)))
                                .fold(f64::INFINITY, f64::min)
                        })
                        .collect();
                    (format!("{}, {}", other.name, other.parts[part]), d)
                }
            };
            EdgeDistances {
                name: format!("{}, {} – {}", obj.name, obj.parts[e.part], other_name),
                continuous: e.is_continuous,
                per_frame,
            }
        })
        .collect();
    let samples: Vec<f64> = edges
        .iter()
        .flat_map(|e| {
            if e.continuous {
                e.per_frame.clone()
            } else {
                vec![e.per_frame.iter().copied().fold(f64::INFINITY, f64::min)]
            }
        })
        .collect();
    let n = samples.len().max(1) as f64;
    let part_contact_accuracy =
        PART_CONTACT_THRESHOLDS.map(|tau| samples.iter().filter(|&&d| d < tau).count() as f64 / n);
    let part_contact_distance = samples.iter().sum::<f64>() / n;

    let pose_errors = truth.map(|gt| {
        problem
            .objects
            .iter()
            .enumerate()
            .map(|(o, obj)| {
                let up = geometry[o].up;
                let rotation_deg: Vec<f64> = (0..t_count)
                    .map(|t| rotation_angle_deg(gt[o][t].rotation, poses[o][t].rotation))
                    .collect();
                let tilt_deg: Vec<f64> = (0..t_count)
                    .map(|t| {
                        let a = gt[o][t].rotation * up;
                        let b = poses[o][t].rotation * up;
                        a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
                    })
                    .collect();
                let translation_cm: Vec<f64> = (0..t_count)
                    .map(|t| 100.0 * (gt[o][t].translation - poses[o][t].translation).length())
                    .collect();
                let (group, symmetry_source) = match &geometry[o].symmetry {
                    Some(g) => (g.clone(), "declared"),
                    None => (
                        symmetry::SymmetryGroup::detect(&obj.points, SYMMETRY_TOLERANCE),
                        "detected",
                    ),
                };
                let sample = symmetry::thin(&obj.points, 500);
                let tree =
                    KdTree::new(&obj.points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
                let per_frame: Vec<(f64, f64, f64)> = (0..t_count)
                    .into_par_iter()
                    .map(|t| {
                        (
                            group.rotation_error_deg(gt[o][t].rotation, poses[o][t].rotation),
                            100.0 * symmetry::add_s(&sample, &tree, &gt[o][t], &poses[o][t]),
                            100.0 * group.mssd(&sample, &gt[o][t], &poses[o][t]),
                        )
                    })
                    .collect();
                let rotation_sym_deg: Vec<f64> = per_frame.iter().map(|x| x.0).collect();
                let add_s_cm: Vec<f64> = per_frame.iter().map(|x| x.1).collect();
                let mssd_cm: Vec<f64> = per_frame.iter().map(|x| x.2).collect();
                PoseErrors {
                    symmetry: group.generators.clone(),
                    symmetry_source,
                    rotation_sym_median_deg: median(&rotation_sym_deg),
                    rotation_sym_max_deg: max(&rotation_sym_deg),
                    add_s_median_cm: median(&add_s_cm),
                    mssd_median_cm: median(&mssd_cm),
                    mssd_max_cm: max(&mssd_cm),
                    rotation_sym_deg,
                    add_s_cm,
                    mssd_cm,
                    object: obj.name.clone(),
                    rotation_median_deg: median(&rotation_deg),
                    rotation_max_deg: max(&rotation_deg),
                    tilt_median_deg: median(&tilt_deg),
                    translation_median_cm: median(&translation_cm),
                    translation_max_cm: max(&translation_cm),
                    rotation_deg,
                    tilt_deg,
                    translation_cm,
                }
            })
            .collect()
    });

    Metrics {
        human_smoothness: hs / hn.max(1) as f64,
        object_smoothness: os / on.max(1) as f64,
        non_collision,
        non_collision_per_frame,
        contact,
        contact_colliding,
        part_contact_accuracy,
        part_contact_distance,
        edges,
        pose_errors,
    }
}

/// Object motion diversity over several results for one prompt: the mean distance between the
/// same bounding-box corner in the same frame over every pair of results, metres. `None` with
/// fewer than two results.
pub fn object_diversity(problem: &Problem, results: &[Poses]) -> Option<f64> {
    if results.len() < 2 {
        return None;
    }
    let corners: Vec<[DVec3; 8]> = problem
        .objects
        .iter()
        .map(|o| box_corners(&o.points))
        .collect();
    let mut sum = 0.0;
    let mut n = 0usize;
    for a in 0..results.len() {
        for b in a + 1..results.len() {
            for (o, c) in corners.iter().enumerate() {
                for (pa, pb) in results[a][o].iter().zip(&results[b][o]) {
                    for x in c {
                        sum += (pa.apply(*x) - pb.apply(*x)).length();
                        n += 1;
                    }
                }
            }
        }
    }
    Some(sum / n.max(1) as f64)
}
