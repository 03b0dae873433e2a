//! NumPy `.npy` and `.npz` files: reading any numeric dtype into f64/f32/i64 vectors with shape
//! checks, and writing f32/f64/i64/i32/u8 arrays. Pickled object arrays are refused by name.
//! Its own crate so that the body models (the shipped body is an `.npz`) and the bundle formats
//! read arrays the same way.
//!
//! # Why not `npyz`
//!
//! `cargo bench -p npy` reads the same bytes with this crate and with `npyz` 0.9.1 (2-core AMD
//! EPYC VM, rustc 1.95, 2026-12-16, same run):
//!
//! | file | this crate | npyz | |
//! |---|---|---|---|
//! | `.npz` of lifted sets (49 × 2,000 points, pixels, offsets, labels; deflate) | 1.4 ms | 16 ms | 11× faster |
//! | `.npy` float32 (49, 10475, 3), read as f64 (how the loaders read floats) | 1.10 ms | 1.11 ms | on par |
//! | `.npy` int64 labels, 200,000 | 0.21 ms | 0.18–0.26 ms | on par |
//! | `.npy` float32 read as f32 (SDF grids, body models) | 1.76 ms | 1.93 ms | on par (see below) |
//!
//! The archive is what bundles mostly hold, and `npyz` inflates it through `zip` 0.6 (a second,
//! older `zip` beside the one this crate shares with the rest of the workspace). On hostile input
//! this reader gives what the loaders rely on (docs/robustness.md): a member's declared size is
//! bounded before it is inflated ([`MAX_MEMBER_BYTES`]), pickled object arrays in an archive are
//! skipped and named (SMPL-X files carry some) instead of failing the archive, every error
//! names the file and the array, and arbitrary bytes never panic (property-tested below). So it
//! stays.
//!
//! The f32-as-f32 row first measured 3.8 ms against npyz's 1.1 ms. That was glibc's allocator,
//! not the decoder: in that loop two 6 MB blocks per iteration sat at its dynamic mmap
//! threshold, so each was handed back to the kernel and faulted in fresh. Run with
//! `MALLOC_MMAP_THRESHOLD_=200000000` (the row above, same run for all three, with a CI build
//! loading the machine) the reader is on par; a real load reads each file once.

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Element types a `.npy` file may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    /// `|b1`
    Bool,
    /// `|i1`
    I8,
    /// `|u1`
    U8,
    /// `<i2`
    I16,
    /// `<u2`
    U16,
    /// `<i4`
    I32,
    /// `<u4`
    U32,
    /// `<i8`
    I64,
    /// `<u8`
    U64,
    /// `<f4`
    F32,
    /// `<f8`
    F64,
}

impl DType {
    fn parse(descr: &str) -> Option<(DType, bool)> {
        // By characters, not bytes: a header is text, and not always ASCII.
        let mut chars = descr.chars();
        let big = match chars.next()? {
            '<' | '|' | '=' => false,
            '>' => true,
            _ => return None,
        };
        let code = chars.as_str();
        let t = match code {
            "b1" => DType::Bool,
            "i1" => DType::I8,
            "u1" => DType::U8,
            "i2" => DType::I16,
            "u2" => DType::U16,
            "i4" => DType::I32,
            "u4" => DType::U32,
            "i8" => DType::I64,
            "u8" => DType::U64,
            "f4" => DType::F32,
            "f8" => DType::F64,
            _ => return None,
        };
        Some((t, big))
    }

    fn size(self) -> usize {
        match self {
            DType::Bool | DType::I8 | DType::U8 => 1,
            DType::I16 | DType::U16 => 2,
            DType::I32 | DType::U32 | DType::F32 => 4,
            DType::I64 | DType::U64 | DType::F64 => 8,
        }
    }

    /// Whether this is a floating-point type.
    pub fn is_float(self) -> bool {
        matches!(self, DType::F32 | DType::F64)
    }

