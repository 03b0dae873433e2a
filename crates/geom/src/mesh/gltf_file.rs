//! glTF 2.0 (`.gltf` with its buffers, or `.glb`); node transforms applied, node names (or mesh
//! names) become face groups. Images are never decoded.

use super::{MeshError, TriMesh};
use glam::{Mat4, Vec3};
use gltf::mesh::Mode;
use std::path::Path;

pub(super) fn load_gltf(path: &Path) -> Result<TriMesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.into(),
        source,
    })?;
    let parse = |message: String| MeshError::Parse {
        path: path.into(),
        message,
    };
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| parse(format!("invalid glTF: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&gltf.document, Some(base), gltf.blob.clone())
        .map_err(|e| parse(format!("cannot load glTF buffers: {e}")))?;
    let mut out = Collected::default();
    let scene = gltf
        .document
        .default_scene()
        .or_else(|| gltf.document.scenes().next());
    match scene {
        Some(scene) => {
            for node in scene.nodes() {
                visit(path, &node, Mat4::IDENTITY, &buffers, &mut out)?;
            }
        }
        None => {
            // No scene: take every root-less mesh node as it is.
            for node in gltf.document.nodes() {
                visit(path, &node, Mat4::IDENTITY, &buffers, &mut out)?;
            }
        }
    }
    if out.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.into(),
            what: "the glTF scene has no triangles".into(),
        });
    }
    let mut mesh = TriMesh::new(path, out.positions, out.triangles)?;
    if out.all_normals {
        mesh.normals = Some(out.normals);
    }
    mesh.group_names = out.group_names;
    mesh.face_groups = out.face_groups;
    Ok(mesh)
}

struct Collected {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    all_normals: bool,
    triangles: Vec<[u32; 3]>,
    group_names: Vec<String>,
    face_groups: Vec<u32>,
}

impl Default for Collected {
    fn default() -> Self {
        Collected {
            positions: Vec::new(),
            normals: Vec::new(),
            all_normals: true,
            triangles: Vec::new(),
            group_names: Vec::new(),
            face_groups: Vec::new(),
        }
    }
}

fn visit(
    path: &Path,
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[gltf::buffer::Data],
    out: &mut Collected,
) -> Result<(), MeshError> {
    let local = Mat4::from_cols_array_2d(&node.transform().matrix());
    let world = parent * local;
    if let Some(mesh) = node.mesh() {
        let name = node
            .name()
            .or(mesh.name())
            .map(str::to_string)
            .unwrap_or_else(|| format!("node {}", node.index()));
        let group = out.group_names.len() as u32;
        out.group_names.push(name);
        let normal_matrix = world.inverse().transpose();
        for prim in mesh.primitives() {
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(pos) = reader.read_positions() else {
                return Err(MeshError::Parse {
                    path: path.into(),
                    message: format!("mesh {:?} has a primitive without positions", mesh.name()),
                });
            };
            let base = out.positions.len() as u32;
            let local_positions: Vec<Vec3> = pos.map(Vec3::from).collect();
            let n = local_positions.len() as u32;
            out.positions
                .extend(local_positions.iter().map(|&p| world.transform_point3(p)));
            match reader.read_normals() {
                Some(ns) => out.normals.extend(ns.map(|v| {
                    normal_matrix
                        .transform_vector3(Vec3::from(v))
                        .normalize_or_zero()
                })),
                None => out.all_normals = false,
            }
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n).collect(),
            };
            let tris = match prim.mode() {
                Mode::Triangles => indices
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect::<Vec<_>>(),
                Mode::TriangleStrip => (2..indices.len())
                    .map(|i| {
                        if i % 2 == 0 {
                            [indices[i - 2], indices[i - 1], indices[i]]
                        } else {
                            [indices[i - 1], indices[i - 2], indices[i]]
                        }
                    })
                    .collect(),
                Mode::TriangleFan => (2..indices.len())
                    .map(|i| [indices[0], indices[i - 1], indices[i]])
                    .collect(),
                other => {
                    return Err(MeshError::Unsupported {
                        path: path.into(),
                        what: format!(
                            "primitive mode {other:?} in mesh {:?}; only triangles are read",
                            mesh.name().unwrap_or("")
                        ),
                    });
                }
            };
            for t in tris {
                if let Some(&bad) = t.iter().find(|&&i| i >= n) {
                    return Err(MeshError::BadIndex {
                        path: path.into(),
                        triangle: out.triangles.len(),
                        index: bad as u64,
                        vertex_count: n as usize,
                    });
                }
                out.triangles.push(t.map(|i| i + base));
                out.face_groups.push(group);
            }
        }
    }
    for child in node.children() {
        visit(path, &child, world, buffers, out)?;
    }
    Ok(())
}
