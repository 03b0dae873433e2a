//! The paper's evaluation metrics (HOI-PAGE §4 "Evaluation Metrics", appendix "Part-level Contact
//! Metrics") and pose errors against ground truth. Definitions, formulas and the choices made
//! where the paper is ambiguous: `docs/metrics.md`.
//!
//! Everything is computed from a [`Problem`] (objects, people, contact edges, as the optimiser
//! saw them), each object's mesh and part labels, and object poses; lengths in metres (depths
//! and pose errors in centimetres, as the tables print them), angles in degrees. Every setting
//! that moves a number is recorded in [`Metrics::settings`].

pub mod contact;
pub mod pose;
pub mod smoothness;
pub mod symmetry;

pub use contact::{INSIDE_TOLERANCE, PartSurface, Penetration};
pub use pose::{PassRate, PoseErrors};
pub use smoothness::Smoothness;

use contact::{DepthTally, edge_frame};
use geom::{MeshSdf, TriMesh};
use glam::{DMat3, DVec3};
use optim::Poses;
use optim::problem::{ContactOther, Problem};
use rayon::prelude::*;
use serde::Serialize;
use smoothness::SmoothnessSums;

/// Contact thresholds of the part-level contact accuracy, metres.
pub const PART_CONTACT_THRESHOLDS: [f64; 3] = [0.01, 0.03, 0.05];
/// A frame is "in contact" when some body vertex is this close to an object (our reading of the
/// paper's contact score; `docs/metrics.md`).
pub const CONTACT_DISTANCE: f64 = 0.01;

/// Every metric of one result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean distance of body vertices from the midpoint of their neighbours in time, metres
    /// (the paper's measure; it depends on the frame rate).
    pub human_smoothness: f64,
    /// The same for the 8 corners of every object's bounding box, metres.
    pub object_smoothness: f64,
    /// Mean acceleration magnitude of body vertices, m/s².
    pub human_acceleration: f64,
    /// Mean jerk magnitude of body vertices, m/s³.
    pub human_jerk: f64,
    /// Mean acceleration magnitude of the objects' box corners, m/s².
    pub object_acceleration: f64,
    /// Mean jerk magnitude of the objects' box corners, m/s³.
    pub object_jerk: f64,
    /// Mean over frames and people of the fraction of body vertices outside every object.
    pub non_collision: f64,
    /// The same per frame (mean over people).
    pub non_collision_per_frame: Vec<f64>,
    /// How deep body vertices go into objects.
    pub penetration: Penetration,
    /// Fraction of frames in which some body vertex is within 1 cm of (or inside) an object.
    pub contact: f64,
    /// Fraction of frames in which some body vertex is inside an object (the paper's words
    /// taken literally).
    pub contact_colliding: f64,
    /// Part-level contact accuracy at 1, 3 and 5 cm, on the contact distance (penetration
    /// beyond [`INSIDE_TOLERANCE`] counts as distance).
    pub part_contact_accuracy: [f64; 3],
    /// Mean part-level contact distance, metres.
    pub part_contact_distance: f64,
    /// Each PAG edge: its name and per-frame distances.
    pub edges: Vec<EdgeDistances>,
    /// Pose errors per object, when ground truth is known.
    pub pose_errors: Option<Vec<PoseErrors>>,
    /// Every setting that moves a number above.
    pub settings: MetricSettings,
}

/// One edge's part-level distances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EdgeDistances {
    /// "suitcase, handle – person 1, right hand".
    pub name: String,
    /// Whether the edge is continuous (every frame counts) or not (its closest frame counts).
    pub continuous: bool,
    /// What the object part's distances are measured to: `"triangles"` (exact) or `"points"`
    /// (the bundle names the part by labelled points only).
    pub part_surface: &'static str,
    /// What is measured from: `"vertices"` (a body part's) or `"points"` (the other object's
    /// part points, for an object–object edge).
    pub other_surface: &'static str,
    /// Contact distance per frame, metres ([`contact::EdgeFrame::contact`]).
    pub per_frame: Vec<f64>,
    /// Smallest signed distance per frame, metres (negative: inside the object).
    pub per_frame_signed: Vec<f64>,
    /// This edge's contact accuracy at 1, 3 and 5 cm, over its samples (every frame of a
    /// continuous edge, the closest frame of another).
    pub accuracy: [f64; 3],
}

