//! Part labels given per vertex of a mesh file (PHOSA's `{"part": [vertex, …]}` layout, common
//! in HOI datasets), turned into labels of the loaded mesh's triangles.
//!
//! A loader may reorder or split a file's vertices (an OBJ vertex with two normals becomes two),
//! so the loaded vertices are matched to the file's by position.

use super::{MeshError, TriMesh};
use crate::query::KdTree;
use glam::Vec3;
use std::path::Path;

/// The vertex positions of a mesh file in the file's own order: an OBJ's `v` lines, a PLY's
/// vertex element. glTF is refused: its vertices are per primitive, with no one file order.
pub fn file_vertex_positions(path: &Path) -> Result<Vec<Vec3>, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "obj" => {
            let bytes = crate::file::read(path).map_err(|source| MeshError::Io {
                path: path.into(),
                source,
            })?;
            let text = String::from_utf8_lossy(&bytes);
            let mut positions = Vec::new();
            for (n, line) in text.lines().enumerate() {
                let mut fields = line.split_whitespace();
                if fields.next() != Some("v") {
                    continue;
                }
                let xyz: Vec<f32> = fields.take(3).filter_map(|f| f.parse().ok()).collect();
                if xyz.len() != 3 {
                    return Err(MeshError::Parse {
                        path: path.into(),
                        message: format!("line {}: a `v` line without three numbers", n + 1),
                    });
                }
                positions.push(Vec3::new(xyz[0], xyz[1], xyz[2]));
            }
            Ok(positions)
        }
        "ply" => Ok(TriMesh::load(path)?.positions().to_vec()),
        _ => Err(MeshError::Parse {
            path: path.into(),
            message: "per-vertex part labels need an OBJ or PLY mesh, whose vertices have one \
                      order in the file; label a glTF by node names or per face"
                .into(),
        }),
    }
}

/// Face labels made from per-vertex labels, and what had to be decided on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct FacesFromVertexLabels {
    /// One label per triangle of the mesh, `-1` unlabeled.
    pub faces: Vec<i32>,
    /// Triangles with no majority label (three vertices of three labels): they take the
    /// smallest label among the leaders that is not `-1`.
    pub tied_faces: usize,
    /// Loaded vertices at a position where file vertices of different labels coincide (parts
    /// that touch, seams labelled apart): their faces take the label the other corners share.
    pub conflicting_vertices: usize,
}

