//! `hoipage lift`: raw observations (point maps or depth, masks) → lifted point and pixel sets,
//! written into the bundle (docs/lift.md).

use crate::fsutil::write_atomic;
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lift::{LiftSettings, Lifted};
use std::path::{Path, PathBuf};

/// Flags of `hoipage lift`.
#[derive(Args, Debug)]
pub struct LiftArgs {
    /// The bundle folder or its scene.json.
    pub bundle: PathBuf,
    #[command(flatten)]
    pub settings: LiftFlags,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Lifting settings as flags (shared with `hoipage optimize`, which lifts raw-only bundles).
#[derive(Args, Debug, Clone)]
pub struct LiftFlags {
    /// 3D points kept per object, part, person and frame (even subsampling); 0 keeps all.
    #[arg(long, default_value_t = LiftSettings::default().point_budget)]
    pub points: usize,
    /// Mask pixels kept per object, part, person and frame; 0 keeps all.
    #[arg(long, default_value_t = LiftSettings::default().pixel_budget)]
    pub pixels: usize,
    /// Depth-edge (flying-pixel) test: relative depth span of a 3×3 window.
    #[arg(long, default_value_t = LiftSettings::default().edge_rtol)]
    pub edge_rtol: f64,
    /// Take 3D points from the masks as they are, without the 3×3 erosion.
    #[arg(long)]
    pub no_erode: bool,
    /// Keep object points within this factor of the people's half extent in depth; 0 = off.
    #[arg(long, default_value_t = LiftSettings::default().depth_window)]
    pub depth_window: f64,
}

impl LiftFlags {
    /// The settings the flags ask for.
    pub fn settings(&self) -> Result<LiftSettings> {
        if !(self.edge_rtol.is_finite() && self.edge_rtol > 0.0) {
            anyhow::bail!("--edge-rtol {}: expected a positive number", self.edge_rtol);
        }
        if !(self.depth_window.is_finite() && self.depth_window >= 0.0) {
            anyhow::bail!(
                "--depth-window {}: expected a number ≥ 0",
                self.depth_window
            );
        }
        Ok(LiftSettings {
            point_budget: self.points,
            pixel_budget: self.pixels,
            edge_rtol: self.edge_rtol,
            erode: !self.no_erode,
            depth_window: self.depth_window,
            ..LiftSettings::default()
        })
    }
}

/// Lifts a bundle in memory with a progress bar.
pub fn lift_bundle(
    dir: &Path,
    manifest_path: &Path,
    manifest: &bundle::Manifest,
    settings: &LiftSettings,
    quiet: bool,
) -> Result<Lifted> {
    let bar = ProgressBar::with_draw_target(
        Some(manifest.frame_count as u64),
        if quiet {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    bar.set_style(
        ProgressStyle::with_template("lifting [{bar:30}] {pos}/{len} frames  {elapsed}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let lifted = lift::lift(dir, manifest_path, manifest, settings, &|| bar.inc(1))?;
    bar.finish_and_clear();
    Ok(lifted)
}

/// Runs the command.
pub fn run(args: LiftArgs) -> Result<u8> {
    let settings = args.settings.settings()?;
    let (dir, manifest_path) = bundle::manifest_location(&args.bundle);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    if !manifest.observations.has_raw() {
        anyhow::bail!(
            "{}: observations give no raw form (point_maps or depth, with masks or label_masks); nothing to lift",
            manifest_path.display()
        );
    }
    let lifted = lift_bundle(
        &dir,
        &manifest_path,
        &manifest,
        &settings,
        args.quiet || args.json,
    )?;
    // Every file goes into place atomically; the manifest, which makes them visible, goes last.
    for f in lifted.objects.iter().chain(&lifted.humans) {
        let path = dir.join(&f.path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        write_atomic(&path, &f.npz.finish())?;
    }
    let report = serde_json::to_string_pretty(&lifted.report)? + "\n";
    write_atomic(&dir.join("lift_report.json"), report.as_bytes())?;
    lifted.apply_to(&mut manifest);
    let text = serde_json::to_string_pretty(&manifest)? + "\n";
    write_atomic(&manifest_path, text.as_bytes())?;
    let mut written: Vec<&str> = lifted
        .objects
        .iter()
        .chain(&lifted.humans)
        .map(|f| f.path.as_str())
        .collect();
    written.push("lift_report.json");
    crate::fsutil::record_written(&dir, &written);
    if args.json {
        print!("{report}");
    } else {
        print!("{}", lifted.report.summary());
        for w in lifted.report.warnings() {
            eprintln!("warning: {w}");
        }
        eprintln!(
            "wrote {} lifted file(s), lift_report.json and the updated {}",
            lifted.objects.len() + lifted.humans.len(),
            manifest_path.display()
        );
    }
    Ok(crate::exit::OK)
}
