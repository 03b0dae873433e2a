//! Reading the arrays a manifest names, from the disk or from files held in memory, with the
//! shape, dtype and finiteness checks every loader shares.

use super::BundleError;
use crate::npy::{NpyArray, Npz, check_shape, parse_npy, read_npy};
use glam::{DMat3, DVec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Files held in memory, by their path relative to the bundle folder.
pub type InMemoryFiles = BTreeMap<String, Vec<u8>>;

static NO_FILES: InMemoryFiles = BTreeMap::new();

/// Where a bundle's files are read from: its folder, except the files held in memory (a fit
/// lifts raw observations into memory instead of writing into the user's bundle; unit tests
/// build whole bundles this way).
#[derive(Debug, Clone, Copy)]
pub struct BundleFiles<'a> {
    /// The bundle folder; relative paths are joined to it.
    pub dir: &'a Path,
    /// Files taken from memory instead of the disk.
    pub in_memory: &'a InMemoryFiles,
}

impl<'a> BundleFiles<'a> {
    /// The files of `dir`, all on the disk.
    pub fn on_disk(dir: &'a Path) -> BundleFiles<'a> {
        BundleFiles {
            dir,
            in_memory: &NO_FILES,
        }
    }

    /// The `.npy` array at `rel`, with the path messages name.
    pub fn array(&self, rel: &str) -> Result<(PathBuf, NpyArray), BundleError> {
        let path = self.dir.join(rel);
        let a = match self.in_memory.get(rel) {
            Some(bytes) => {
                parse_npy(bytes).map_err(|message| BundleError::new(&path, None, message))?
            }
            None => read_npy(&path)?,
        };
        Ok((path, a))
    }

    /// The bytes of the file at `rel`, with the path messages name.
    pub fn bytes(&self, rel: &str) -> Result<(PathBuf, Vec<u8>), BundleError> {
        let path = self.dir.join(rel);
        let bytes = match self.in_memory.get(rel) {
            Some(bytes) => bytes.clone(),
            None => geom::file::read(&path)
                .map_err(|e| BundleError::new(&path, None, format!("cannot read: {e}")))?,
        };
        Ok((path, bytes))
    }

    /// The `.npz` archive at `rel`.
    pub fn npz(&self, rel: &str) -> Result<Npz, BundleError> {
        let path = self.dir.join(rel);
        Ok(match self.in_memory.get(rel) {
            Some(bytes) => Npz::from_bytes(&path, bytes)?,
            None => Npz::read(&path)?,
        })
    }
}

pub(crate) fn shaped(path: &Path, a: &NpyArray, want: &[Option<usize>]) -> Result<(), BundleError> {
    check_shape(a, want).map_err(|m| BundleError::new(path, None, m))
}

pub(crate) fn finite(path: &Path, v: &[f64]) -> Result<(), BundleError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(BundleError::new(
            path,
            None,
            format!("element {i} is {}; expected finite values", v[i]),
        )),
        None => Ok(()),
    }
}

/// The values of a float array (an integer array where floats are expected is an error:
/// vertices in millimetres or indices by mistake), all finite.
pub(crate) fn floats(path: &Path, a: &NpyArray) -> Result<Vec<f64>, BundleError> {
    if !a.dtype.is_float() {
        return Err(BundleError::new(
            path,
            None,
            format!(
                "has dtype {}; expected floats (float32 or float64)",
                a.dtype.name()
            ),
        ));
    }
    let v = a.to_f64();
    finite(path, &v)?;
    Ok(v)
}

/// How far from orthonormal a stored rotation may be: float32 files carry ~1e-7 rounding.
pub(crate) fn rotation_tolerance(a: &NpyArray) -> f64 {
    if a.dtype == crate::npy::DType::F32 {
        1e-5
    } else {
        1e-6
    }
}

pub(crate) fn ints(path: &Path, a: &NpyArray) -> Result<Vec<i64>, BundleError> {
    a.to_i64().ok_or_else(|| {
        BundleError::new(
            path,
            None,
            format!("has dtype {}, expected integers", a.dtype.name()),
        )
    })
}

pub(crate) fn rows3(v: &[f64]) -> Vec<DVec3> {
    v.chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The linear block and translation of a row-major 4×4 (the first 16 values of `m`).
pub(crate) fn mat4(m: &[f64]) -> (DMat3, DVec3) {
    let mut a = [0.0; 16];
    a.copy_from_slice(&m[..16]);
    geom::rigid::split_rows(&a)
}
