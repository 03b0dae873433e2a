//! Triangle meshes and point clouds, and their loaders (OBJ, glTF/GLB, PLY).

mod gltf_file;
mod obj;
mod ply;
pub mod topology;
pub mod vertex_labels;

use glam::{DVec3, Vec3};
use std::path::{Path, PathBuf};

pub use ply::{PlyData, read_ply};

/// What went wrong loading or building a mesh; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid in its format.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, with a line or element where known.
        message: String,
    },
    /// The file holds no triangles (or no vertices).
    #[error("{path}: {what}")]
    Empty {
        /// The file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "{path}: triangle {triangle} uses vertex {index}, but there are only {vertex_count} vertices"
    )]
    BadIndex {
        /// The file.
        path: PathBuf,
        /// Triangle number.
        triangle: usize,
        /// The offending index.
        index: u64,
        /// How many vertices there are.
        vertex_count: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{path}: vertex {vertex} has a non-finite coordinate {value:?}")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Vertex number.
        vertex: usize,
        /// The coordinates.
        value: [f32; 3],
    },
    /// The file uses something hoipage does not read.
    #[error("{path}: unsupported: {what}")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is unsupported.
        what: String,
    },
}

/// Per-vertex or per-face integer labels (object parts or body parts); `-1` means unlabeled.
#[derive(Debug, Clone, PartialEq)]
pub enum Labels {
    /// One label per vertex.
    PerVertex(Vec<i32>),
    /// One label per triangle.
    PerFace(Vec<i32>),
}

/// An indexed triangle mesh in metres, with optional normals, labels and named face groups.
///
/// Built only through [`TriMesh::new`], so indices are in range and coordinates finite.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    /// Optional per-vertex normals (same length as the positions).
    pub normals: Option<Vec<Vec3>>,
    /// Optional part labels.
    pub labels: Option<Labels>,
    /// Names of face groups (OBJ `o`/`g`, glTF node or mesh names).
    pub group_names: Vec<String>,
    /// For every triangle, its index into `group_names` (empty when there are no groups).
    pub face_groups: Vec<u32>,
}

impl TriMesh {
    /// Checks and builds a mesh. `source` names the file (or anything) for error messages.
    pub fn new(
        source: &Path,
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<TriMesh, MeshError> {
        if positions.is_empty() {
            return Err(MeshError::Empty {
                path: source.into(),
                what: "the mesh has no vertices".into(),
            });
        }
        if triangles.is_empty() {
            return Err(MeshError::Empty {
                path: source.into(),
                what: "the mesh has no triangles (a point cloud is not a mesh)".into(),
            });
        }
        check_finite(source, &positions)?;
        for (t, tri) in triangles.iter().enumerate() {
            for &i in tri {
                if i as usize >= positions.len() {
                    return Err(MeshError::BadIndex {
                        path: source.into(),
                        triangle: t,
                        index: i as u64,
                        vertex_count: positions.len(),
                    });
                }
            }
        }
        Ok(TriMesh {
            positions,
            triangles,
            normals: None,
            labels: None,
            group_names: Vec::new(),
            face_groups: Vec::new(),
        })
    }

    /// Loads a mesh by file extension: `.obj`, `.gltf`, `.glb` or `.ply`.
    pub fn load(path: &Path) -> Result<TriMesh, MeshError> {
        TriMesh::load_with(path, false)
    }

    /// [`TriMesh::load`], also following glTF buffer URIs that are absolute or leave the
    /// glTF's folder when `allow_outside` (refused by default: a mesh from elsewhere should
    /// not read arbitrary files).
    pub fn load_with(path: &Path, allow_outside: bool) -> Result<TriMesh, MeshError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        match ext.as_str() {
            "obj" => obj::load_obj(path),
            "gltf" | "glb" => gltf_file::load_gltf(path, allow_outside),
            "ply" => {
                let data = read_ply(path)?;
                data.into_mesh(path)
            }
            _ => Err(MeshError::Unsupported {
                path: path.into(),
                what: format!("mesh file extension {ext:?}; expected .obj, .gltf, .glb or .ply"),
            }),
        }
    }

    /// Vertex positions.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Triangles as vertex indices, counter-clockwise seen from outside for outward normals.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Area of triangle `t`.
    pub fn triangle_area(&self, t: usize) -> f32 {
        let [a, b, c] = self.triangle(t);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Scales every coordinate (e.g. 0.01 for a mesh in centimetres).
    pub fn scale(&mut self, factor: f32) {
        for p in &mut self.positions {
            *p *= factor;
        }
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.positions)
    }

    /// The label of each triangle, from per-face labels, or the majority of its vertices' labels.
    pub fn face_labels(&self) -> Option<Vec<i32>> {
        match &self.labels {
            None => None,
            Some(Labels::PerFace(l)) => Some(l.clone()),
            Some(Labels::PerVertex(l)) => Some(
                self.triangles
                    .iter()
                    .map(|t| {
                        let [a, b, c] = t.map(|i| l[i as usize]);
                        if b == c { b } else { a }
                    })
                    .collect(),
            ),
        }
    }

    /// Sets per-face labels from group names: each triangle gets the index in `parts` of its
    /// group's name, or `-1`. Returns how many triangles were labelled.
    pub fn label_faces_from_groups(&mut self, parts: &[String]) -> usize {
        let by_group: Vec<i32> = self
            .group_names
            .iter()
            .map(|g| parts.iter().position(|p| p == g).map_or(-1, |i| i as i32))
            .collect();
        let labels: Vec<i32> = if self.face_groups.is_empty() {
            vec![-1; self.triangles.len()]
        } else {
            self.face_groups
                .iter()
                .map(|&g| by_group[g as usize])
                .collect()
        };
        let n = labels.iter().filter(|&&l| l >= 0).count();
        self.labels = Some(Labels::PerFace(labels));
        n
    }
}

/// A set of points with optional normals and labels (PLY point clouds, sampled surfaces).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud {
    /// Positions, metres.
    pub positions: Vec<Vec3>,
    /// Optional normals.
    pub normals: Option<Vec<Vec3>>,
    /// Optional labels, `-1` unlabeled.
    pub labels: Option<Vec<i32>>,
}

/// Axis-aligned bounds of a point set; `(+inf, −inf)` when empty.
pub fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

/// Axis-aligned bounds of a point set in double precision; `(+inf, −inf)` when empty.
pub fn point_bounds(points: &[DVec3]) -> (DVec3, DVec3) {
    points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

fn check_finite(source: &Path, positions: &[Vec3]) -> Result<(), MeshError> {
    match positions.iter().position(|p| !p.is_finite()) {
        Some(v) => Err(MeshError::NonFinite {
            path: source.into(),
            vertex: v,
            value: positions[v].to_array(),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests;
