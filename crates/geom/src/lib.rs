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
pub use grid::{DistanceGrid, Outside};
pub use mesh::{Labels, MeshError, PointCloud, TriMesh};
pub use query::{ClosestPoint, KdTree, MeshBvh, MeshSdf, SignMethod};
pub use rigid::{Pose, Poses, Similarity};
pub use rng::Rng;
pub use sample::{SurfaceSample, sample_surface, sample_surface_even};
