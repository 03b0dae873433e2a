//! Part-level contact measured on the object part's own triangles, and penetration measured as
//! depth (docs/metrics.md, "Part-level contact" and "Penetration").
//!
//! Distances go to the part's faces, not to surface samples, so they are the same on every run
//! and for every sampling of the object; the sign comes from the whole object's exact signed
//! distance, so a body vertex buried in the object is told apart from one resting on it.

use geom::{DistanceQuery, KdTree, MeshBvh, MeshSdf, Pose, TriMesh};
use glam::DVec3;
use serde::Serialize;

/// A body vertex (or an other object's point) at most this deep inside the object still counts
/// as touching it, metres: the give of skin and of a soft grip, and the tolerance of a mesh's
/// surface. Deeper points are penetration, not contact.
pub const INSIDE_TOLERANCE: f64 = 0.005;

/// What an object part is measured on.
#[derive(Debug)]
pub enum PartSurface {
    /// The part's triangles (the parts come from the mesh's groups or face labels), measured in
    /// double precision ([`MeshBvh::distance_exact`]).
    Triangles(MeshBvh),
    /// The part's labelled points (the bundle names the parts by points only): as exact as the
    /// points are dense.
    Points(KdTree<3>),
    /// The part has neither triangles nor points.
    Empty,
}

impl PartSurface {
    /// The surface of part `part` of an object with `mesh`, PAG part per triangle `face_part`
    /// (when the parts come from the mesh) and canonical `points` labelled `point_part`.
    pub fn new(
        mesh: &TriMesh,
        face_part: Option<&[i32]>,
        points: &[DVec3],
        point_part: &[i32],
        part: usize,
    ) -> PartSurface {
        if let Some(labels) = face_part {
            let triangles: Vec<[u32; 3]> = mesh
                .triangles()
                .iter()
                .zip(labels)
                .filter(|(_, l)| **l == part as i32)
                .map(|(t, _)| *t)
                .collect();
            if !triangles.is_empty() {
                return PartSurface::Triangles(MeshBvh::from_triangles(
                    mesh.positions(),
                    &triangles,
                    None,
                ));
            }
        }
        let pts: Vec<[f64; 3]> = points
            .iter()
            .zip(point_part)
            .filter(|(_, l)| **l == part as i32)
            .map(|(p, _)| p.to_array())
            .collect();
        if pts.is_empty() {
            PartSurface::Empty
        } else {
            PartSurface::Points(KdTree::new(&pts))
        }
    }

    /// `"triangles"`, `"points"` or `"none"`: what the distances were measured to.
    pub fn kind(&self) -> &'static str {
        match self {
            PartSurface::Triangles(_) => "triangles",
            PartSurface::Points(_) => "points",
            PartSurface::Empty => "none",
        }
    }

    /// Unsigned distance from `x` (object frame) to the part; infinite for an empty part.
    pub fn distance(&self, x: DVec3) -> f64 {
        match self {
            PartSurface::Triangles(b) => b.distance_exact(x),
            PartSurface::Points(k) => k.distance_to_point(x),
            PartSurface::Empty => f64::INFINITY,
        }
    }
}

/// One edge in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFrame {
    /// Contact distance: how far the body part is from a clean contact with the object part.
    /// The larger of the smallest part distance over the query points (the gap) and how much
    /// deeper than [`INSIDE_TOLERANCE`] inside the object the deepest point is (the
    /// penetration): a part resting on the surface reads its gap, a part sunk into the object
    /// reads its excess depth, however close its shallowest points are. Infinite only for an
    /// empty part.
    pub contact: f64,
    /// Depth of the deepest query point inside the object (0 when none is inside).
    pub deepest: f64,
    /// The smallest signed part distance (negative: that far from the part, inside the object).
    pub signed: f64,
}

/// The distances of query points `queries` (world) to the part `surface` of the object posed by
/// `pose`, with the object's signed distance `object` giving the sign (both in double
/// precision).
pub fn edge_frame(
    surface: &PartSurface,
    object: &MeshSdf,
    pose: &Pose,
    queries: impl IntoIterator<Item = DVec3>,
) -> EdgeFrame {
    let (mut gap, mut signed_min, mut deepest) = (f64::INFINITY, f64::INFINITY, 0.0f64);
    for y in queries {
        let x = pose.apply_inverse(y);
        let d = surface.distance(x);
        let s = object.signed_distance_exact(x);
        gap = gap.min(d);
        signed_min = signed_min.min(if s < 0.0 { -d } else { d });
        deepest = deepest.max(-s);
    }
    EdgeFrame {
        contact: gap.max(deepest - INSIDE_TOLERANCE),
        deepest,
        signed: signed_min,
    }
}

