//! Wavefront OBJ through tobj; `o` and `g` names become face groups.

use super::{MeshError, TriMesh};
use glam::Vec3;
use std::path::Path;

pub(super) fn load_obj(path: &Path) -> Result<TriMesh, MeshError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // Materials are not needed for geometry and are never read: an `mtllib` line naming a
    // missing file, a device or a huge file costs nothing.
    let bytes = crate::file::read(path).map_err(|source| MeshError::Io {
        path: path.into(),
        source,
    })?;
    let mut reader = std::io::BufReader::new(std::io::Cursor::new(bytes));
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| MeshError::Parse {
        path: path.into(),
        message: format!("invalid OBJ: {e}"),
    })?;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut all_normals = true;
    let mut triangles = Vec::new();
    let mut group_names = Vec::new();
    let mut face_groups = Vec::new();
    for model in &models {
        let m = &model.mesh;
        if m.indices.is_empty() {
            continue;
        }
        let base = positions.len() as u64;
        let count = m.positions.len() / 3;
        positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2])),
        );
        if m.normals.len() == m.positions.len() {
            normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2])),
            );
        } else {
            all_normals = false;
        }
        let group = match group_names.iter().position(|g| *g == model.name) {
            Some(g) => g,
            None => {
                group_names.push(model.name.clone());
                group_names.len() - 1
            }
        } as u32;
        for (t, tri) in m.indices.chunks_exact(3).enumerate() {
            let mut out = [0u32; 3];
            for (k, &i) in tri.iter().enumerate() {
                if i as usize >= count {
                    return Err(MeshError::BadIndex {
                        path: path.into(),
                        triangle: triangles.len() + t,
                        index: i as u64,
                        vertex_count: count,
                    });
                }
                out[k] = (base + i as u64) as u32;
            }
            triangles.push(out);
            face_groups.push(group);
        }
    }
    if triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.into(),
            what: "the OBJ file has no faces".into(),
        });
    }
    let mut mesh = TriMesh::new(path, positions, triangles)?;
    if all_normals && !normals.is_empty() {
        mesh.normals = Some(normals);
    }
    mesh.group_names = group_names;
    mesh.face_groups = face_groups;
    Ok(mesh)
}
