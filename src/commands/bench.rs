//! `hoipage bench`: times the objective and a full optimisation on the standard scene (the
//! reference's conformance scene: 49 frames, a 5,000-point object, a 10,475-vertex person,
//! 2,000 observed points per frame), with the exact reference-compatible objective as the
//! baseline measured in the same run.

use crate::exit;
use anyhow::{Context, Result};
use clap::Args;
use optim::{
    IndexSettings, Objective, ObjectiveSettings, PoseGradient, SolverSettings, optimize_restarts,
};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Flags of `hoipage bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The scene folder (scene.npz and pag.json in the reference's conformance layout).
    #[arg(long, default_value = "tests/data/refscene")]
    pub scene: PathBuf,
    /// Objective evaluations timed per configuration.
    #[arg(long, default_value_t = 20)]
    pub evaluations: usize,
    /// Restarts of the full optimisation.
    #[arg(long, default_value_t = 4)]
    pub restarts: usize,
    /// Steps of the full optimisation.
    #[arg(long, default_value_t = 600)]
    pub steps: usize,
    /// Skip the full optimisation.
    #[arg(long)]
    pub no_full: bool,
    /// Run the full optimisation with the reference's settings (exact, constant rate, untied)
    /// instead of hoipage's defaults.
    #[arg(long)]
    pub reference: bool,
}

/// Runs the command.
pub fn run(args: BenchArgs) -> Result<u8> {
    let threads = rayon::current_num_threads();
    println!("scene {}; {} threads", args.scene.display(), threads);
    let mut per_eval = Vec::new();
    let closer = ObjectiveSettings {
        contact_side: optim::settings::ContactSide::Closer,
        ..Default::default()
    };
    for (name, index, settings) in [
        (
            "exact (reference settings)",
            IndexSettings::exact(),
            ObjectiveSettings::reference(),
        ),
        ("default (grids, budgets)", IndexSettings::default(), closer),
    ] {
        let t0 = Instant::now();
        let (problem, poses) = optim::refscene::load(&args.scene, index)
            .with_context(|| format!("loading {}", args.scene.display()))?;
        let build = t0.elapsed().as_secs_f64();
        let objective = Objective::standard(settings);
        let mut grad = PoseGradient::zeros_like(&poses);
        objective.evaluate(&problem, &poses, 0, 600, &mut grad);
        let t1 = Instant::now();
        for i in 0..args.evaluations {
            objective.evaluate(&problem, &poses, i, 600, &mut grad);
        }
        let ms = t1.elapsed().as_secs_f64() * 1000.0 / args.evaluations.max(1) as f64;
        println!(
            "{name:28} {ms:9.2} ms per evaluation with gradient (one thread), setup {build:.2} s"
        );
        per_eval.push(ms);
    }
    println!(
        "{:28} {:9.1}× faster than exact",
        "default vs exact",
        per_eval[0] / per_eval[1]
    );
    if !args.no_full {
        let index = if args.reference {
            IndexSettings::exact()
        } else {
            IndexSettings::default()
        };
        let (problem, _) = optim::refscene::load(&args.scene, index)?;
        // The scene's PAG names the left hand for the wheels although the scene was made with
        // the reference's closer-side rule (its README: the right hand is used for both edges).
        let settings = if args.reference {
            ObjectiveSettings::reference()
        } else {
            ObjectiveSettings {
                contact_side: optim::settings::ContactSide::Closer,
                ..Default::default()
            }
        };
        let solver = if args.reference {
            SolverSettings::reference()
        } else {
            SolverSettings::default()
        };
        let objective = Objective::standard(settings);
        let yaws: Vec<Vec<f64>> = (0..args.restarts)
            .map(|k| vec![360.0 * k as f64 / args.restarts as f64])
            .collect();
        // The reference scene's object is stored upright in the world's axes: no turn at yaw 0.
        let inits = optim::InitialRotations::from_yaws(
            &yaws,
            &[optim::UprightFrame::OPENCV_WORLD],
            optim::UprightFrame::OPENCV_WORLD,
        );
        let cancel = AtomicBool::new(false);
        let t = Instant::now();
        let results = optimize_restarts(
            &problem,
            &objective,
            &inits,
            // The fixed workload of the figures (every restart to the end): the screening of
            // `optimize` would make it a different one.
            &SolverSettings {
                steps: args.steps,
                screening: optim::Screening::NONE,
                ..solver
            },
            &cancel,
            &|_, _, _| {},
        );
        let secs = t.elapsed().as_secs_f64();
        let best = optim::best_restart(&results).unwrap_or(0);
        println!(
            "full optimisation: {} restarts × {} steps in {secs:.1} s ({:.1} ms per step per restart, wall); best final loss {:.6}",
            args.restarts,
            args.steps,
            secs * 1000.0 / args.steps as f64 / args.restarts as f64
                * threads.min(args.restarts) as f64,
            results[best].final_evaluation.total
        );
        // Where the time goes at the poses the restarts reached.
        for r in &results {
            let mut line = format!(
                "  restart {} final loss {:.4}:",
                r.index, r.final_evaluation.total
            );
            for (term, _) in &objective.terms {
                let t = Instant::now();
                let _ = objective.evaluate_term(term.name(), &problem, &r.poses);
                line += &format!(
                    " {} {:.1}ms",
                    term.name(),
                    t.elapsed().as_secs_f64() * 1000.0
                );
            }
            println!("{line}");
            let terms: Vec<String> = r
                .final_evaluation
                .terms
                .iter()
                .map(|(n, v, w)| format!("{n}={:.3e}", v * w))
                .collect();
            println!("    weighted: {}", terms.join(" "));
        }
    }
    Ok(exit::OK)
}
