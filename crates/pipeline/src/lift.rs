//! Lifting raw observations (point maps or depth, masks) into the bundle's lifted point and
//! pixel sets (docs/lift.md).

use crate::error::{PipelineError, Result};
use crate::fs::{record_written, write_manifest};
use crate::progress::{Progress, Task};
use bundle::write::write_in_place;
use lift::{LiftSettings, Lifted};
use std::path::{Path, PathBuf};

/// What [`lift_bundle`] did.
#[derive(Debug)]
pub struct LiftOutcome {
    /// The lifted sets and the report, as written.
    pub lifted: Lifted,
    /// The updated manifest.
    pub manifest_path: PathBuf,
    /// The files written, relative to the bundle.
    pub written: Vec<String>,
}

/// Checks settings that come from users (flags, batch files).
pub fn check_lift_settings(settings: &LiftSettings) -> Result<()> {
    if !(settings.edge_rtol.is_finite() && settings.edge_rtol > 0.0) {
        return Err(PipelineError::Options(format!(
            "--edge-rtol {}: expected a positive number",
            settings.edge_rtol
        )));
    }
    if !(settings.depth_window.is_finite() && settings.depth_window >= 0.0) {
        return Err(PipelineError::Options(format!(
            "--depth-window {}: expected a number ≥ 0",
            settings.depth_window
        )));
    }
    Ok(())
}

/// Lifts a bundle's raw observations in memory (nothing is written), one progress unit per
/// frame.
pub fn lift_in_memory(
    dir: &Path,
    manifest_path: &Path,
    manifest: &bundle::Manifest,
    settings: &LiftSettings,
    progress: &dyn Progress,
) -> Result<Lifted> {
    check_lift_settings(settings)?;
    progress.begin(&Task {
        label: "lifting",
        bars: 1,
        length: manifest.frame_count as u64,
        unit: "frames",
    });
    let done = std::sync::atomic::AtomicU64::new(0);
    let lifted = lift::lift(dir, manifest_path, manifest, settings, &|| {
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress.advance(0, n, None);
    });
    progress.end();
    Ok(lifted?)
}

/// Lifts the bundle at `bundle_path` (its folder or `scene.json`) and writes the lifted files,
/// `lift_report.json` and the updated manifest into it; each file goes into place atomically and
/// the manifest, which makes them visible, goes last.
pub fn lift_bundle(
    bundle_path: &Path,
    settings: &LiftSettings,
    progress: &dyn Progress,
) -> Result<LiftOutcome> {
    let (dir, manifest_path) = bundle::manifest_location(bundle_path);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    if !manifest.observations.has_raw() {
        return Err(PipelineError::NothingToDo {
            path: manifest_path,
            message: "observations give no raw form (point_maps or depth, with masks or label_masks); nothing to lift".into(),
        });
    }
    let lifted = lift_in_memory(&dir, &manifest_path, &manifest, settings, progress)?;
    for f in lifted.objects.iter().chain(&lifted.humans) {
        let path = dir.join(&f.path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| PipelineError::Write {
                path: parent.to_path_buf(),
                message: format!("cannot create: {e}"),
            })?;
        }
        write_in_place(&path, &f.npz.finish())?;
    }
    let report = serde_json::to_string_pretty(&lifted.report)
        .map_err(|e| PipelineError::Failed(format!("the lift report cannot be serialised: {e}")))?
        + "\n";
    write_in_place(&dir.join("lift_report.json"), report.as_bytes())?;
    lifted.apply_to(&mut manifest);
    write_manifest(&manifest_path, &manifest)?;
    let mut written: Vec<String> = lifted
        .objects
        .iter()
        .chain(&lifted.humans)
        .map(|f| f.path.clone())
        .collect();
    written.push("lift_report.json".into());
    let rels: Vec<&str> = written.iter().map(String::as_str).collect();
    record_written(&dir, &rels, progress);
    Ok(LiftOutcome {
        lifted,
        manifest_path,
        written,
    })
}