    /// NumPy's name for the type, for messages.
    pub fn name(self) -> &'static str {
        match self {
            DType::Bool => "bool",
            DType::I8 => "int8",
            DType::U8 => "uint8",
            DType::I16 => "int16",
            DType::U16 => "uint16",
            DType::I32 => "int32",
            DType::U32 => "uint32",
            DType::I64 => "int64",
            DType::U64 => "uint64",
            DType::F32 => "float32",
            DType::F64 => "float64",
        }
    }
}

/// A problem with a NumPy file, naming the file and, inside an `.npz`, the array.
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {message}", path.display(), array.as_ref().map(|a| format!(" (array \"{a}\")")).unwrap_or_default())]
pub struct NpyError {
    /// The file.
    pub path: PathBuf,
    /// The array inside an `.npz`, if any.
    pub array: Option<String>,
    /// What is wrong.
    pub message: String,
}

/// A numeric array read from a `.npy` file, in C order, little-endian in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Shape (empty for a scalar).
    pub shape: Vec<usize>,
    /// Element type in the file.
    pub dtype: DType,
    bytes: Vec<u8>,
}

impl NpyArray {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the array has no element.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All elements as f64 (integers converted).
    pub fn to_f64(&self) -> Vec<f64> {
        decode_as!(self, f64)
    }

    /// All elements as f32 (float64 and 64-bit integers rounded).
    pub fn to_f32(&self) -> Vec<f32> {
        decode_as!(self, f32)
    }

    /// All elements as i64; `None` if the array is floating point.
    pub fn to_i64(&self) -> Option<Vec<i64>> {
        if self.dtype.is_float() {
            return None;
        }
        Some(decode_as!(self, i64))
    }
}

/// The array's elements converted to `$out`, one tight loop per stored dtype (a match per
/// element made reading 6× slower than `npyz`; see the benchmark in the crate docs).
macro_rules! decode_as {
    ($a:expr, $out:ty) => {{
        let b = &$a.bytes;
        macro_rules! le {
            ($t:ty, $n:literal) => {
                b.chunks_exact($n)
                    .map(|c| <$t>::from_le_bytes(c.try_into().unwrap_or([0; $n])) as $out)
                    .collect()
            };
        }
        match $a.dtype {
            DType::Bool => b.iter().map(|&x| (x != 0) as u8 as $out).collect(),
            DType::I8 => b.iter().map(|&x| x as i8 as $out).collect(),
            DType::U8 => b.iter().map(|&x| x as $out).collect(),
            DType::I16 => le!(i16, 2),
            DType::U16 => le!(u16, 2),
            DType::I32 => le!(i32, 4),
            DType::U32 => le!(u32, 4),
            DType::I64 => le!(i64, 8),
            DType::U64 => le!(u64, 8),
            DType::F32 => le!(f32, 4),
            DType::F64 => le!(f64, 8),
        }
    }};
}
use decode_as;

/// Parses `.npy` bytes.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated .npy header".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or("truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "the .npy header is not text")?;
    let descr = dict_value(header, "descr").ok_or("the .npy header has no 'descr'")?;
    let descr = descr.trim().trim_matches(|c| c == '\'' || c == '"');
    if descr.contains('O') {
        return Err("holds pickled Python objects, which hoipage never reads".into());
    }
    let (dtype, big_endian) =
        DType::parse(descr).ok_or_else(|| format!("unsupported dtype '{descr}'"))?;
    let fortran =
        dict_value(header, "fortran_order").ok_or("the .npy header has no 'fortran_order'")?;
    if fortran.trim().starts_with("True") {
        return Err(
            "is stored in Fortran order; save it with numpy.ascontiguousarray first".into(),
        );
    }
    let shape_text = dict_value(header, "shape").ok_or("the .npy header has no 'shape'")?;
    let inner = shape_text.trim().trim_start_matches('(');
    let inner = &inner[..inner.find(')').ok_or("bad shape in .npy header")?];
    let shape: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L')
                .parse::<usize>()
                .map_err(|_| format!("bad shape entry '{s}'"))
        })
        .collect::<Result<_, _>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or("shape too large")?;
    let nbytes = count.checked_mul(dtype.size()).ok_or("shape too large")?;
    let data = &bytes[start + header_len..];
    if data.len() < nbytes {
        return Err(format!(
            "holds {} bytes of data, expected {nbytes} for shape {shape:?} {}",
            data.len(),
            dtype.name()
        ));
    }
    let mut raw = data[..nbytes].to_vec();
    if big_endian && dtype.size() > 1 {
        for chunk in raw.chunks_mut(dtype.size()) {
            chunk.reverse();
        }
    }
    Ok(NpyArray {
        shape,
        dtype,
        bytes: raw,
    })
}