/// The settings behind the numbers, recorded with them so that anyone can recompute them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricSettings {
    /// The hoipage version that computed them.
    pub version: &'static str,
    /// Frames per second (acceleration and jerk).
    pub fps: f64,
    /// The frame-level contact distance, metres.
    pub contact_distance_m: f64,
    /// The part-level contact accuracy thresholds, metres.
    pub part_contact_thresholds_m: [f64; 3],
    /// How deep inside an object a point still counts as touching, metres.
    pub inside_tolerance_m: f64,
    /// Object surfaces for non-collision and penetration: `"mesh signed distance"`.
    pub collision_surface: &'static str,
    /// Points the point-based pose errors use (an even subset of the canonical points).
    pub pose_error_points: usize,
    /// Points the diameter is measured over.
    pub diameter_points: usize,
    /// Pass-rate thresholds, (degrees, centimetres).
    pub pass_thresholds: [(f64, f64); 3],
    /// Symmetry detection tolerance beyond the points' spacing, metres.
    pub symmetry_tolerance_m: f64,
    /// Sampling step of continuous symmetries, degrees.
    pub revolution_step_deg: f64,
}

/// What the metrics need of each object besides the problem: its mesh (for exact signed
/// distances and part surfaces), which part each triangle belongs to, its canonical up axis
/// and its symmetries.
pub struct ObjectGeometry<'a> {
    /// The mesh in canonical coordinates (metres).
    pub mesh: &'a TriMesh,
    /// PAG part index per triangle of `mesh` (`-1` unlabeled), when the parts come from the
    /// mesh; `None`: the parts are known by labelled points only.
    pub face_part: Option<&'a [i32]>,
    /// Canonical up axis.
    pub up: DVec3,
    /// The symmetries the bundle declares (`None`: detected from the object's points).
    pub symmetry: Option<symmetry::SymmetryGroup>,
}

/// Closest-point tolerance of symmetry detection beyond the points' own spacing, metres.
pub const SYMMETRY_TOLERANCE: f64 = 0.002;

pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

pub(crate) fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

