//! `hoipage demo`: synthesize the default scene, optimise it, evaluate it. Offline.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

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

/// Runs the command: each stage is the same code as its own subcommand.
pub fn run(args: DemoArgs) -> Result<u8> {
    let start = Instant::now();
    // The whole folder is written beside its target and moved into place at the end.
    let out = crate::fsutil::open_output(&args.output, bundle::OutputKind::Demo, args.force, &[])?;
    let bundle_dir = out.path("bundle");
    let result_dir = out.path("result");
    eprintln!(
        "1/3 synthesizing scene {:?} (seed {})",
        args.scene, args.seed
    );
    synth::synthesize(
        &args.scene,
        &bundle_dir,
        args.seed,
        &synth::NoiseSettings::default(),
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    eprintln!("2/3 optimizing");
    // The optimiser runs as its own process so that Ctrl-C keeps its best-so-far behaviour.
    let exe = std::env::current_exe()?;
    let status = Command::new(exe)
        .arg("optimize")
        .arg(&bundle_dir)
        .arg("-o")
        .arg(&result_dir)
        .status()?;
    if !status.success() {
        anyhow::bail!("the optimisation failed ({status})");
    }
    eprintln!("3/3 evaluating");
    let (e, _) = super::eval::evaluate_result(&result_dir, None)?;
    let dir = out.commit()?;
    let bundle_dir = dir.join("bundle");
    let result_dir = dir.join("result");
    println!(
        "scene {} (known ground truth), {:.1} s in all:",
        args.scene,
        start.elapsed().as_secs_f64()
    );
    print!("{}", super::eval::table(&e.metrics));
    println!();
    println!("bundle:  {}", bundle_dir.display());
    println!("result:  {} (poses.npy, result.json)", result_dir.display());
    println!("metrics: hoipage eval {} --json", result_dir.display());
    Ok(crate::exit::OK)
}