/// Labels `mesh`'s triangles from `labels`, one per vertex of `file_positions` (the file's
/// order, [`file_vertex_positions`]): each loaded vertex carries the labels of the file
/// vertices at its position, each triangle the label most of its three corners carry. `mesh` must be in the
/// file's coordinates (before any scale).
pub fn faces_from_vertex_labels(
    mesh: &TriMesh,
    file_positions: &[Vec3],
    labels: &[i32],
) -> Result<FacesFromVertexLabels, String> {
    if file_positions.len() != labels.len() {
        return Err(format!(
            "{} labels for {} vertices",
            labels.len(),
            file_positions.len()
        ));
    }
    let (lo, hi) = super::bounds(file_positions);
    let tolerance = (1e-5 * (hi - lo).length() as f64).max(1e-9);
    let tree = KdTree::new(
        &file_positions
            .iter()
            .map(|p| p.as_dvec3().to_array())
            .collect::<Vec<_>>(),
    );
    // Each loaded vertex's candidate labels: those of every file vertex at its position (more
    // than one where parts touch and their vertices coincide).
    let mut conflicting_vertices = 0;
    let mut candidates: Vec<Vec<i32>> = Vec::with_capacity(mesh.positions().len());
    for (i, p) in mesh.positions().iter().enumerate() {
        let near = tree.k_nearest(&p.as_dvec3().to_array(), 8);
        let mut here: Vec<i32> = near
            .iter()
            .filter(|(_, d2)| d2.sqrt() <= tolerance)
            .map(|(j, _)| labels[*j])
            .collect();
        if here.is_empty() {
            return Err(format!(
                "loaded vertex {i} at ({}, {}, {}) is no vertex of the file",
                p.x, p.y, p.z
            ));
        }
        here.sort_unstable();
        here.dedup();
        if here.len() > 1 {
            conflicting_vertices += 1;
        }
        candidates.push(here);
    }
    // A face takes the label most of its corners can carry: the majority of its vertices'
    // labels, and at coincident vertices the part the face's other corners belong to.
    let mut tied_faces = 0;
    let faces = mesh
        .triangles()
        .iter()
        .map(|t| {
            let mut counts: Vec<(i32, usize)> = Vec::new();
            for &v in t {
                for &l in &candidates[v as usize] {
                    match counts.iter_mut().find(|(m, _)| *m == l) {
                        Some(c) => c.1 += 1,
                        None => counts.push((l, 1)),
                    }
                }
            }
            let top = counts.iter().map(|c| c.1).max().unwrap_or(0);
            let best: Vec<i32> = counts.iter().filter(|c| c.1 == top).map(|c| c.0).collect();
            if best.len() == 1 {
                best[0]
            } else {
                tied_faces += 1;
                best.iter().copied().filter(|&l| l >= 0).min().unwrap_or(-1)
            }
        })
        .collect();
    Ok(FacesFromVertexLabels {
        faces,
        tied_faces,
        conflicting_vertices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(dir: &Path, text: &str) -> std::path::PathBuf {
        let p = dir.join("m.obj");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn faces_take_their_vertices_majority_through_the_loaders_reordering() {
        let dir = tempfile::tempdir().unwrap();
        // Two quads sharing an edge, written with normals so that the loader splits vertices
        // by (position, normal) and renumbers them; the file's vertex order is 0..5.
        let path = obj(
            dir.path(),
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nvn 0 0 1\nvn 0 0 -1\n\
             o a\nf 1//1 2//1 3//1 4//1\no b\nf 2//2 5//2 6//2 3//2\n",
        );
        let mesh = TriMesh::load(&path).unwrap();
        let positions = file_vertex_positions(&path).unwrap();
        assert_eq!(positions.len(), 6);
        // Vertices 0, 1, 3 are part 0; 4, 5 part 1; 2 part 1.
        let labels = [0, 0, 1, 0, 1, 1];
        let out = faces_from_vertex_labels(&mesh, &positions, &labels).unwrap();
        // Brute force: each triangle's corners looked up by position in the file.
        let want: Vec<i32> = mesh
            .triangles()
            .iter()
            .map(|t| {
                let l: Vec<i32> = t
                    .iter()
                    .map(|&v| {
                        let p = mesh.positions()[v as usize];
                        labels[positions.iter().position(|q| *q == p).unwrap()]
                    })
                    .collect();
                if l[0] == l[1] || l[0] == l[2] {
                    l[0]
                } else {
                    l[1]
                }
            })
            .collect();
        assert_eq!(out.faces, want);
        assert_eq!(out.faces.iter().filter(|&&l| l == 0).count(), 2);
        assert_eq!(out.faces.iter().filter(|&&l| l == 1).count(), 2);
        assert_eq!((out.tied_faces, out.conflicting_vertices), (0, 0));
    }

    #[test]
    fn ties_and_conflicts_are_counted() {
        let dir = tempfile::tempdir().unwrap();
        // One triangle with three labels; a duplicated vertex labelled apart.
        let path = obj(dir.path(), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 1 0\nf 1 2 3\n");
        let mesh = TriMesh::load(&path).unwrap();
        let positions = file_vertex_positions(&path).unwrap();
        let out = faces_from_vertex_labels(&mesh, &positions, &[2, -1, 1, 0]).unwrap();
        // Corners {2}, {−1}, {0, 1}: no majority; the smallest part label leads.
        assert_eq!(out.faces, vec![0]);
        assert_eq!((out.tied_faces, out.conflicting_vertices), (1, 1));
        assert!(faces_from_vertex_labels(&mesh, &positions, &[0, 0]).is_err());
    }

    #[test]
    fn touching_parts_keep_their_faces_where_their_vertices_coincide() {
        let dir = tempfile::tempdir().unwrap();
        // Two triangles of two parts sharing an edge's positions, each with its own vertices.
        let path = obj(
            dir.path(),
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 4 6 5\n",
        );
        let mesh = TriMesh::load(&path).unwrap();
        let positions = file_vertex_positions(&path).unwrap();
        let out = faces_from_vertex_labels(&mesh, &positions, &[0, 0, 0, 1, 1, 1]).unwrap();
        assert_eq!(out.faces, vec![0, 1]);
        // Two positions, each held by a vertex of either triangle: four loaded vertices.
        assert_eq!((out.tied_faces, out.conflicting_vertices), (0, 4));
    }

    #[test]
    fn a_gltf_has_no_file_vertex_order() {
        let err = file_vertex_positions(Path::new("x.glb")).unwrap_err();
        assert!(err.to_string().contains("OBJ or PLY"), "{err}");
    }
}