/// The 8 corners of the bounding box of `points`.
fn box_corners(points: &[DVec3]) -> [DVec3; 8] {
    let (lo, hi) = geom::mesh::point_bounds(points);
    std::array::from_fn(|i| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// Geodesic angle between two rotations, degrees.
pub fn rotation_angle_deg(a: DMat3, b: DMat3) -> f64 {
    let m = a.transpose() * b;
    ((m.x_axis.x + m.y_axis.y + m.z_axis.z - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// An edge's part-level samples: every frame of a continuous edge, the closest frame of another.
fn edge_samples(per_frame: &[f64], continuous: bool) -> Vec<f64> {
    if continuous {
        per_frame.to_vec()
    } else {
        vec![per_frame.iter().copied().fold(f64::INFINITY, f64::min)]
    }
}

/// The fraction of `samples` below each of [`PART_CONTACT_THRESHOLDS`].
fn accuracy(samples: &[f64]) -> [f64; 3] {
    let n = samples.len().max(1) as f64;
    PART_CONTACT_THRESHOLDS.map(|tau| samples.iter().filter(|&&d| d < tau).count() as f64 / n)
}

/// The symmetry group the pose errors of an object with canonical `points` use: the declared
/// one, or the one detected from the points; and which (`"declared"` or `"detected"`).
pub fn symmetry_group(
    points: &[DVec3],
    declared: Option<&symmetry::SymmetryGroup>,
) -> (symmetry::SymmetryGroup, &'static str) {
    match declared {
        Some(g) => (g.clone(), "declared"),
        None => (
            symmetry::SymmetryGroup::detect(points, SYMMETRY_TOLERANCE),
            "detected",
        ),
    }
}

/// Evaluates `poses` on `problem` at `fps` frames per second; `truth` adds pose errors.
pub fn evaluate(
    problem: &Problem,
    geometry: &[ObjectGeometry<'_>],
    poses: &Poses,
    truth: Option<&Poses>,
    fps: f64,
) -> Metrics {
    let t_count = problem.frame_count;
    // Smoothness.
    let mut human_sums = SmoothnessSums::default();
    for h in &problem.humans {
        let series: Vec<Vec<DVec3>> = (0..t_count).map(|t| h.frame(t).to_vec()).collect();
        human_sums.add(&series);
    }
    let mut object_sums = SmoothnessSums::default();
    for (o, ps) in problem.objects.iter().zip(poses) {
        let c = box_corners(&o.points);
        let series: Vec<Vec<DVec3>> = ps
            .iter()
            .map(|p| c.iter().map(|&x| p.apply(x)).collect())
            .collect();
        object_sums.add(&series);
    }
    let (human, object) = (human_sums.at(fps), object_sums.at(fps));

    // Collision, penetration and contact from exact signed distances to the meshes.
    let sdfs: Vec<(MeshSdf, DVec3, DVec3)> = geometry
        .iter()
        .map(|g| {
            let (lo, hi) = g.mesh.bounds();
            (MeshSdf::new(g.mesh), lo.as_dvec3(), hi.as_dvec3())
        })
        .collect();
    struct FrameCollision {
        /// Fraction of vertices outside every object, per person.
        fractions: Vec<f64>,
        /// Closest signed distance over people and objects.
        closest: f64,
        /// Depths by body part.
        depths: DepthTally,
        /// Deepest vertex.
        max_depth: f64,
        /// Mean depth over every vertex of every person.
        mean_depth: f64,
        /// Mean depth over the penetrating vertices.
        mean_penetrating: f64,
    }
    let per_frame: Vec<FrameCollision> = (0..t_count)
        .into_par_iter()
        .map(|t| {
            let mut f = FrameCollision {
                fractions: Vec::new(),
                closest: f64::INFINITY,
                depths: DepthTally::default(),
                max_depth: 0.0,
                mean_depth: 0.0,
                mean_penetrating: 0.0,
            };
            let (mut depth_sum, mut vertex_count, mut penetrating) = (0.0, 0usize, 0usize);
            for h in &problem.humans {
                let verts = h.frame(t);
                let mut outside = 0usize;
                for (i, v) in verts.iter().enumerate() {
                    let mut depth = 0.0f64;
                    for (o, (sdf, lo, hi)) in sdfs.iter().enumerate() {
                        let x = poses[o][t].apply_inverse(*v);
                        // outside the box grown by the contact distance: no query needed
                        let margin = DVec3::splat(CONTACT_DISTANCE);
                        if x.cmplt(*lo - margin).any() || x.cmpgt(*hi + margin).any() {
                            continue;
                        }
                        let d = sdf.signed_distance_exact(x);
                        f.closest = f.closest.min(d);
                        depth = depth.max(-d);
                    }
                    if depth > 0.0 {
                        f.max_depth = f.max_depth.max(depth);
                        depth_sum += depth;
                        penetrating += 1;
                    } else {
                        outside += 1;
                    }
                    f.depths
                        .add(h.part_labels.get(i).copied().unwrap_or(255), depth.max(0.0));
                    vertex_count += 1;
                }
                f.fractions.push(outside as f64 / verts.len().max(1) as f64);
            }
            f.mean_depth = depth_sum / vertex_count.max(1) as f64;
            if penetrating > 0 {
                f.mean_penetrating = depth_sum / penetrating as f64;
            }
            f
        })
        .collect();
    let nc: Vec<f64> = per_frame
        .iter()
        .flat_map(|f| f.fractions.iter().copied())
        .collect();
    let non_collision = nc.iter().sum::<f64>() / nc.len().max(1) as f64;
    let non_collision_per_frame = per_frame
        .iter()
        .map(|f| f.fractions.iter().sum::<f64>() / f.fractions.len().max(1) as f64)
        .collect();
    let frames = t_count.max(1) as f64;
    let contact = per_frame
        .iter()
        .filter(|f| f.closest < CONTACT_DISTANCE)
        .count() as f64
        / frames;
    let contact_colliding = per_frame.iter().filter(|f| f.closest < 0.0).count() as f64 / frames;
    let mut depths = DepthTally::default();
    for f in &per_frame {
        depths.merge(&f.depths);
    }
    let penetration = depths.summary(
        per_frame.iter().map(|f| f.max_depth).collect(),
        per_frame.iter().map(|f| f.mean_penetrating).collect(),
        per_frame.iter().map(|f| f.mean_depth).sum::<f64>() / frames,
    );

    // Part-level contact, on the object part's triangles.
    let edges: Vec<EdgeDistances> = problem
        .edges
        .iter()
        .map(|e| {
            let obj = &problem.objects[e.object];
            let g = &geometry[e.object];
            let surface =
                PartSurface::new(g.mesh, g.face_part, &obj.points, &obj.point_part, e.part);
            let sdf = &sdfs[e.object].0;
            let (other_name, other_surface, frames): (
                String,
                &'static str,
                Vec<contact::EdgeFrame>,
            ) = match e.other {
                ContactOther::Body { human, part } => {
                    let h = &problem.humans[human];
                    let idx = h.part_vertices(part);
                    let d = (0..t_count)
                        .into_par_iter()
                        .map(|t| {
                            let verts = h.frame(t);
                            edge_frame(
                                &surface,
                                sdf,
                                &poses[e.object][t],
                                idx.iter().map(|&i| verts[i as usize]),
                            )
                        })
                        .collect();
                    (format!("{}, {}", h.name, part.name()), "vertices", d)
                }
                ContactOther::ObjectPart { object, part } => {
                    let other = &problem.objects[object];
                    let pts = other.part_points(part);
                    let d = (0..t_count)
                        .into_par_iter()
                        .map(|t| {
                            let q = &poses[object][t];
                            edge_frame(
                                &surface,
                                sdf,
                                &poses[e.object][t],
                                pts.iter().map(|&y| q.apply(y)),
                            )
                        })
                        .collect();
                    (
                        format!("{}, {}", other.name, other.parts[part]),
                        "points",
                        d,
                    )
                }
            };
            let per_frame: Vec<f64> = frames.iter().map(|f| f.contact).collect();
            let own = edge_samples(&per_frame, e.is_continuous);
            EdgeDistances {
                name: format!("{}, {} – {}", obj.name, obj.parts[e.part], other_name),
                continuous: e.is_continuous,
                part_surface: surface.kind(),
                other_surface,
                accuracy: accuracy(&own),
                per_frame,
                per_frame_signed: frames.iter().map(|f| f.signed).collect(),
            }
        })
        .collect();
    let samples: Vec<f64> = edges
        .iter()
        .flat_map(|e| edge_samples(&e.per_frame, e.continuous))
        .collect();
    let part_contact_accuracy = accuracy(&samples);
    let part_contact_distance = samples.iter().sum::<f64>() / samples.len().max(1) as f64;

    let pose_errors = truth.map(|gt| {
        problem
            .objects
            .iter()
            .enumerate()
            .map(|(o, obj)| {
                let (group, source) = symmetry_group(&obj.points, geometry[o].symmetry.as_ref());
                pose::pose_errors(
                    &obj.name,
                    &obj.points,
                    geometry[o].up,
                    &group,
                    source,
                    &problem.cameras,
                    &poses[o],
                    &gt[o],
                )
            })
            .collect()
    });

    Metrics {
        human_smoothness: human.midpoint_m,
        object_smoothness: object.midpoint_m,
        human_acceleration: human.acceleration,
        human_jerk: human.jerk,
        object_acceleration: object.acceleration,
        object_jerk: object.jerk,
        non_collision,
        non_collision_per_frame,
        penetration,
        contact,
        contact_colliding,
        part_contact_accuracy,
        part_contact_distance,
        edges,
        pose_errors,
        settings: MetricSettings {
            version: env!("CARGO_PKG_VERSION"),
            fps,
            contact_distance_m: CONTACT_DISTANCE,
            part_contact_thresholds_m: PART_CONTACT_THRESHOLDS,
            inside_tolerance_m: INSIDE_TOLERANCE,
            collision_surface: "mesh signed distance",
            pose_error_points: pose::POSE_ERROR_POINTS,
            diameter_points: pose::DIAMETER_POINTS,
            pass_thresholds: pose::PASS_THRESHOLDS,
            symmetry_tolerance_m: SYMMETRY_TOLERANCE,
            revolution_step_deg: symmetry::REVOLUTION_STEP_DEG,
        },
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
