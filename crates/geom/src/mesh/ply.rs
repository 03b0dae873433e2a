//! PLY reader (ASCII, binary little- and big-endian): meshes and point clouds.
//!
//! Reads vertex `x y z`, optional `nx ny nz` and an optional integer `label` (or `part`), and
//! faces from `vertex_indices` (or `vertex_index`); polygons are split into fans. Other elements
//! and properties are skipped. Sizes are checked against the file before anything is allocated,
//! so a corrupt header cannot make the reader allocate without bound or panic.

use super::{Labels, MeshError, PointCloud, TriMesh};
use glam::Vec3;
use std::path::Path;

/// The geometry found in a PLY file.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyData {
    /// Vertices (with normals and labels when the file has them).
    pub points: PointCloud,
    /// Triangles; empty for a point cloud.
    pub triangles: Vec<[u32; 3]>,
}

impl PlyData {
    /// The data as a mesh; an error when the file has no faces.
    pub fn into_mesh(self, path: &Path) -> Result<TriMesh, MeshError> {
        if self.triangles.is_empty() {
            return Err(MeshError::Empty {
                path: path.into(),
                what: "the PLY file has no faces (it is a point cloud); expected a mesh".into(),
            });
        }
        let mut mesh = TriMesh::new(path, self.points.positions, self.triangles)?;
        mesh.normals = self.points.normals;
        mesh.labels = self.points.labels.map(Labels::PerVertex);
        Ok(mesh)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar(n, _) | Property::List(n, _, _) => n,
        }
    }
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<PlyData, MeshError> {
    let bytes = crate::file::read(path).map_err(|source| MeshError::Io {
        path: path.into(),
        source,
    })?;
    parse_ply(&bytes).map_err(|message| MeshError::Parse {
        path: path.into(),
        message,
    })
}