/// How deep people go into objects: pooled over every vertex of every person and frame, per
/// frame, and per body part. Depths in centimetres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Penetration {
    /// The deepest vertex over all frames, cm (0 when nothing penetrates).
    pub max_depth_cm: f64,
    /// Mean depth of the penetrating vertices, cm (0 when none).
    pub mean_depth_cm: f64,
    /// Fraction of vertices (over people and frames) inside some object.
    pub vertex_fraction: f64,
    /// Mean over frames of the mean depth over *all* vertices (0 for those outside), cm: how
    /// much of the body goes how deep, in one number.
    pub mean_depth_all_vertices_cm: f64,
    /// The deepest vertex per frame, cm.
    pub per_frame_max_depth_cm: Vec<f64>,
    /// Mean depth of the penetrating vertices per frame, cm (0 in a frame without any).
    pub per_frame_mean_depth_cm: Vec<f64>,
    /// The same per body part (parts no vertex is labelled with are left out).
    pub body_parts: Vec<BodyPartPenetration>,
}

/// Penetration of one body part, pooled over people and frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BodyPartPenetration {
    /// PAG name ("right hand"), "torso" or "unlabeled".
    pub part: String,
    /// Its label code in bundles (`pag::BodyPart::code`, 12 torso, 255 unlabeled).
    pub code: u8,
    /// Its deepest vertex, cm.
    pub max_depth_cm: f64,
    /// Mean depth of its penetrating vertices, cm (0 when none).
    pub mean_depth_cm: f64,
    /// Fraction of its vertices (over people and frames) inside some object.
    pub vertex_fraction: f64,
}

/// The name of a body-part label code.
pub fn body_part_name(code: u8) -> String {
    match pag::BodyPart::from_code(code) {
        Some(p) => p.name().to_string(),
        None if code == 12 => "torso".into(),
        None => "unlabeled".into(),
    }
}

/// Accumulates depths (metres) by body-part code.
#[derive(Debug, Clone, Default)]
pub(crate) struct DepthTally {
    /// Per code: (vertices, penetrating vertices, sum of depths, max depth).
    by_code: std::collections::BTreeMap<u8, (usize, usize, f64, f64)>,
}

impl DepthTally {
    pub(crate) fn add(&mut self, code: u8, depth: f64) {
        let e = self.by_code.entry(code).or_insert((0, 0, 0.0, 0.0));
        e.0 += 1;
        if depth > 0.0 {
            e.1 += 1;
            e.2 += depth;
            e.3 = e.3.max(depth);
        }
    }

    pub(crate) fn merge(&mut self, other: &DepthTally) {
        for (code, o) in &other.by_code {
            let e = self.by_code.entry(*code).or_insert((0, 0, 0.0, 0.0));
            e.0 += o.0;
            e.1 += o.1;
            e.2 += o.2;
            e.3 = e.3.max(o.3);
        }
    }

    fn totals(&self) -> (usize, usize, f64, f64) {
        self.by_code.values().fold((0, 0, 0.0, 0.0), |a, e| {
            (a.0 + e.0, a.1 + e.1, a.2 + e.2, a.3.max(e.3))
        })
    }

