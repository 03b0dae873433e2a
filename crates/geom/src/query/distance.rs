//! One question asked of every shape: how far is this point, and what is the closest point?
//! In the shape's own frame, or posed: with the shape placed in the world by a rigid
//! [`Pose`], so callers never write the frame change by hand (the shape of parry's
//! `PointQuery`, with `_posed` for its `_with_iso` variants).

use super::bvh::MeshBvh;
use super::nearest::KdTree;
use super::sdf::MeshSdf;
use crate::rigid::Pose;
use glam::{DVec3, Vec3};

/// The closest point of a shape to a query point, and the distance to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointProjection {
    /// The closest point on the shape (in the frame the query was asked in).
    pub point: DVec3,
    /// Distance from the query to `point`; negative when the query is inside a shape that has
    /// an inside (a closed mesh's signed distance), never for points and open surfaces.
    pub distance: f64,
}

impl PointProjection {
    /// Whether the query was inside the shape.
    pub fn is_inside(&self) -> bool {
        self.distance < 0.0
    }
}

/// Distance and closest-point queries on a shape, in its frame or placed by a pose.
pub trait DistanceQuery {
    /// The closest point of the shape to `p` (shape frame); `None` for an empty shape.
    fn project_point(&self, p: DVec3) -> Option<PointProjection>;

    /// Distance from `p` (shape frame) to the shape, signed where the shape has an inside;
    /// infinite for an empty shape.
    fn distance_to_point(&self, p: DVec3) -> f64 {
        self.project_point(p).map_or(f64::INFINITY, |h| h.distance)
    }

    /// [`DistanceQuery::project_point`] with the shape placed in the world by `pose` and `p`
    /// given in the world; the closest point comes back in the world.
    fn project_point_posed(&self, pose: &Pose, p: DVec3) -> Option<PointProjection> {
        self.project_point(pose.apply_inverse(p))
            .map(|h| PointProjection {
                point: pose.apply(h.point),
                ..h
            })
    }

    /// [`DistanceQuery::distance_to_point`] with the shape placed in the world by `pose`.
    fn distance_to_point_posed(&self, pose: &Pose, p: DVec3) -> f64 {
        self.distance_to_point(pose.apply_inverse(p))
    }
}

/// Points: the nearest point, unsigned.
impl DistanceQuery for KdTree<3> {
    fn project_point(&self, p: DVec3) -> Option<PointProjection> {
        self.closest(p).map(|h| PointProjection {
            point: h.position(),
            distance: h.distance_squared.sqrt(),
        })
    }
}

/// A triangle surface: the closest point on its faces, unsigned (single precision inside).
impl DistanceQuery for MeshBvh {
    fn project_point(&self, p: DVec3) -> Option<PointProjection> {
        if self.triangle_count() == 0 {
            return None;
        }
        let hit = self.closest_point(p.as_vec3());
        Some(PointProjection {
            point: hit.point.as_dvec3(),
            distance: hit.distance() as f64,
        })
    }
}

/// A closed mesh: the closest point on its surface, signed (negative inside; single precision
/// inside, as [`MeshSdf::signed_distance`]).
impl DistanceQuery for MeshSdf {
    fn project_point(&self, p: DVec3) -> Option<PointProjection> {
        let (d, hit) = self.query(Vec3::new(p.x as f32, p.y as f32, p.z as f32));
        Some(PointProjection {
            point: hit.point.as_dvec3(),
            distance: d as f64,
        })
    }

    fn distance_to_point(&self, p: DVec3) -> f64 {
        self.signed_distance(Vec3::new(p.x as f32, p.y as f32, p.z as f32)) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    fn pose() -> Pose {
        Pose {
            rotation: crate::rigid::exp(DVec3::new(0.3, -0.7, 0.2)),
            translation: DVec3::new(0.4, -0.1, 2.0),
        }
    }

    #[test]
    fn posed_queries_equal_the_frame_change_done_by_hand() {
        let mesh = shapes::box_mesh(Vec3::ZERO, Vec3::new(0.2, 0.1, 0.3), 4);
        let sdf = MeshSdf::new(&mesh);
        let bvh = MeshBvh::new(&mesh);
        let samples: Vec<[f64; 3]> = mesh
            .positions()
            .iter()
            .map(|v| v.as_dvec3().to_array())
            .collect();
        let tree = KdTree::<3>::new(&samples);
        let pose = pose();
        let shapes: [&dyn DistanceQuery; 3] = [&sdf, &bvh, &tree];
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..200 {
            let world = pose.translation
                + DVec3::new(
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.4, 0.4),
                );
            let local = pose.rotation.transpose() * (world - pose.translation);
            for shape in shapes {
                let posed = shape.project_point_posed(&pose, world).unwrap();
                let by_hand = shape.project_point(local).unwrap();
                assert_eq!(posed.distance, by_hand.distance);
                assert_eq!(
                    shape.distance_to_point_posed(&pose, world),
                    by_hand.distance
                );
                assert!((posed.point - pose.apply(by_hand.point)).length() < 1e-12);
                // The closest point is as far from the query as the distance says.
                let gap = (posed.point - world).length();
                assert!(
                    (gap - by_hand.distance.abs()).abs() < 1e-5,
                    "{gap} vs {}",
                    by_hand.distance
                );
            }
        }
    }

    #[test]
    fn a_closed_mesh_is_signed_and_points_are_not() {
        let mesh = shapes::box_mesh(Vec3::ZERO, Vec3::splat(0.1), 4);
        let sdf = MeshSdf::new(&mesh);
        let bvh = MeshBvh::new(&mesh);
        let centre = DVec3::ZERO;
        let inside = sdf.project_point(centre).unwrap();
        assert!(inside.is_inside());
        assert!((inside.distance + 0.1).abs() < 1e-6, "{}", inside.distance);
        let unsigned = bvh.project_point(centre).unwrap();
        assert!((unsigned.distance - 0.1).abs() < 1e-6);
        assert!(!unsigned.is_inside());
        let empty = KdTree::<3>::new(&[]);
        assert!(empty.project_point(centre).is_none());
        assert_eq!(empty.distance_to_point(centre), f64::INFINITY);
    }
}