/// The text after `'key':` in a Python dict literal, up to the next top-level comma.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pat1 = format!("'{key}':");
    let pat2 = format!("\"{key}\":");
    let at = header
        .find(&pat1)
        .map(|i| i + pat1.len())
        .or_else(|| header.find(&pat2).map(|i| i + pat2.len()))?;
    let rest = &header[at..];
    let mut depth = 0i32;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' | '}' if depth == 0 => return Some(&rest[..i]),
            _ => {}
        }
    }
    Some(rest)
}

/// The largest `.npz` member hoipage decompresses (4 GiB), so that a small archive claiming a
/// huge member fails at once instead of exhausting memory.
pub const MAX_MEMBER_BYTES: u64 = 4 << 30;

/// Reads a `.npy` file.
pub fn read_npy(path: &Path) -> Result<NpyArray, NpyError> {
    let bytes = geom::file::read(path).map_err(|e| NpyError {
        path: path.into(),
        array: None,
        message: format!("cannot read: {e}"),
    })?;
    parse_npy(&bytes).map_err(|message| NpyError {
        path: path.into(),
        array: None,
        message,
    })
}

/// The arrays of an `.npz` archive, by name without the `.npy` suffix; object arrays are left
/// out (listed in `skipped`).
#[derive(Debug, Clone, Default)]
pub struct Npz {
    /// The file, for messages.
    pub path: PathBuf,
    /// Numeric arrays by name.
    pub arrays: BTreeMap<String, NpyArray>,
    /// Names of arrays that were not read (pickled objects).
    pub skipped: Vec<String>,
}

impl Npz {
    /// Reads every array of an `.npz` file.
    pub fn read(path: &Path) -> Result<Npz, NpyError> {
        let (file, _) = geom::file::open_regular(path).map_err(|e| NpyError {
            path: path.into(),
            array: None,
            message: format!("cannot read: {e}"),
        })?;
        Npz::from_reader(path, file)
    }

