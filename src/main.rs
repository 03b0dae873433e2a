//! The `hoipage` command line: parse flags, call the library crates, print for people.

mod commands;
mod progress;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// hoipage turns part affordance graphs and upstream model outputs into 4D human–object
/// interactions.
#[derive(Parser)]
#[command(
    name = "hoipage",
    version,
    about,
    long_about = None,
    propagate_version = true,
    after_help = "Example:\n  hoipage pag check assets/pag/umbrella_suitcase.json"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Part affordance graphs: check (and repair) an LLM's reply.
    #[command(
        subcommand,
        after_help = "Example:\n  hoipage pag check --repair reply.txt -o pag.json"
    )]
    Pag(commands::pag::PagCommand),
    /// Bundles from your own pieces: `bundle new` writes one from a PAG, meshes, labels,
    /// motions or clips and a camera; `bundle check` reports what a fit would stumble on
    /// (docs/bundle.md §11).
    #[command(
        subcommand,
        after_help = "Example:\n  hoipage bundle new -o chair_sit --pag pag.json --mesh \"chair=chair.obj\" \\\n    --clip \"person 1=sit\" --start \"person 1=0,1.0,3.2\" --frames 49 --fps 8\n  hoipage bundle check chair_sit"
    )]
    Bundle(commands::bundle::BundleCommand),
    /// Ask an LLM (any OpenAI-compatible endpoint) for a part affordance graph and the video
    /// prompt; invalid replies are sent back with the validation report (docs/plan.md).
    ///
    /// The API key is read from HOIPAGE_LLM_API_KEY (or OPENAI_API_KEY) only, and never printed.
    #[command(
        after_help = "Example:\n  HOIPAGE_LLM_API_KEY=... hoipage plan --objects suitcase,umbrella \\\n    --prompt \"a person drags a suitcase and holds an umbrella\" -o pag.json\n  hoipage plan --reply saved_reply.txt -o pag.json"
    )]
    Plan(commands::plan::PlanArgs),
    /// Lift raw observations (point maps or depth maps, masks) to per-object, per-part and
    /// per-person point and pixel sets, written into the bundle with a report (docs/lift.md).
    #[command(after_help = "Example:\n  hoipage lift my_bundle --points 2000")]
    Lift(commands::lift::LiftArgs),
    /// Fit per-frame point-map alignments (scale, rotation, translation) to the people's fixed
    /// meshes: a Geman–McClure 3D term and a 2D mask term, as the paper (docs/align.md).
    #[command(after_help = "Example:\n  hoipage lift my_bundle && hoipage align my_bundle")]
    Align(commands::align::AlignArgs),
    /// Ground PAG part names on an object mesh: render 8 views for a part detector, vote its
    /// masks onto sampled surface points, or read named parts from the mesh (docs/segment.md).
    #[command(
        after_help = "Example:\n  hoipage segment suitcase.obj --parts handle,wheels --render views/\n  hoipage segment suitcase.obj --parts handle,wheels --masks views/ -o labels/\n  hoipage segment suitcase.obj --parts handle,wheels --from-names --bundle b --object suitcase"
    )]
    Segment(commands::segment::SegmentArgs),
    /// Fit every object's pose in every frame to a bundle (docs/bundle.md), with restarts.
    ///
    /// Writes a result folder: result.json (settings, loss history, chosen restart, timings)
    /// and poses.npy (objects × frames × 4 × 4). Ctrl-C stops and keeps the best so far.
    #[command(after_help = "Example:\n  hoipage optimize my_bundle -o my_bundle/result --json")]
    Optimize(commands::optimize::OptimizeArgs),
    /// Time the objective and a full optimisation on the standard scene.
    ///
    /// The baseline, measured in the same run, is the exact objective with the reference's
    /// settings.
    #[command(after_help = "Example:\n  hoipage bench --scene tests/data/refscene")]
    Bench(commands::bench::BenchArgs),
    /// Write a synthetic bundle with known ground truth (docs/synth.md).
    ///
    /// The shipped body plays a clip, procedural objects with named parts follow the hands, a
    /// virtual camera films them, and the upstream models' errors are simulated: depth noise,
    /// point-map drift, mask boundary errors, part confusion, missed detections.
    #[command(
        after_help = "Example:\n  hoipage synth suitcase-umbrella -o scenes/su --seed 3\n  hoipage synth --list"
    )]
    Synth(commands::synth::SynthArgs),
    /// The paper's metrics of results: smoothness, non-collision, contact, part-level contact,
    /// diversity, and pose errors against ground truth (docs/metrics.md).
    #[command(
        after_help = "Example:\n  hoipage eval out/demo/result\n  hoipage eval run_a run_b run_c --json"
    )]
    Eval(commands::eval::EvalArgs),
    /// Synthesize the default scene, optimise it and evaluate it, offline, in well under a minute.
    #[command(after_help = "Example:\n  hoipage demo -o out/demo")]
    Demo(commands::demo::DemoArgs),
    /// Fit many bundles: resumable, sharded across processes or a Slurm job array, with an
    /// aggregated report (docs/batch.md).
    #[command(
        after_help = "Example:\n  hoipage batch bundles/ -o out/batch\n  hoipage batch jobs.jsonl -o out/batch --shard 0/4\n  hoipage batch jobs.jsonl -o /scratch/batch --slurm --partition cpu --time 4:00:00\n  hoipage batch status out/batch\n  hoipage batch report out/batch --group-by ablation"
    )]
    Batch(commands::batch::BatchArgs),
    /// Export a result to glTF (Blender, Unity, Unreal), a Blender set-up script, an OBJ
    /// sequence, or npz (docs/export.md).
    #[command(
        after_help = "Example:\n  hoipage export out/demo/result -o scene.glb\n  hoipage export out/demo/result --format blend-script -o scene.py\n  blender --python scene.py\n  hoipage export out/demo/result --format obj -o frames/"
    )]
    Export(commands::export::ExportArgs),
    /// Render a result to PNG frames (and GIFs) from fixed views, without a display.
    #[command(
        after_help = "Example:\n  hoipage render out/demo/result -o out/frames --views 3 --gif"
    )]
    Render(commands::render::RenderArgs),
    /// Watch results in a window: orbit, timeline, part colours, contacts, losses.
    #[command(after_help = "Example:\n  hoipage view out/demo/result out/demo/bundle")]
    View(commands::view::ViewArgs),
}

