//! The one error type of bundle reading: it names the file, the key or array, and what was
//! expected.

use crate::npy::NpyError;
use std::path::{Path, PathBuf};

/// A problem with a bundle, naming the file, the key or array, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", file.display(), key.as_ref().map(|k| format!(" ({k})")).unwrap_or_default())]
pub struct BundleError {
    /// The file.
    pub file: PathBuf,
    /// The manifest key or array name, when there is one.
    pub key: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl BundleError {
    /// An error about `file`, at `key` when there is one.
    pub fn new(
        file: &Path,
        key: impl Into<Option<String>>,
        message: impl Into<String>,
    ) -> BundleError {
        BundleError {
            file: file.to_path_buf(),
            key: key.into(),
            message: message.into(),
        }
    }
}

impl From<NpyError> for BundleError {
    fn from(e: NpyError) -> Self {
        BundleError {
            file: e.path,
            key: e.array,
            message: e.message,
        }
    }
}
