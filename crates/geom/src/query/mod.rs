//! Distance questions: closest points on meshes, signed distance, nearest neighbours, image
//! masks, and the one trait they all answer ([`DistanceQuery`], in a shape's frame or posed).

pub mod buckets;
pub mod bvh;
pub mod distance;
pub mod mask;
pub mod nearest;
pub mod ray;
pub mod sdf;
pub mod triangle;

pub use buckets::PointBuckets2;
pub use bvh::{ClosestPoint, MeshBvh};
pub use distance::{DistanceQuery, PointProjection};
pub use mask::PixelMask;
pub use nearest::{KdTree, NearestHit, Reduction, one_sided_distance, spatial_order};
pub use ray::{MeshRayCaster, RayHitInfo};
pub use sdf::{MeshSdf, SignMethod, SignReport};
pub use triangle::{Feature, closest_point_on_triangle, closest_point_on_triangle_f64};
