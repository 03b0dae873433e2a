//! The pipeline's side of the output policy (docs/outputs.md), which lives in `bundle::output`
//! with its two atomic writers, [`bundle::AtomicDir`] for folders and [`bundle::OutputFile`] for
//! single files: opening an output folder with progress notes, recording files written into a
//! bundle in place, and the one manifest writer.

use crate::error::{PipelineError, Result};
use crate::progress::Progress;
use bundle::{AtomicDir, OutputKind, OutputRules};
use std::path::{Path, PathBuf};

/// Opens the output folder `target` of `kind` before a stage's work starts (a forbidden or
/// unwritable location fails now, not after the work); `inputs` are the stage's inputs, which
/// the output may never be or hold. Stale partial folders of earlier runs it removes are noted.
pub fn open_output(
    target: &Path,
    kind: OutputKind,
    force: bool,
    inputs: &[PathBuf],
    progress: &dyn Progress,
) -> Result<AtomicDir> {
    let dir = AtomicDir::create(target, kind, &OutputRules::new(force, inputs.to_vec()))?;
    for stale in dir.removed_stale() {
        progress.warn(&format!(
            "removed {}, a partial output left by an earlier interrupted run",
            stale.display()
        ));
    }
    Ok(dir)
}

/// Records files a stage wrote into an existing hoipage folder in its marker
/// ([`bundle::output::record_written`]); a failure only costs a later `--force`, so it is a
/// note, not an error.
pub fn record_written(dir: &Path, rels: &[&str], progress: &dyn Progress) {
    if let Err(e) = bundle::output::record_written(dir, rels) {
        progress.warn(&format!(
            "warning: {}: cannot update {}: {e}",
            dir.display(),
            bundle::output::MARKER_FILE
        ));
    }
}

/// Writes the manifest back to `manifest_path` (pretty JSON, atomically): the one manifest
/// writer every stage that updates a bundle uses.
pub fn write_manifest(manifest_path: &Path, manifest: &bundle::Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(manifest).map_err(|e| PipelineError::Write {
        path: manifest_path.to_path_buf(),
        message: format!("cannot serialise: {e}"),
    })? + "\n";
    Ok(bundle::write::write_in_place(
        manifest_path,
        text.as_bytes(),
    )?)
}
