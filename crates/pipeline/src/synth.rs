//! Synthetic bundles with known ground truth (docs/synth.md), written under the output policy.

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::Progress;
use std::path::{Path, PathBuf};
use synth::{NoiseSettings, ObservationForm};

/// What to synthesize.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// The scene (one of [`synth::scenes::SUITE`]).
    pub scene: String,
    /// Seed of the simulated observation errors.
    pub seed: u64,
    /// The simulated upstream errors.
    pub noise: NoiseSettings,
    /// Lifted sets, or raw point maps and masks.
    pub form: ObservationForm,
    /// Replace an earlier bundle folder at the output.
    pub force: bool,
    /// Also write the video's shaded RGB frames (`video/frame_NNNNN.png`), for overlays.
    pub video: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            scene: "suitcase-carry".into(),
            seed: 0,
            noise: NoiseSettings::default(),
            form: ObservationForm::Lifted,
            force: false,
            video: false,
        }
    }
}

/// Checks the noise settings: non-negative, and probabilities at most 1.
pub fn check_noise(noise: &NoiseSettings) -> Result<()> {
    for (name, v) in [
        ("--depth-noise", noise.depth_noise),
        ("--scale-drift", noise.scale_drift),
        ("--offset-drift", noise.offset_drift),
        ("--part-confusion", noise.part_confusion),
        ("--missing-frames", noise.missing_frames),
        ("--rotation-drift-deg", noise.rotation_drift_deg),
        ("--body-sink", noise.body_sink),
    ] {
        if !(v.is_finite() && v >= 0.0)
            || (name.ends_with("confusion") || name.ends_with("frames")) && v > 1.0
        {
            return Err(PipelineError::Options(format!(
                "{name} {v}: expected a non-negative number (a probability for --part-confusion and --missing-frames)"
            )));
        }
    }
    Ok(())
}

/// Writes the bundle of scene `options.scene` into the folder `output`; returns its
/// `scene.json`.
pub fn synthesize(
    output: &Path,
    options: &SynthOptions,
    progress: &dyn Progress,
) -> Result<PathBuf> {
    check_noise(&options.noise)?;
    if synth::scenes::scene(&options.scene).is_none() {
        return Err(PipelineError::Options(format!(
            "unknown scene {:?}; the scenes are: {}",
            options.scene,
            synth::scenes::SUITE.join(", ")
        )));
    }
    let out = open_output(
        output,
        bundle::OutputKind::Bundle,
        options.force,
        &[],
        progress,
    )?;
    synth::synthesize_as(
        &options.scene,
        out,
        options.seed,
        &options.noise,
        options.form,
        options.video,
    )
    .map_err(|e| match e {
        synth::SynthError::Bundle(b) => PipelineError::Bundle(b),
        other => PipelineError::Options(other.to_string()),
    })
}
