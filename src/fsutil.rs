//! The pipeline's output helpers ([`pipeline::fs`]) for commands that are not pipeline stages
//! (pag, plan, segment, export, render): notes go to stderr.

use anyhow::Result;
use bundle::{AtomicDir, OutputKind};
use std::path::{Path, PathBuf};

/// [`pipeline::fs::open_output`] with its notes on stderr.
pub fn open_output(
    target: &Path,
    kind: OutputKind,
    force: bool,
    inputs: &[PathBuf],
) -> Result<AtomicDir> {
    Ok(pipeline::fs::open_output(
        target,
        kind,
        force,
        inputs,
        &crate::progress::Bars::new(false, false),
    )?)
}

/// [`pipeline::fs::record_written`] with its warning on stderr.
pub fn record_written(dir: &Path, rels: &[&str]) {
    pipeline::fs::record_written(dir, rels, &crate::progress::Bars::new(false, false));
}

/// [`pipeline::fs::check_output_file`].
pub fn check_output_file(path: &Path, inputs: &[PathBuf]) -> Result<()> {
    Ok(pipeline::fs::check_output_file(path, inputs)?)
}

/// [`pipeline::fs::write_atomic`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(pipeline::fs::write_atomic(path, bytes)?)
}
