//! `hoipage demo`: synthesize the default scene, optimise it, evaluate it. Offline.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Flags of `hoipage demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where to write the bundle and the result: a new or empty folder, or an earlier demo folder
    /// with --force (docs/outputs.md).
    #[arg(short, long, value_name = "DIR", default_value = "out/demo")]
    pub output: PathBuf,
    /// Replace an earlier demo folder at the output (only one hoipage wrote, holding nothing
    /// else).
    #[arg(long)]
    pub force: bool,
    /// The scene (see `hoipage synth --list`).
    #[arg(long, default_value = "suitcase-carry")]
    pub scene: String,
    /// Seed of the simulated observation errors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs the command: each stage is the same library call as its own subcommand.
pub fn run(args: DemoArgs) -> Result<u8> {
    let progress = crate::progress::Bars::new(false, false);
    let o = pipeline::demo(
        &args.output,
        &pipeline::DemoOptions {
            scene: args.scene.clone(),
            seed: args.seed,
            force: args.force,
        },
        &progress,
        crate::progress::cancel_flag(),
    )?;
    super::optimize::print_outcome(
        &o.optimized,
        pipeline::OptimizeOptions::default().steps,
        false,
        false,
    )?;
    println!(
        "scene {} (known ground truth), {:.1} s in all:",
        args.scene, o.seconds
    );
    print!("{}", super::eval::table(&o.evaluated.metrics));
    println!();
    println!("bundle:  {}", o.bundle.display());
    println!("result:  {} (poses.npy, result.json)", o.result.display());
    println!("metrics: hoipage eval {} --json", o.result.display());
    Ok(crate::exit::OK)
}
