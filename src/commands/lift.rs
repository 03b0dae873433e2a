//! `hoipage lift`: raw observations (point maps or depth, masks) → lifted point and pixel sets,
//! written into the bundle (docs/lift.md).

use anyhow::Result;
use clap::Args;
use lift::LiftSettings;
use std::path::PathBuf;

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
        let settings = LiftSettings {
            point_budget: self.points,
            pixel_budget: self.pixels,
            edge_rtol: self.edge_rtol,
            erode: !self.no_erode,
            depth_window: self.depth_window,
            ..LiftSettings::default()
        };
        pipeline::lift::check_lift_settings(&settings)?;
        Ok(settings)
    }
}

/// Runs the command.
pub fn run(args: LiftArgs) -> Result<u8> {
    let settings = args.settings.settings()?;
    let progress = crate::progress::Bars::new(args.quiet, args.json);
    let o = pipeline::lift_bundle(&args.bundle, &settings, &progress)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&o.lifted.report)?);
    } else {
        print!("{}", o.lifted.report.summary());
        for w in o.lifted.report.warnings() {
            eprintln!("warning: {w}");
        }
        eprintln!(
            "wrote {} lifted file(s), lift_report.json and the updated {}",
            o.written.len() - 1,
            o.manifest_path.display()
        );
    }
    Ok(crate::exit::OK)
}