    /// Reads every array of an `.npz` held in memory; `path` names it in errors.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Npz, NpyError> {
        Npz::from_reader(path, std::io::Cursor::new(bytes))
    }

    fn from_reader<R: Read + std::io::Seek>(path: &Path, reader: R) -> Result<Npz, NpyError> {
        let err = |array: Option<String>, message: String| NpyError {
            path: path.into(),
            array,
            message,
        };
        let mut zip = zip::ZipArchive::new(reader)
            .map_err(|e| err(None, format!("not an .npz (zip) archive: {e}")))?;
        let mut out = Npz {
            path: path.into(),
            ..Default::default()
        };
        for i in 0..zip.len() {
            let mut entry = zip
                .by_index(i)
                .map_err(|e| err(None, format!("broken archive entry {i}: {e}")))?;
            let name = entry
                .name()
                .map_err(|e| err(None, format!("bad member name in entry {i}: {e}")))?
                .trim_end_matches(".npy")
                .to_string();
            // The declared size bounds the read (a member cannot inflate past it).
            let declared = entry.size();
            if declared > MAX_MEMBER_BYTES {
                return Err(err(
                    Some(name),
                    format!(
                        "declares {declared} bytes uncompressed; hoipage reads members up to {MAX_MEMBER_BYTES}"
                    ),
                ));
            }
            let mut bytes = Vec::with_capacity(declared.min(1 << 26) as usize);
            (&mut entry)
                .take(declared)
                .read_to_end(&mut bytes)
                .map_err(|e| err(Some(name.clone()), format!("cannot decompress: {e}")))?;
            match parse_npy(&bytes) {
                Ok(a) => {
                    out.arrays.insert(name, a);
                }
                // Pickled objects and strings (joint names, say) are not numbers: skip them by
                // name; asking for one later says so.
                Err(m) if m.contains("pickled") || m.contains("unsupported dtype '<U") => {
                    out.skipped.push(name)
                }
                Err(m) => return Err(err(Some(name), m)),
            }
        }
        Ok(out)
    }

    fn err(&self, array: &str, message: String) -> NpyError {
        NpyError {
            path: self.path.clone(),
            array: Some(array.to_string()),
            message,
        }
    }

    /// The array `name`, which must exist.
    pub fn get(&self, name: &str) -> Result<&NpyArray, NpyError> {
        self.arrays.get(name).ok_or_else(|| {
            if self.skipped.iter().any(|k| k == name) {
                return self.err(
                    name,
                    "is a pickled or text array, which hoipage does not read".into(),
                );
            }
            let known: Vec<&str> = self.arrays.keys().map(String::as_str).collect();
            self.err(name, format!("missing; the archive holds {known:?}"))
        })
    }

    /// The array `name` as f64 values with a checked shape; `None` in `shape` matches any size.
    pub fn f64(
        &self,
        name: &str,
        shape: &[Option<usize>],
    ) -> Result<(Vec<usize>, Vec<f64>), NpyError> {
        let a = self.get(name)?;
        check_shape(a, shape).map_err(|m| self.err(name, m))?;
        Ok((a.shape.clone(), a.to_f64()))
    }

    /// The array `name` as i64 values with a checked shape; an error if it is floating point.
    pub fn i64(
        &self,
        name: &str,
        shape: &[Option<usize>],
    ) -> Result<(Vec<usize>, Vec<i64>), NpyError> {
        let a = self.get(name)?;
        check_shape(a, shape).map_err(|m| self.err(name, m))?;
        let v = a.to_i64().ok_or_else(|| {
            self.err(
                name,
                format!("has dtype {}, expected integers", a.dtype.name()),
            )
        })?;
        Ok((a.shape.clone(), v))
    }
}

/// Checks an array's shape against a pattern (`None` = any size on that axis).
pub fn check_shape(a: &NpyArray, want: &[Option<usize>]) -> Result<(), String> {
    let ok = a.shape.len() == want.len()
        && a.shape
            .iter()
            .zip(want)
            .all(|(&d, w)| w.is_none_or(|w| w == d));
    if ok {
        Ok(())
    } else {
        let pattern: Vec<String> = want
            .iter()
            .map(|w| w.map_or("any".to_string(), |d| d.to_string()))
            .collect();
        Err(format!(
            "has shape {:?}, expected ({})",
            a.shape,
            pattern.join(", ")
        ))
    }
}

/// Element types hoipage writes.
pub trait NpyElement: Copy {
    /// NumPy's descriptor.
    const DESCR: &'static str;
    /// Little-endian bytes.
    fn write_le(self, out: &mut Vec<u8>);
}

macro_rules! element {
    ($t:ty, $d:literal) => {
        impl NpyElement for $t {
            const DESCR: &'static str = $d;
            fn write_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
element!(f32, "<f4");
element!(f64, "<f8");
element!(i64, "<i8");
element!(i32, "<i4");
element!(i16, "<i2");
element!(u8, "|u1");
element!(u32, "<u4");

/// Encodes an array as `.npy` (format 1.0).
pub fn encode_npy<T: NpyElement>(shape: &[usize], data: &[T]) -> Vec<u8> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "shape and data length"
    );
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_text}, }}",
        T::DESCR
    );
    // Pad so that the data starts on a 64-byte boundary, ending the header with a newline.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 8);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for &v in data {
        v.write_le(&mut out);
    }
    out
}

/// Builds an `.npz` archive in memory (deflate-compressed members).
#[derive(Debug, Clone, Default)]
pub struct NpzWriter {
    members: Vec<(String, Vec<u8>)>,
}

impl NpzWriter {
    /// An empty archive.
    pub fn new() -> NpzWriter {
        NpzWriter::default()
    }