/// Exit codes shared by all subcommands.
pub mod exit {
    /// Success; for checks, the input is valid.
    pub const OK: u8 = 0;
    /// The input was read but is invalid.
    pub const INVALID: u8 = 1;
    /// Usage or I/O error.
    pub const USAGE_OR_IO: u8 = 2;
}

fn main() -> ExitCode {
    // Like other command-line tools, end quietly when a reader closes the pipe
    // (`hoipage … | head`) instead of panicking on the failed write.
    #[cfg(unix)]
    #[allow(unsafe_code)]
    // SAFETY: restoring the default action of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Pag(cmd) => commands::pag::run(cmd),
        Command::Bundle(cmd) => commands::bundle::run(cmd),
        Command::Plan(args) => commands::plan::run(args),
        Command::Lift(args) => commands::lift::run(args),
        Command::Align(args) => commands::align::run(args),
        Command::Segment(args) => commands::segment::run(args),
        Command::Optimize(args) => commands::optimize::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Synth(args) => commands::synth::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Batch(args) => commands::batch::run(args),
        Command::Export(args) => commands::export::run(args),
        Command::Render(args) => commands::render::run(args),
        Command::View(args) => commands::view::run(args),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(err) => {
            eprintln!("hoipage: error: {err:#}");
            ExitCode::from(exit::USAGE_OR_IO)
        }
    }
}
