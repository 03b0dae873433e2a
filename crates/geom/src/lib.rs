//! Geometry for hoipage: every loss term and metric is a distance query, and they all live here.
//!
//! - [`mesh`]: the triangle-mesh type, its loaders (OBJ, glTF/GLB, PLY) and topology checks;
//! - [`sample`]: deterministic area-weighted and blue-noise surface sampling;
//! - [`query`]: BVH closest point, signed distance (pseudo-normals or winding numbers), k-d tree
//!   nearest neighbours;
//! - [`grid`]: precomputed signed and unsigned distance grids with exact trilinear gradients;
//! - [`principal`]: principal axes and extents of point sets;
//! - [`rigid`]: rotations, rigid poses and similarities, and their row-major 4×4 layout;
//! - [`camera`]: the pinhole camera, projection Jacobians and back-projection;
//! - [`mod@file`]: reading input files safely (regular files only, paths that stay in their folder).
//!
//! Lengths are metres. Mesh data is f32; query results that feed gradients are f64.
//!
//! ```
//! use geom::shapes::box_mesh;
//! use geom::{KdTree, MeshBvh, MeshSdf};
//! use glam::{DVec3, Vec3};
//!
//! // A 20 cm cube: the closest surface point, the signed distance (negative inside) and the
//! // nearest of a few points.
//! let cube = box_mesh(Vec3::ZERO, Vec3::splat(0.1), 4);
//! let hit = MeshBvh::new(&cube).closest_point(Vec3::new(0.3, 0.0, 0.0));
//! assert!((hit.point - Vec3::new(0.1, 0.0, 0.0)).length() < 1e-6);
//! assert!((MeshSdf::new(&cube).signed_distance(Vec3::ZERO) + 0.1).abs() < 1e-6);
//! let tree = KdTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
//! let near = tree.closest(DVec3::new(0.9, 0.0, 0.0)).expect("two points");
//! assert_eq!(near.index, 1);
//! assert!((near.distance_squared - 0.01).abs() < 1e-12);
//! ```

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod camera;
pub mod file;
pub mod grid;
pub mod mesh;
pub mod principal;
pub mod query;
pub mod rigid;
pub mod rng;
pub mod sample;
pub mod shapes;

pub use camera::PinholeCamera;
pub use grid::{DistanceGrid, Outside, RayExit, RayPass};
pub use mesh::{Labels, MeshError, PointCloud, TriMesh};
pub use query::{
    ClosestPoint, DistanceQuery, KdTree, MeshBvh, MeshSdf, PointProjection, SignMethod,
};
pub use rigid::{Pose, Poses, Similarity};
pub use rng::Rng;
pub use sample::{SurfaceSample, sample_surface, sample_surface_even};
