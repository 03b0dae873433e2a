//! glTF 2.0 (`.gltf` with its buffers, or `.glb`); node transforms applied, node names (or mesh
//! names) become face groups. Images are never decoded.

use super::{MeshError, TriMesh};
use glam::{Mat4, Vec3};
use gltf::mesh::Mode;
use std::path::Path;

pub(super) fn load_gltf(path: &Path, allow_outside: bool) -> Result<TriMesh, MeshError> {
    let bytes = crate::file::read(path).map_err(|source| MeshError::Io {
        path: path.into(),
        source,
    })?;
    let parse = |message: String| MeshError::Parse {
        path: path.into(),
        message,
    };
    check_position_accessors(&bytes).map_err(parse)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| parse(format!("invalid glTF: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = load_buffers(
        path,
        base,
        &gltf.document,
        gltf.blob.as_deref(),
        allow_outside,
    )?;
    let mut out = Collected::default();
    let scene = gltf
        .document
        .default_scene()
        .or_else(|| gltf.document.scenes().next());
    let roots: Vec<gltf::Node> = match scene {
        Some(scene) => scene.nodes().collect(),
        // No scene: every node that is no other node's child is a root.
        None => {
            let mut is_child = vec![false; gltf.document.nodes().len()];
            for n in gltf.document.nodes() {
                for c in n.children() {
                    is_child[c.index()] = true;
                }
            }
            gltf.document
                .nodes()
                .filter(|n| !is_child[n.index()])
                .collect()
        }
    };
    // Depth first with an explicit stack (a 10,000-node chain is fine), each node once: a node
    // reached again is a cycle or a node with two parents, which glTF forbids.
    let mut seen = vec![false; gltf.document.nodes().len()];
    let mut stack: Vec<(gltf::Node, Mat4)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Mat4::IDENTITY))
        .collect();
    while let Some((node, parent)) = stack.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(parse(format!(
                "node {} is reached twice: the node hierarchy has a cycle or a node with two parents",
                node.index()
            )));
        }
        let world = visit(path, &node, parent, &buffers, &mut out)?;
        let children: Vec<gltf::Node> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world));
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

/// What the `gltf` reader's typed iterators assume of the accessors hoipage reads, checked
/// first (it reaches `unreachable!`, debug assertions or unchecked arithmetic otherwise): float
/// VEC3 positions and normals, unsigned scalar indices, at least one element, not sparse, and
/// every element inside its buffer view, every view inside its buffer.
fn check_accessors(
    path: &Path,
    prim: &gltf::Primitive,
    buffers: &[Vec<u8>],
) -> Result<(), MeshError> {
    use gltf::accessor::{DataType, Dimensions};
    let bad = |what: &str, a: &gltf::Accessor| MeshError::Parse {
        path: path.into(),
        message: format!(
            "invalid glTF: accessor {} ({what}) is {:?} {:?}",
            a.index(),
            a.data_type(),
            a.dimensions()
        ),
    };
    for (semantic, a) in prim.attributes() {
        let ok = match semantic {
            gltf::Semantic::Positions | gltf::Semantic::Normals => {
                a.data_type() == DataType::F32 && a.dimensions() == Dimensions::Vec3
            }
            _ => true,
        };
        if !ok {
            return Err(bad("expected float VEC3", &a));
        }
    }
    if let Some(a) = prim.indices()
        && !(matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
            && a.dimensions() == Dimensions::Scalar)
    {
        return Err(bad("indices: expected an unsigned SCALAR", &a));
    }
    let read: Vec<gltf::Accessor> = prim
        .attributes()
        .filter(|(s, _)| matches!(s, gltf::Semantic::Positions | gltf::Semantic::Normals))
        .map(|(_, a)| a)
        .chain(prim.indices())
        .collect();
    for a in read {
        let at = |message: String| MeshError::Parse {
            path: path.into(),
            message: format!("invalid glTF: accessor {}: {message}", a.index()),
        };
        if a.sparse().is_some() {
            return Err(at("is sparse; hoipage reads plain accessors only".into()));
        }
        if a.count() == 0 {
            return Err(at("has no elements (count 0)".into()));
        }
        let Some(view) = a.view() else {
            return Err(at("has no buffer view".into()));
        };
        let size = a.size();
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(at(format!(
                "its view's byteStride {stride} is smaller than an element ({size} bytes)"
            )));
        }
        let end = stride
            .checked_mul(a.count() - 1)
            .and_then(|x| x.checked_add(a.offset()))
            .and_then(|x| x.checked_add(size));
        if end.is_none_or(|e| e > view.length()) {
            return Err(at(format!(
                "{} elements from byte {} do not fit in its view of {} bytes",
                a.count(),
                a.offset(),
                view.length()
            )));
        }
        let buffer_len = buffers.get(view.buffer().index()).map_or(0, |b| b.len());
        let view_end = view.offset().checked_add(view.length());
        if view_end.is_none_or(|e| e > buffer_len) {
            return Err(at(format!(
                "its view (bytes {} + {}) does not fit in buffer {} of {buffer_len} bytes",
                view.offset(),
                view.length(),
                view.buffer().index()
            )));
        }
    }
    Ok(())
}

