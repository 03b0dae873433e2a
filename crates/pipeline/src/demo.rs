//! The demo: synthesize a scene with known ground truth, fit it and evaluate it, in one folder,
//! offline. Each stage is the same library call as its own command.

use crate::error::Result;
use crate::eval::{Evaluated, evaluate_result};
use crate::fs::open_output;
use crate::optimize::{OptimizeOptions, OptimizeOutcome, optimize};
use crate::progress::Progress;
use crate::synth::{SynthOptions, synthesize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// The scene (one of [`synth::scenes::SUITE`]).
    pub scene: String,
    /// Seed of the simulated observation errors.
    pub seed: u64,
    /// Replace an earlier demo folder at the output.
    pub force: bool,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            scene: "suitcase-carry".into(),
            seed: 0,
            force: false,
        }
    }
}

/// What [`demo`] did.
#[derive(Debug)]
pub struct DemoOutcome {
    /// The demo folder, in place.
    pub dir: PathBuf,
    /// Its bundle folder.
    pub bundle: PathBuf,
    /// Its result folder.
    pub result: PathBuf,
    /// The fit.
    pub optimized: OptimizeOutcome,
    /// The result's metrics (read where it was written, before the folder moved into place).
    pub evaluated: Evaluated,
    /// Seconds in all.
    pub seconds: f64,
}

/// Runs the demo into the folder `output` (`bundle/` and `result/` inside it). The whole folder
/// is written beside its target and moved into place at the end; `cancel` stops the fit with
/// its best so far, which is then evaluated.
pub fn demo(
    output: &Path,
    options: &DemoOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<DemoOutcome> {
    let start = Instant::now();
    let out = open_output(
        output,
        bundle::OutputKind::Demo,
        options.force,
        &[],
        progress,
    )?;
    let bundle_dir = out.path("bundle");
    let result_dir = out.path("result");
    progress.note(&format!(
        "1/3 synthesizing scene {:?} (seed {})",
        options.scene, options.seed
    ));
    synthesize(
        &bundle_dir,
        &SynthOptions {
            scene: options.scene.clone(),
            seed: options.seed,
            ..SynthOptions::default()
        },
        progress,
    )?;
    progress.note("2/3 optimizing");
    let optimized = optimize(
        &bundle_dir,
        &OptimizeOptions {
            output: Some(result_dir.clone()),
            ..OptimizeOptions::default()
        },
        progress,
        cancel,
    )?;
    progress.note("3/3 evaluating");
    let (evaluated, _) = evaluate_result(&result_dir, None)?;
    let dir = out.commit()?;
    Ok(DemoOutcome {
        bundle: dir.join("bundle"),
        result: dir.join("result"),
        dir,
        optimized,
        evaluated,
        seconds: start.elapsed().as_secs_f64(),
    })
}
