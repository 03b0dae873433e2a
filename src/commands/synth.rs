//! `hoipage synth`: write a synthetic bundle whose true answer is known.

use anyhow::{Result, anyhow};
use clap::Args;
use std::path::PathBuf;
use synth::NoiseSettings;

/// Flags of `hoipage synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The scene (see --list).
    #[arg(required_unless_present = "list")]
    pub scene: Option<String>,
    /// Where to write the bundle folder: new or empty, or an earlier synthetic bundle with
    /// --force (docs/outputs.md).
    #[arg(short, long, value_name = "DIR", required_unless_present = "list")]
    pub output: Option<PathBuf>,
    /// Replace an earlier bundle that hoipage synth wrote at the output (holding nothing else).
    #[arg(long)]
    pub force: bool,
    /// Seed of the simulated observation errors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exact observations (visible surfaces only, no other error).
    #[arg(long)]
    pub clean: bool,
    /// Depth noise, as a fraction of the depth [default: 0.003].
    #[arg(long)]
    pub depth_noise: Option<f64>,
    /// Point-map scale drift per frame (std of its log) [default: 0.005].
    #[arg(long)]
    pub scale_drift: Option<f64>,
    /// Point-map offset drift per frame, metres [default: 0.005].
    #[arg(long)]
    pub offset_drift: Option<f64>,
    /// Masks grow or shrink by up to this many pixels [default: 2].
    #[arg(long)]
    pub mask_boundary_px: Option<usize>,
    /// Part-label confusion probability [default: 0.05].
    #[arg(long)]
    pub part_confusion: Option<f64>,
    /// Probability of a missed detection per object and frame [default: 0.04].
    #[arg(long)]
    pub missing_frames: Option<f64>,
    /// Point-map rotation drift per frame, degrees [default: 0].
    #[arg(long)]
    pub rotation_drift_deg: Option<f64>,
    /// The bundle's people sit and stand this many metres lower than the video's, as a tracked
    /// body sinks into seats and floors [default: 0].
    #[arg(long, value_name = "METRES")]
    pub body_sink: Option<f64>,
    /// Write raw observations (a point map and a label mask per frame, people included) for
    /// `hoipage lift` and `hoipage align`, instead of lifted sets.
    #[arg(long)]
    pub raw: bool,
    /// Also write the video's shaded RGB frames (video/frame_NNNNN.png, the manifest's
    /// "video"), for `hoipage render --overlay`.
    #[arg(long)]
    pub video: bool,
    /// List the scenes and exit.
    #[arg(long)]
    pub list: bool,
}

impl SynthArgs {
    /// The noise the flags ask for.
    pub fn noise(&self) -> NoiseSettings {
        let mut n = if self.clean {
            NoiseSettings::none()
        } else {
            NoiseSettings::default()
        };
        if let Some(v) = self.depth_noise {
            n.depth_noise = v;
        }
        if let Some(v) = self.scale_drift {
            n.scale_drift = v;
        }
        if let Some(v) = self.offset_drift {
            n.offset_drift = v;
        }
        if let Some(v) = self.mask_boundary_px {
            n.mask_boundary_px = v;
        }
        if let Some(v) = self.part_confusion {
            n.part_confusion = v;
        }
        if let Some(v) = self.missing_frames {
            n.missing_frames = v;
        }
        if let Some(v) = self.rotation_drift_deg {
            n.rotation_drift_deg = v;
        }
        if let Some(v) = self.body_sink {
            n.body_sink = v;
        }
        n
    }
}

/// Runs the command.
pub fn run(args: SynthArgs) -> Result<u8> {
    if args.list {
        for name in synth::scenes::SUITE {
            let s = synth::scenes::scene(name).expect("suite scenes exist");
            println!("{name:<18} {}", s.description);
        }
        return Ok(crate::exit::OK);
    }
    let (Some(scene), Some(out)) = (&args.scene, &args.output) else {
        return Err(anyhow!("give a SCENE and -o DIR (or --list)"));
    };
    let form = if args.raw {
        synth::ObservationForm::Raw
    } else {
        synth::ObservationForm::Lifted
    };
    let manifest = pipeline::synthesize(
        out,
        &pipeline::SynthOptions {
            scene: scene.clone(),
            seed: args.seed,
            noise: args.noise(),
            form,
            force: args.force,
            video: args.video,
        },
        &crate::progress::Bars::new(false, false),
    )?;
    eprintln!("wrote {}", manifest.display());
    Ok(crate::exit::OK)
}
