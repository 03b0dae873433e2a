//! What can go wrong in a batch as a whole (a job's own failure is recorded, not raised).

use std::path::PathBuf;

/// A batch-level error: every variant names the file or folder.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The job list is unusable.
    #[error("{}{}: {message}", list.display(), line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Jobs {
        /// The job list (file, folder or glob).
        list: PathBuf,
        /// The line of a JSON Lines file, from 1.
        line: Option<usize>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The output folder cannot take this batch.
    #[error("{}: {message}", path.display())]
    Output {
        /// The output folder.
        path: PathBuf,
        /// Why, and what to do.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// Slurm refused or is missing.
    #[error("slurm: {0}")]
    Slurm(String),
}

impl BatchError {
    pub(crate) fn io(path: &std::path::Path, e: impl std::fmt::Display) -> BatchError {
        BatchError::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }
}