fn parse_ply(bytes: &[u8]) -> Result<PlyData, String> {
    let (format, elements, body_start) = parse_header(bytes)?;
    let body = &bytes[body_start..];
    let mut reader: Box<dyn ValueReader> = match format {
        Format::Ascii => Box::new(AsciiReader::new(body)?),
        Format::BinaryLe => Box::new(BinaryReader {
            data: body,
            pos: 0,
            big_endian: false,
        }),
        Format::BinaryBe => Box::new(BinaryReader {
            data: body,
            pos: 0,
            big_endian: true,
        }),
    };
    let mut positions = Vec::new();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut labels: Vec<i32> = Vec::new();
    let mut triangles = Vec::new();
    let mut has_normals = false;
    let mut has_labels = false;
    for el in &elements {
        // A row needs its scalars' bytes (binary) or one character per value (ASCII).
        let min_row: usize = el
            .properties
            .iter()
            .map(|p| match (format, p) {
                (Format::Ascii, _) => 1,
                (_, Property::Scalar(_, s)) => s.size(),
                (_, Property::List(_, c, _)) => c.size(),
            })
            .sum::<usize>()
            .max(1);
        if el.count.saturating_mul(min_row) > body.len() {
            return Err(format!(
                "element \"{}\" declares {} rows, more than the file can hold",
                el.name, el.count
            ));
        }
        let find = |n: &str| el.properties.iter().position(|p| p.name() == n);
        if el.name == "vertex" {
            let (Some(ix), Some(iy), Some(iz)) = (find("x"), find("y"), find("z")) else {
                return Err("the vertex element has no x, y and z properties".into());
            };
            let inormal = match (find("nx"), find("ny"), find("nz")) {
                (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                _ => None,
            };
            let ilabel = find("label").or_else(|| find("part"));
            has_normals = inormal.is_some();
            has_labels = ilabel.is_some();
            positions.reserve(el.count);
            let mut row = vec![0.0f64; el.properties.len()];
            for v in 0..el.count {
                for (k, p) in el.properties.iter().enumerate() {
                    row[k] = match p {
                        Property::Scalar(_, s) => {
                            reader.scalar(*s).map_err(|e| format!("vertex {v}: {e}"))?
                        }
                        Property::List(_, c, s) => {
                            let n =
                                reader.scalar(*c).map_err(|e| format!("vertex {v}: {e}"))? as usize;
                            for _ in 0..n {
                                reader.scalar(*s).map_err(|e| format!("vertex {v}: {e}"))?;
                            }
                            0.0
                        }
                    };
                }
                positions.push(Vec3::new(row[ix] as f32, row[iy] as f32, row[iz] as f32));
                if let Some([a, b, c]) = inormal {
                    normals.push(Vec3::new(row[a] as f32, row[b] as f32, row[c] as f32));
                }
                if let Some(l) = ilabel {
                    labels.push(row[l] as i32);
                }
            }
        } else if el.name == "face" {
            let Some(ifaces) = find("vertex_indices").or_else(|| find("vertex_index")) else {
                return Err("the face element has no vertex_indices list".into());
            };
            let mut poly = Vec::new();
            for f in 0..el.count {
                for (k, p) in el.properties.iter().enumerate() {
                    match p {
                        Property::Scalar(_, s) => {
                            reader.scalar(*s).map_err(|e| format!("face {f}: {e}"))?;
                        }
                        Property::List(_, c, s) => {
                            let n = reader.scalar(*c).map_err(|e| format!("face {f}: {e}"))?;
                            if !(0.0..=1e6).contains(&n) {
                                return Err(format!("face {f}: bad list length {n}"));
                            }
                            poly.clear();
                            for _ in 0..n as usize {
                                let i = reader.scalar(*s).map_err(|e| format!("face {f}: {e}"))?;
                                if i < 0.0 || i > u32::MAX as f64 {
                                    return Err(format!("face {f}: bad vertex index {i}"));
                                }
                                poly.push(i as u32);
                            }
                            if k == ifaces {
                                if poly.len() < 3 {
                                    return Err(format!(
                                        "face {f} has {} vertices; expected at least 3",
                                        poly.len()
                                    ));
                                }
                                for i in 2..poly.len() {
                                    triangles.push([poly[0], poly[i - 1], poly[i]]);
                                }
                            }
                        }
                    }
                }
            }
        } else {
            for r in 0..el.count {
                for p in &el.properties {
                    match p {
                        Property::Scalar(_, s) => {
                            reader
                                .scalar(*s)
                                .map_err(|e| format!("{} {r}: {e}", el.name))?;
                        }
                        Property::List(_, c, s) => {
                            let n = reader
                                .scalar(*c)
                                .map_err(|e| format!("{} {r}: {e}", el.name))?;
                            if !(0.0..=1e6).contains(&n) {
                                return Err(format!("{} {r}: bad list length {n}", el.name));
                            }
                            for _ in 0..n as usize {
                                reader
                                    .scalar(*s)
                                    .map_err(|e| format!("{} {r}: {e}", el.name))?;
                            }
                        }
                    }
                }
            }
        }
    }
    if positions.is_empty() {
        return Err("the file has no vertices".into());
    }
    Ok(PlyData {
        points: PointCloud {
            positions,
            normals: has_normals.then_some(normals),
            labels: has_labels.then_some(labels),
        },
        triangles,
    })
}

fn parse_header(bytes: &[u8]) -> Result<(Format, Vec<Element>, usize), String> {
    let end_marker = b"end_header";
    let Some(end) = bytes
        .windows(end_marker.len())
        .position(|w| w == end_marker)
    else {
        return Err("not a PLY file: no end_header line".into());
    };
    // The body starts after the end_header line's newline (\n or \r\n).
    let mut body = end + end_marker.len();
    while body < bytes.len() && bytes[body] == b'\r' {
        body += 1;
    }
    if body < bytes.len() && bytes[body] == b'\n' {
        body += 1;
    }
    let header =
        std::str::from_utf8(&bytes[..end]).map_err(|_| "the PLY header is not text".to_string())?;
    let mut lines = header.lines().map(str::trim);
    if lines.next() != Some("ply") {
        return Err("not a PLY file: the first line is not \"ply\"".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.enumerate() {
        let words: Vec<&str> = line.split_whitespace().collect();
        let lineno = n + 2;
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::BinaryLe,
                    "binary_big_endian" => Format::BinaryBe,
                    other => return Err(format!("header line {lineno}: unknown format {other:?}")),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| format!("header line {lineno}: bad element count {count:?}"))?,
                properties: Vec::new(),
            }),
            ["property", "list", c, s, name] => {
                let (Some(c), Some(s)) = (Scalar::parse(c), Scalar::parse(s)) else {
                    return Err(format!(
                        "header line {lineno}: unknown property type in {line:?}"
                    ));
                };
                let Some(el) = elements.last_mut() else {
                    return Err(format!("header line {lineno}: property before any element"));
                };
                el.properties.push(Property::List(name.to_string(), c, s));
            }
            ["property", t, name] => {
                let Some(s) = Scalar::parse(t) else {
                    return Err(format!("header line {lineno}: unknown property type {t:?}"));
                };
                let Some(el) = elements.last_mut() else {
                    return Err(format!("header line {lineno}: property before any element"));
                };
                el.properties.push(Property::Scalar(name.to_string(), s));
            }
            _ => return Err(format!("header line {lineno}: cannot read {line:?}")),
        }
    }
    let format = format.ok_or("the PLY header has no format line")?;
    Ok((format, elements, body))
}

trait ValueReader {
    fn scalar(&mut self, s: Scalar) -> Result<f64, String>;
}

struct BinaryReader<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl ValueReader for BinaryReader<'_> {
    fn scalar(&mut self, s: Scalar) -> Result<f64, String> {
        let n = s.size();
        let Some(raw) = self.data.get(self.pos..self.pos + n) else {
            return Err("the file ends early".into());
        };
        self.pos += n;
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(raw);
        if self.big_endian {
            b[..n].reverse();
        }
        Ok(match s {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }
}

struct AsciiReader<'a> {
    tokens: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> AsciiReader<'a> {
    fn new(body: &'a [u8]) -> Result<AsciiReader<'a>, String> {
        let text =
            std::str::from_utf8(body).map_err(|_| "the ASCII PLY body is not text".to_string())?;
        Ok(AsciiReader {
            tokens: text.split_ascii_whitespace(),
        })
    }
}

impl ValueReader for AsciiReader<'_> {
    fn scalar(&mut self, s: Scalar) -> Result<f64, String> {
        let Some(tok) = self.tokens.next() else {
            return Err("the file ends early".into());
        };
        let v: f64 = tok
            .parse()
            .map_err(|_| format!("{tok:?} is not a number"))?;
        if !matches!(s, Scalar::F32 | Scalar::F64) && v.fract() != 0.0 {
            return Err(format!("{tok:?} is not an integer"));
        }
        Ok(v)
    }
}

#[cfg(test)]
pub(super) fn parse_for_tests(bytes: &[u8]) -> Result<PlyData, String> {
    parse_ply(bytes)
}
