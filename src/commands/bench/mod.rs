//! `hoipage bench`: times the objective and a full optimisation on the standard scene (the
//! reference's conformance scene: 49 frames, a 5,000-point object, a 10,475-vertex person,
//! 2,000 observed points per frame), with the exact reference-compatible objective as the
//! baseline measured in the same run.

mod scaling;

use crate::exit;
use anyhow::{Context, Result};
use clap::Args;
use optim::{
    IndexSettings, Objective, ObjectiveSettings, PoseGradient, SolverSettings, optimize_restarts,
};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Flags of `hoipage bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The scene folder (scene.npz and pag.json in the reference's conformance layout).
    #[arg(long, default_value = "tests/data/refscene")]
    pub scene: PathBuf,
    /// Objective evaluations timed per configuration (20; 5 per case with `--scaling`).
    #[arg(long)]
    pub evaluations: Option<usize>,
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
    /// Print one JSON document (machine, per-term times, ratios against the exact baseline)
    /// instead of text, so that a regression shows as a ratio between two runs.
    #[arg(long)]
    pub json: bool,
    /// Instead of the standard bench, the scaling table: one evaluation's time and the peak
    /// memory as frames, object points, mask pixels, people and objects grow, each case in a
    /// process of its own, as ratios to the scene itself.
    #[arg(long)]
    pub scaling: bool,
    /// One case of `--scaling` (its sizes as JSON), measured in this process: the parent's
    /// child.
    #[arg(long, hide = true)]
    pub scaling_case: Option<String>,
    /// With `--scaling-case`: the exact configuration instead of the default.
    #[arg(long, hide = true)]
    pub scaling_exact: bool,
}

/// What `hoipage bench --json` prints.
#[derive(Serialize)]
struct BenchReport {
    /// Format version.
    hoipage_bench: u32,
    /// hoipage's version.
    version: &'static str,
    /// Seconds since 1970 (UTC) when the run started.
    unix_time: u64,
    /// Where it ran.
    machine: Machine,
    /// The scene folder.
    scene: String,
    /// Evaluations timed per configuration and term.
    evaluations: usize,
    /// The exact reference-compatible objective (the baseline), then hoipage's default, then the
    /// default with the coarse budgets of the first steps.
    configurations: Vec<ConfigurationTiming>,
    /// Baseline time over default time, for a whole evaluation.
    default_speedup: f64,
    /// The full optimisation, unless `--no-full`.
    full: Option<FullTiming>,
}

/// The machine of a run.
#[derive(Serialize)]
struct Machine {
    /// Rayon's threads (the full optimisation's parallelism).
    threads: usize,
    /// The CPU's model name, where the system says it.
    cpu: Option<String>,
    /// Operating system and architecture.
    os: String,
}

/// One configuration's times, one thread, at the scene's initial poses.
#[derive(Serialize)]
struct ConfigurationTiming {
    /// Its name.
    name: &'static str,
    /// Loading and index building, seconds.
    setup_s: f64,
    /// A whole evaluation (every term with its gradient), milliseconds.
    ms_per_evaluation: f64,
    /// The same on all of the machine's threads (the terms, and the 3D terms' frames, run in
    /// parallel as when one restart runs alone), milliseconds.
    ms_per_evaluation_all_threads: f64,
    /// Each term with its gradient, milliseconds; with the baseline's time over this one.
    terms: Vec<TermTiming>,
}

/// One term's time.
#[derive(Serialize)]
struct TermTiming {
    /// The term's name (the reference's), or `(contact groups)`: the resolution of the contact
    /// edges that every evaluation does once and its terms share (not counted in theirs).
    term: &'static str,
    /// Milliseconds per evaluation with gradient.
    ms: f64,
    /// The baseline's time for this term over this one (1 for the baseline itself).
    speedup: f64,
}

/// The full optimisation's wall time.
#[derive(Serialize)]
struct FullTiming {
    /// The settings: "default" or "reference".
    settings: &'static str,
    /// Restarts.
    restarts: usize,
    /// Steps per restart.
    steps: usize,
    /// Wall seconds.
    seconds: f64,
    /// The best restart's final loss.
    best_loss: f64,
    /// The default fit on the same scene, with this fixed workload as its baseline (none with
    /// `--reference`).
    default_fit: Option<DefaultFitTiming>,
}

/// The default fit's wall time: what `hoipage optimize` runs after loading.
#[derive(Serialize)]
struct DefaultFitTiming {
    /// The global pose search, seconds.
    search_s: f64,
    /// The restarts from its paths (screened, coarse to fine), seconds.
    refine_s: f64,
    /// Both, seconds.
    seconds: f64,
    /// Restarts started (one per search path).
    restarts: usize,
    /// Restarts the screening let run to the end.
    restarts_to_the_end: usize,
    /// The final loss of the poses chosen per interaction component.
    final_loss: f64,
    /// The fixed workload's time over this one.
    speedup: f64,
}

/// This machine.
/// The bench's name for the contact groups' resolution, timed next to the terms.
const CONTACT_GROUPS: &str = "(contact groups)";

fn machine() -> Machine {
    Machine {
        threads: rayon::current_num_threads(),
        cpu: cpu_name(),
        os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
    }
}

/// The CPU's model name from `/proc/cpuinfo`, where there is one.
fn cpu_name() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .find_map(|l| l.strip_prefix("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, name)| name.trim().to_string())
}

/// Milliseconds per call of `f`, over `n` calls after one warm-up call.
fn time_ms(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    let t = Instant::now();
    for _ in 0..n.max(1) {
        f();
    }
    t.elapsed().as_secs_f64() * 1000.0 / n.max(1) as f64
}

/// Runs the command.
pub fn run(args: BenchArgs) -> Result<u8> {
    if let Some(case) = &args.scaling_case {
        let size: scaling::SceneSize =
            serde_json::from_str(case).context("--scaling-case: sizes as JSON")?;
        let timing = scaling::measure(
            &args.scene,
            size,
            args.scaling_exact,
            args.evaluations.unwrap_or(5),
        )?;
        println!("{}", serde_json::to_string(&timing)?);
        return Ok(exit::OK);
    }
    if args.scaling {
        return scaling::run(&args);
    }
    let evaluations = args.evaluations.unwrap_or(20);
    let threads = rayon::current_num_threads();
    let say = |line: String| {
        if !args.json {
            println!("{line}");
        }
    };
    say(format!(
        "scene {}; {} threads",
        args.scene.display(),
        threads
    ));
    let unix_time = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // The per-evaluation figures are single-threaded, whatever the machine has.
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting a one-thread pool")?;
    let closer = ObjectiveSettings {
        contact_side: optim::settings::ContactSide::Closer,
        ..Default::default()
    };
    let mut configurations: Vec<ConfigurationTiming> = Vec::new();
    for (name, index, settings) in [
        (
            "exact (reference settings)",
            IndexSettings::exact(),
            ObjectiveSettings::reference(),
        ),
        ("default (grids, budgets)", IndexSettings::default(), closer),
        (
            "coarse (the first 2/3 of steps)",
            IndexSettings::default(),
            SolverSettings::default().coarse.tighten(&closer),
        ),
    ] {
        let t0 = Instant::now();
        let (problem, poses) = optim::refscene::load(&args.scene, index)
            .with_context(|| format!("loading {}", args.scene.display()))?;
        let setup_s = t0.elapsed().as_secs_f64();
        let objective = Objective::standard(settings);
        let mut grad = PoseGradient::zeros_like(&poses);
        // The solver's evaluation: at the observation corrections when the objective fits them.
        let corrections = objective
            .fits_observation_corrections()
            .then(|| optim::zero_corrections(&poses));
        let mut i = 0;
        let mut evaluate = || {
            objective.evaluate_reusing(
                &objective.settings,
                &problem,
                &poses,
                corrections.as_deref(),
                i,
                600,
                &mut grad,
                &mut optim::ContactReuse::default(),
            );
            i += 1;
        };
        let ms = one_thread.install(|| time_ms(evaluations, &mut evaluate));
        let ms_all_threads = time_ms(evaluations, &mut evaluate);
        let baseline = configurations.first();
        // The contact groups (body sides, reductions) are resolved once per evaluation and
        // shared by the terms: timed on their own, and given to each term below.
        let groups = objective.contact_groups(&problem, &poses);
        let resolution = (CONTACT_GROUPS, None);
        let terms: Vec<TermTiming> = std::iter::once(resolution)
            .chain(
                objective
                    .terms
                    .iter()
                    .map(|(t, _)| (t.name(), Some(t.name()))),
            )
            .map(|(term, name)| {
                let ms = one_thread.install(|| {
                    time_ms(evaluations, || match name {
                        None => {
                            let _ = objective.contact_groups(&problem, &poses);
                        }
                        Some(name) => {
                            let _ = objective.evaluate_term_sharing(
                                name,
                                &problem,
                                &poses,
                                Some(groups.clone()),
                            );
                        }
                    })
                });
                let base = baseline
                    .and_then(|b| b.terms.iter().find(|t| t.term == term))
                    .map_or(ms, |t| t.ms);
                TermTiming {
                    term,
                    ms,
                    speedup: base / ms.max(1e-9),
                }
            })
            .collect();
        say(format!(
            "{name:28} {ms:9.2} ms per evaluation with gradient (one thread; \
             {ms_all_threads:.2} ms on {threads}), setup {setup_s:.2} s"
        ));
        for t in &terms {
            say(format!(
                "  {:22} {:9.3} ms  {:7.1}× the exact term",
                t.term, t.ms, t.speedup
            ));
        }
        configurations.push(ConfigurationTiming {
            name,
            setup_s,
            ms_per_evaluation: ms,
            ms_per_evaluation_all_threads: ms_all_threads,
            terms,
        });
    }
    let default_speedup =
        configurations[0].ms_per_evaluation / configurations[1].ms_per_evaluation.max(1e-9);
    say(format!(
        "{:28} {:9.1}× faster than exact",
        "default vs exact", default_speedup
    ));
    let mut full = None;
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
            // The fixed workload of the figures (every restart to the end, every step on the
            // full budgets): the baseline of the default fit below.
            &SolverSettings {
                steps: args.steps,
                screening: optim::Screening::NONE,
                coarse: optim::CoarseBudgets::NONE,
                ..solver
            },
            &cancel,
            &|_, _, _| {},
        );
        let secs = t.elapsed().as_secs_f64();
        let best = optim::best_restart(&results).unwrap_or(0);
        let default_fit = if args.reference {
            None
        } else {
            Some(default_fit(
                &problem, &objective, &solver, args.steps, secs,
            )?)
        };
        full = Some(FullTiming {
            settings: if args.reference {
                "reference"
            } else {
                "default"
            },
            restarts: args.restarts,
            steps: args.steps,
            seconds: secs,
            best_loss: results[best].final_evaluation.total,
            default_fit,
        });
        say(format!(
            "full optimisation: {} restarts × {} steps in {secs:.1} s ({:.1} ms per step per restart, wall); best final loss {:.6}",
            args.restarts,
            args.steps,
            secs * 1000.0 / args.steps as f64 / args.restarts as f64
                * threads.min(args.restarts) as f64,
            results[best].final_evaluation.total
        ));
        if let Some(d) = full.as_ref().and_then(|f| f.default_fit.as_ref()) {
            say(format!(
                "default fit (the search's paths, screened, coarse to fine): {:.1} s (search {:.1} s, restarts {:.1} s; {} of {} restarts to the end), final loss {:.6}: {:.1}× faster than the {} restarts × {} steps above",
                d.seconds,
                d.search_s,
                d.refine_s,
                d.restarts_to_the_end,
                d.restarts,
                d.final_loss,
                d.speedup,
                args.restarts,
                args.steps
            ));
        }
        // Where the time goes at the poses the restarts reached.
        for r in &results {
            let mut line = format!(
                "  restart {} final loss {:.4}:",
                r.index, r.final_evaluation.total
            );
            let t = Instant::now();
            let groups = objective.contact_groups(&problem, &r.poses);
            line += &format!(
                " {CONTACT_GROUPS} {:.1}ms",
                t.elapsed().as_secs_f64() * 1000.0
            );
            for (term, _) in &objective.terms {
                let t = Instant::now();
                let _ = objective.evaluate_term_sharing(
                    term.name(),
                    &problem,
                    &r.poses,
                    Some(groups.clone()),
                );
                line += &format!(
                    " {} {:.1}ms",
                    term.name(),
                    t.elapsed().as_secs_f64() * 1000.0
                );
            }
            say(line);
            let terms: Vec<String> = r
                .final_evaluation
                .terms
                .iter()
                .map(|(n, v, w)| format!("{n}={:.3e}", v * w))
                .collect();
            say(format!("    weighted: {}", terms.join(" ")));
        }
    }
    if args.json {
        let report = BenchReport {
            hoipage_bench: 1,
            version: env!("CARGO_PKG_VERSION"),
            unix_time,
            machine: machine(),
            scene: args.scene.display().to_string(),
            evaluations,
            configurations,
            default_speedup,
            full,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(exit::OK)
}

/// Runs the default fit on `problem` as `hoipage optimize` does after loading (the global pose
/// search's paths, one restart each, screened and coarse to fine, chosen per interaction
/// component) and times it against `baseline_s`, the fixed workload's seconds.
fn default_fit(
    problem: &optim::Problem,
    objective: &Objective,
    solver: &SolverSettings,
    steps: usize,
    baseline_s: f64,
) -> Result<DefaultFitTiming> {
    let options = pipeline::OptimizeOptions {
        steps,
        ..Default::default()
    };
    // The screening `hoipage optimize` does for these options.
    let screening = options
        .fit_settings()
        .context("the default options")?
        .solver
        .screening;
    let solver = SolverSettings {
        steps,
        screening,
        ..*solver
    };
    let cancel = AtomicBool::new(false);
    let t = Instant::now();
    let found = optim::search_poses(
        problem,
        &objective.settings,
        &options.search_settings(),
        solver.tie_static_motion,
        &cancel,
    )
    .context("the pose search stopped")?;
    let search_s = t.elapsed().as_secs_f64();
    let starts: Vec<optim::Poses> = (0..found.starts()).map(|k| found.start(k)).collect();
    let restarts = starts.len();
    let t = Instant::now();
    let results =
        optim::optimize_starts(problem, objective, starts, &solver, &cancel, &|_, _, _| {});
    let optim::Combination {
        poses,
        observation_corrections,
        ..
    } = optim::choose_per_component(problem, objective, &results, steps)
        .context("every restart diverged")?;
    let refine_s = t.elapsed().as_secs_f64();
    let mut grad = PoseGradient::zeros_like(&poses);
    // at the fitted observation corrections, as the solver's own final evaluation is
    let final_loss = objective
        .evaluate_reusing(
            &objective.settings,
            problem,
            &poses,
            observation_corrections.as_deref(),
            steps.saturating_sub(1),
            steps,
            &mut grad,
            &mut optim::ContactReuse::default(),
        )
        .total;
    let seconds = search_s + refine_s;
    Ok(DefaultFitTiming {
        search_s,
        refine_s,
        seconds,
        restarts,
        restarts_to_the_end: results.iter().filter(|r| !r.screened_out).count(),
        final_loss,
        speedup: baseline_s / seconds.max(1e-9),
    })
}
