//! `hoipage align`: per-frame point-map alignment against the fixed people (docs/align.md).

use align::AlignSettings;
use anyhow::Result;
use clap::Args;
use pipeline::AlignOptions;
use std::path::PathBuf;

/// Flags of `hoipage align`.
#[derive(Args, Debug)]
pub struct AlignArgs {
    /// The bundle folder or its scene.json (with lifted people: run `hoipage lift` first).
    pub bundle: PathBuf,
    /// Adam steps.
    #[arg(long, default_value_t = AlignSettings::default().steps)]
    pub steps: usize,
    /// Adam step size.
    #[arg(long, default_value_t = AlignSettings::default().learning_rate)]
    pub learning_rate: f64,
    /// Weight of the temporal smoothness term; 0 aligns every frame on its own (the reference).
    #[arg(long, default_value_t = AlignSettings::default().smoothness)]
    pub smoothness: f64,
    /// Start from the identity, as the reference, instead of the best scale of a sweep.
    #[arg(long)]
    pub no_scale_sweep: bool,
    /// Mask pixels per person and frame in the 2D term (even subsampling); 0 uses all.
    #[arg(long, default_value_t = 2000)]
    pub pixels: usize,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(args: AlignArgs) -> Result<u8> {
    let options = AlignOptions {
        settings: AlignSettings {
            steps: args.steps,
            learning_rate: args.learning_rate,
            smoothness: args.smoothness,
            scale_sweep: !args.no_scale_sweep,
            ..AlignSettings::default()
        },
        pixels: args.pixels,
    };
    let progress = crate::progress::Bars::new(args.quiet, args.json);
    let o = pipeline::align_bundle(
        &args.bundle,
        &options,
        &progress,
        crate::progress::cancel_flag(),
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&o.report)?);
        return Ok(crate::exit::OK);
    }
    let med = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(f64::total_cmp);
        if v.is_empty() { 0.0 } else { v[v.len() / 2] }
    };
    let obs: Vec<&align::FrameReport> = o.fit.frames.iter().filter(|f| f.observed).collect();
    println!(
        "aligned {} frames ({} observed): median RMS 3D {:.1} → {:.1} cm, 2D {:.1} → {:.1} px; scale {:.3}–{:.3}",
        o.fit.frames.len(),
        obs.len(),
        100.0 * med(obs.iter().map(|f| f.rms_3d[0]).collect()),
        100.0 * med(obs.iter().map(|f| f.rms_3d[1]).collect()),
        med(obs.iter().map(|f| f.rms_2d[0]).collect()),
        med(obs.iter().map(|f| f.rms_2d[1]).collect()),
        o.fit
            .transforms
            .iter()
            .map(|x| x.scale)
            .fold(f64::INFINITY, f64::min),
        o.fit.transforms.iter().map(|x| x.scale).fold(0.0, f64::max),
    );
    if let Some(g) = &o.against_truth {
        println!(
            "against the true alignment: scale error median {:.2} %, rotation {:.2}°, point error at the people median {:.2} cm, max {:.2} cm",
            g["scale_error_pct_median"].as_f64().unwrap_or(0.0),
            g["rotation_error_deg_median"].as_f64().unwrap_or(0.0),
            g["point_error_cm_median"].as_f64().unwrap_or(0.0),
            g["point_error_cm_max"].as_f64().unwrap_or(0.0),
        );
    }
    if let Some(old) = &o.replaced {
        eprintln!("note: the manifest's alignment {old:?} was replaced");
    }
    eprintln!(
        "wrote alignment.npy, align_report.json and the updated {}",
        o.manifest_path.display()
    );
    Ok(crate::exit::OK)
}