    /// The summary, with the per-frame maxima and means over the penetrating vertices (metres),
    /// and the mean over frames of the all-vertex mean depth, given by the caller.
    pub(crate) fn summary(
        &self,
        per_frame_max: Vec<f64>,
        per_frame_mean: Vec<f64>,
        mean_all: f64,
    ) -> Penetration {
        let (n, k, sum, max) = self.totals();
        let mean = |k: usize, sum: f64| if k == 0 { 0.0 } else { 100.0 * sum / k as f64 };
        Penetration {
            max_depth_cm: 100.0 * max,
            mean_depth_cm: mean(k, sum),
            vertex_fraction: k as f64 / n.max(1) as f64,
            mean_depth_all_vertices_cm: 100.0 * mean_all,
            per_frame_max_depth_cm: per_frame_max.into_iter().map(|d| 100.0 * d).collect(),
            per_frame_mean_depth_cm: per_frame_mean.into_iter().map(|d| 100.0 * d).collect(),
            body_parts: self
                .by_code
                .iter()
                .map(|(code, e)| BodyPartPenetration {
                    part: body_part_name(*code),
                    code: *code,
                    max_depth_cm: 100.0 * e.3,
                    mean_depth_cm: mean(e.1, e.2),
                    vertex_fraction: e.1 as f64 / e.0.max(1) as f64,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A 20 cm cube whose top face is the part "lid" (label 1) and the rest "body" (0).
    fn lidded_box() -> (TriMesh, Vec<i32>) {
        let mesh = geom::shapes::box_mesh(Vec3::ZERO, Vec3::splat(0.1), 3);
        let labels = mesh
            .triangles()
            .iter()
            .map(|t| {
                let top = t.iter().all(|&v| mesh.positions()[v as usize].y > 0.099);
                i32::from(top)
            })
            .collect();
        (mesh, labels)
    }

    /// Distance to the lid, the square |x|, |z| ≤ 0.1 at y = 0.1, by hand.
    fn distance_to_lid(x: DVec3) -> f64 {
        // The mesh holds 0.1 in single precision.
        let h = f64::from(0.1f32);
        let dx = (x.x.abs() - h).max(0.0);
        let dz = (x.z.abs() - h).max(0.0);
        DVec3::new(dx, x.y - h, dz).length()
    }

    #[test]
    fn part_distances_are_to_the_part_s_triangles_as_computed_by_hand() {
        let (mesh, labels) = lidded_box();
        let surface = PartSurface::new(&mesh, Some(&labels), &[], &[], 1);
        assert_eq!(surface.kind(), "triangles");
        let mut rng = geom::Rng::new(3);
        for _ in 0..300 {
            let x = DVec3::new(
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.3, 0.3),
            );
            let want = distance_to_lid(x);
            let got = surface.distance(x);
            // Double precision: to 1e-12, not single precision's 1e-7.
            assert!((got - want).abs() < 1e-12, "{x}: {got} vs {want}");
        }
    }

    #[test]
    fn a_buried_point_is_penetration_and_a_resting_one_is_contact() {
        let (mesh, labels) = lidded_box();
        let surface = PartSurface::new(&mesh, Some(&labels), &[], &[], 1);
        let sdf = MeshSdf::new(&mesh);
        let pose = Pose {
            rotation: geom::rigid::exp(DVec3::new(0.2, 0.5, -0.1)),
            translation: DVec3::new(0.3, 1.0, 2.0),
        };
        let world = |x: DVec3| pose.apply(x);
        // 2 mm above the lid: touching.
        let resting = edge_frame(&surface, &sdf, &pose, [world(DVec3::new(0.0, 0.102, 0.0))]);
        assert!((resting.contact - 0.002).abs() < 1e-6, "{resting:?}");
        assert!((resting.signed - 0.002).abs() < 1e-6);
        // 3 mm under the lid: inside within the tolerance, still touching.
        let pressed = edge_frame(&surface, &sdf, &pose, [world(DVec3::new(0.0, 0.097, 0.0))]);
        assert!((pressed.contact - 0.003).abs() < 1e-6, "{pressed:?}");
        assert!((pressed.signed + 0.003).abs() < 1e-6);
        // 3 cm under the lid: buried; 3 cm from the lid.
        let buried = edge_frame(&surface, &sdf, &pose, [world(DVec3::new(0.0, 0.07, 0.0))]);
        assert!((buried.contact - 0.03).abs() < 1e-6, "{buried:?}");
        assert!((buried.deepest - 0.03).abs() < 1e-6);
        assert!((buried.signed + 0.03).abs() < 1e-6);
        // A hand sunk 3 cm with its back 4 mm above the lid: not a contact but a penetration,
        // 2.5 cm beyond the tolerance, however close its back is to the lid.
        let sunk = edge_frame(
            &surface,
            &sdf,
            &pose,
            [
                world(DVec3::new(0.0, 0.07, 0.0)),
                world(DVec3::new(0.05, 0.104, 0.0)),
            ],
        );
        assert!((sunk.contact - 0.025).abs() < 1e-6, "{sunk:?}");
        assert!((sunk.signed + 0.03).abs() < 1e-6);
        // The same hand 4 mm deep: within the tolerance, its gap counts.
        let pressed_flat = edge_frame(
            &surface,
            &sdf,
            &pose,
            [
                world(DVec3::new(0.0, 0.096, 0.0)),
                world(DVec3::new(0.05, 0.104, 0.0)),
            ],
        );
        assert!(
            (pressed_flat.contact - 0.004).abs() < 1e-6,
            "{pressed_flat:?}"
        );
    }

    #[test]
    fn parts_known_by_points_only_fall_back_to_the_points_and_say_so() {
        let (mesh, _) = lidded_box();
        let pts = vec![DVec3::new(0.0, 0.1, 0.0), DVec3::new(0.0, -0.1, 0.0)];
        let surface = PartSurface::new(&mesh, None, &pts, &[1, 0], 1);
        assert_eq!(surface.kind(), "points");
        assert!((surface.distance(DVec3::new(0.0, 0.2, 0.0)) - 0.1).abs() < 1e-12);
        let none = PartSurface::new(&mesh, None, &pts, &[0, 0], 1);
        assert_eq!(none.kind(), "none");
        assert_eq!(none.distance(DVec3::ZERO), f64::INFINITY);
    }

    #[test]
    fn depth_tallies_pool_parts_and_keep_maxima() {
        let mut a = DepthTally::default();
        a.add(0, 0.0);
        a.add(0, 0.02);
        a.add(1, 0.0);
        let mut b = DepthTally::default();
        b.add(0, 0.04);
        b.add(12, 0.0);
        a.merge(&b);
        let p = a.summary(vec![0.02, 0.04], vec![0.02, 0.03], 0.01);
        assert!((p.max_depth_cm - 4.0).abs() < 1e-12);
        assert!((p.mean_depth_cm - 3.0).abs() < 1e-12);
        assert!((p.vertex_fraction - 0.4).abs() < 1e-12);
        assert_eq!(p.per_frame_max_depth_cm, vec![2.0, 4.0]);
        assert_eq!(p.per_frame_mean_depth_cm, vec![2.0, 3.0]);
        let names: Vec<&str> = p.body_parts.iter().map(|b| b.part.as_str()).collect();
        assert_eq!(names, ["left hand", "right hand", "torso"]);
        assert!((p.body_parts[0].vertex_fraction - 2.0 / 3.0).abs() < 1e-12);
    }
}