    /// Adds an array.
    pub fn add<T: NpyElement>(&mut self, name: &str, shape: &[usize], data: &[T]) -> &mut Self {
        self.members
            .push((format!("{name}.npy"), encode_npy(shape, data)));
        self
    }

    /// The archive's bytes.
    pub fn finish(&self) -> Vec<u8> {
        let mut cursor = std::io::Cursor::new(Vec::new());
        {
            let mut zip = zip::ZipWriter::new(&mut cursor);
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated);
            for (name, bytes) in &self.members {
                zip.start_file(name.as_str(), options)
                    .expect("writing to memory");
                zip.write_all(bytes).expect("writing to memory");
            }
            zip.finish().expect("writing to memory");
        }
        cursor.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn npy_round_trips(shape in prop::collection::vec(0usize..5, 0..4), seed in any::<u64>()) {
            let n: usize = shape.iter().product();
            let data: Vec<f64> = (0..n).map(|i| (i as f64 + seed as f64 * 1e-3).sin()).collect();
            let a = parse_npy(&encode_npy(&shape, &data)).unwrap();
            prop_assert_eq!(&a.shape, &shape);
            prop_assert_eq!(a.to_f64(), data);
            let ints: Vec<i64> = (0..n as i64).map(|i| i - 7).collect();
            prop_assert_eq!(parse_npy(&encode_npy(&shape, &ints)).unwrap().to_i64().unwrap(), ints);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            let mut b = b"\x93NUMPY\x01\x00".to_vec();
            b.extend(bytes);
            let _ = parse_npy(&b);
        }
    }

    #[test]
    fn a_non_ascii_dtype_is_an_error_not_a_panic() {
        let mut bytes = encode_npy(&[2], &[1.0f64, 2.0]);
        // '<f8' → 'é8': the same length in bytes, a two-byte character first.
        replace(&mut bytes, b"'<f8'", "'\u{e9}8'".as_bytes());
        let e = parse_npy(&bytes).unwrap_err();
        assert!(e.contains("unsupported dtype"), "{e}");
    }

    #[test]
    fn npz_round_trips_and_reports_missing_and_misshaped_arrays() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npz");
        let mut w = NpzWriter::new();
        w.add("x", &[2, 3], &[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0])
            .add("n", &[3], &[1i64, 2, 3]);
        std::fs::write(&p, w.finish()).unwrap();
        let z = Npz::read(&p).unwrap();
        assert_eq!(z.f64("x", &[Some(2), Some(3)]).unwrap().1[5], 6.0);
        let e = z.f64("x", &[None, Some(4)]).unwrap_err().to_string();
        assert!(
            e.contains("a.npz") && e.contains("\"x\"") && e.contains("expected (any, 4)"),
            "{e}"
        );
        let e = z.get("y").unwrap_err().to_string();
        assert!(e.contains("\"y\"") && e.contains("missing"), "{e}");
        assert!(z.i64("x", &[Some(2), Some(3)]).is_err());
        assert_eq!(z.i64("n", &[Some(3)]).unwrap().1, vec![1, 2, 3]);
    }

    fn replace(bytes: &mut [u8], from: &[u8], to: &[u8]) {
        let i = bytes.windows(from.len()).position(|w| w == from).unwrap();
        bytes[i..i + to.len()].copy_from_slice(to);
    }

    #[test]
    fn headers_with_big_endian_fortran_and_objects() {
        let mut be = encode_npy(&[2], &[1.0f64, 2.0]);
        replace(&mut be, b"<f8", b">f8");
        let n = be.len();
        be[n - 16..n - 8].reverse();
        be[n - 8..].reverse();
        assert_eq!(parse_npy(&be).unwrap().to_f64(), vec![1.0, 2.0]);
        let mut f = encode_npy(&[1], &[1.0f32]);
        replace(&mut f, b"False", b"True ");
        assert!(parse_npy(&f).unwrap_err().contains("Fortran"));
        let mut o = encode_npy(&[1], &[1.0f32]);
        replace(&mut o, b"<f4", b"|O ");
        assert!(parse_npy(&o).unwrap_err().contains("pickled"));
    }
}