/// The `gltf` reader's validation indexes the POSITION accessor before it checks the index
/// (gltf-json 1.4.1, `primitive_validate_hook`) and panics on one out of range; checked here
/// first. Files that do not deserialize are left to the reader's own error.
fn check_position_accessors(bytes: &[u8]) -> Result<(), String> {
    // The GLB reader subtracts the header size from the declared length unchecked.
    if bytes.starts_with(b"glTF") {
        let declared = bytes
            .get(8..12)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
        match declared {
            Some(n) if (12..=bytes.len()).contains(&n) => {}
            Some(n) => {
                return Err(format!(
                    "invalid GLB: the header declares {n} bytes; the file has {}",
                    bytes.len()
                ));
            }
            None => return Err("invalid GLB: the header is cut short".into()),
        }
    }
    let json: std::borrow::Cow<[u8]> = if bytes.starts_with(b"glTF") {
        match gltf::Glb::from_slice(bytes) {
            Ok(glb) => glb.json,
            Err(_) => return Ok(()),
        }
    } else {
        std::borrow::Cow::Borrowed(bytes)
    };
    let Ok(root) = gltf::json::Root::from_slice(&json) else {
        return Ok(());
    };
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    return Err(format!(
                        "invalid glTF: mesh {m} primitive {p} attribute {semantic:?} uses accessor {}, but the file has {}",
                        index.value(),
                        root.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The bytes of every buffer: the GLB's binary chunk, `data:` URIs, or files beside the glTF
/// (which must stay in its folder unless `allow_outside`).
fn load_buffers(
    path: &Path,
    base: &Path,
    document: &gltf::Document,
    blob: Option<&[u8]>,
    allow_outside: bool,
) -> Result<Vec<Vec<u8>>, MeshError> {
    let parse = |message: String| MeshError::Parse {
        path: path.into(),
        message,
    };
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let i = buffer.index();
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .ok_or_else(|| {
                    parse(format!(
                        "buffer {i} is the GLB binary chunk, which is missing"
                    ))
                })?
                .to_vec(),
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let (_, payload) = uri
                    .split_once(";base64,")
                    .ok_or_else(|| parse(format!("buffer {i}: a data URI that is not base64")))?;
                decode_base64(payload)
                    .ok_or_else(|| parse(format!("buffer {i}: invalid base64 in its data URI")))?
            }
            gltf::buffer::Source::Uri(uri) => {
                let rel = percent_decode(uri)
                    .ok_or_else(|| parse(format!("buffer {i}: invalid URI {uri:?}")))?;
                if rel.contains("://") {
                    return Err(parse(format!(
                        "buffer {i}: URI {uri:?} is not a file; hoipage reads local files only"
                    )));
                }
                if !allow_outside && let Some(why) = crate::file::escapes_folder(&rel) {
                    return Err(parse(format!(
                        "buffer {i}: URI {uri:?} {why}; buffers must stay in the glTF's folder (allow outside paths to read it anyway)"
                    )));
                }
                let file = base.join(&rel);
                crate::file::read(&file).map_err(|e| {
                    parse(format!("buffer {i}: cannot read {}: {e}", file.display()))
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(parse(format!(
                "buffer {i} holds {} bytes; the file says {}",
                data.len(),
                buffer.length()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

#[cfg(test)]
pub(super) fn decode_base64_for_tests(text: &str) -> Vec<u8> {
    decode_base64(text).expect("valid base64")
}

/// Standard base64 (padding optional); `None` on any other character.
fn decode_base64(text: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    let mut acc = 0u32;
    let mut bits = 0;
    for c in text.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            _ => return None,
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// `%XX` escapes of a URI decoded; `None` when they are not valid UTF-8 or hex.
fn percent_decode(uri: &str) -> Option<String> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Adds one node's mesh to `out` and returns its world transform.
fn visit(
    path: &Path,
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[Vec<u8>],
    out: &mut Collected,
) -> Result<Mat4, MeshError> {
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
            check_accessors(path, &prim, buffers)?;
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
            let mesh_name = mesh
                .name()
                .map_or_else(|| format!("{}", mesh.index()), |n| format!("{n:?}"));
            let Some(pos) = reader.read_positions() else {
                return Err(MeshError::Parse {
                    path: path.into(),
                    message: if prim.get(&gltf::Semantic::Positions).is_some() {
                        format!(
                            "mesh {mesh_name}: the positions accessor does not fit in its buffer"
                        )
                    } else {
                        format!("mesh {mesh_name} has a primitive without positions")
                    },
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
            let indices: Vec<u32> = match (reader.read_indices(), prim.indices()) {
                (Some(i), _) => i.into_u32().collect(),
                (None, None) => (0..n).collect(),
                // Declared but unreadable: never fall back to unindexed triangles.
                (None, Some(_)) => {
                    return Err(MeshError::Parse {
                        path: path.into(),
                        message: format!(
                            "mesh {mesh_name}: the indices accessor does not fit in its buffer"
                        ),
                    });
                }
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
    Ok(world)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(decode_base64("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(decode_base64("aGVsbG8").unwrap(), b"hello");
        assert_eq!(decode_base64("AAEC").unwrap(), vec![0, 1, 2]);
        assert!(decode_base64("a b").is_none());
        assert_eq!(percent_decode("my%20file.bin").unwrap(), "my file.bin");
        assert!(percent_decode("bad%2").is_none());
        assert!(percent_decode("bad%zz").is_none());
    }
}
