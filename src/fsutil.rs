//! The pipeline's output helpers ([`pipeline::fs`]) for the commands that are not pipeline
//! stages (`pag`, `plan`), with anyhow errors.

use anyhow::Result;
use std::path::{Path, PathBuf};

/// [`pipeline::fs::check_output_file`].
pub fn check_output_file(path: &Path, inputs: &[PathBuf]) -> Result<()> {
    Ok(pipeline::fs::check_output_file(path, inputs)?)
}

/// [`pipeline::fs::write_atomic`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(pipeline::fs::write_atomic(path, bytes)?)
}
