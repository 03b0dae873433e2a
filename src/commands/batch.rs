//! `hoipage batch`: many fits, resumable, sharded, on one machine or a Slurm cluster
//! (docs/batch.md).

use crate::commands::optimize::AblationArg;
use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Flags of `hoipage batch`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    pub command: Option<BatchCommand>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// `hoipage batch status|report`.
#[derive(Subcommand, Debug)]
pub enum BatchCommand {
    /// Done / failed / running / pending counts of a batch folder (and Slurm's queue).
    Status(StatusArgs),
    /// Write OUT/report.json, report.csv and report.md and print the summary.
    Report(ReportArgs),
}

/// Running a batch.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// The jobs: a folder of bundles, a glob of bundle folders (quote it), or a JSON Lines
    /// file with one job per line ({"bundle": …, "name": …, "seed": …, "tags": {…}}).
    #[arg(required = true, value_name = "JOBS")]
    pub jobs: Option<String>,
    /// The batch folder: new, empty, or an earlier batch to continue.
    #[arg(short, long, required = true, value_name = "OUT")]
    pub output: Option<PathBuf>,
    /// Seed for jobs that set none.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Adam steps per restart for jobs that set none.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Search paths per object for jobs that set none.
    #[arg(long)]
    pub paths: Option<usize>,
    /// Restarts kept after the screening for jobs that set none.
    #[arg(long)]
    pub keep: Option<usize>,
    /// An ablation for jobs that set none.
    #[arg(long, value_enum)]
    pub ablation: Option<AblationArg>,
    /// Terms left out, for jobs that set none (repeatable).
    #[arg(long, value_name = "TERM")]
    pub without: Vec<String>,
    /// Jobs at a time [default: one per core, fewer when fewer jobs wait].
    #[arg(long = "jobs", value_name = "N")]
    pub parallel: Option<usize>,
    /// Threads each job's restarts share [default: 1, or the cores the jobs leave over].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only every N-th job, starting at I (0-based): N processes cover the batch.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Fit done (and failed) jobs again.
    #[arg(long)]
    pub redo: bool,
    /// Fit failed jobs again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Seconds after which a claim whose holder stopped renewing it is taken over.
    #[arg(long, default_value_t = 300, value_name = "SECONDS")]
    pub stale_after: u64,
    /// Skip the evaluation of each result (the report then has times and losses only).
    #[arg(long)]
    pub no_eval: bool,
    /// Do not write the report at the end.
    #[arg(long)]
    pub no_report: bool,
    /// Group the final report by these job fields (repeatable).
    #[arg(long, value_name = "FIELD")]
    pub group_by: Vec<String>,
    /// Print what happened as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bars or per-job lines.
    #[arg(long)]
    pub quiet: bool,
    /// Submit the batch to Slurm as a job array instead of running it here.
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Slurm time limit per array task (e.g. 2:00:00).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// CPUs per array task.
    #[arg(long, default_value_t = 2, requires = "slurm")]
    pub cpus_per_task: usize,
    /// Memory per CPU (e.g. 2G).
    #[arg(long, requires = "slurm")]
    pub mem_per_cpu: Option<String>,
    /// Array tasks (shards) [default: one per 8 jobs, at most 1000].
    #[arg(long, requires = "slurm")]
    pub array_size: Option<usize>,
    /// At most this many array tasks at once.
    #[arg(long, requires = "slurm")]
    pub max_running: Option<usize>,
    /// Write the sbatch script into OUT/slurm/ but do not submit it.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
}

/// `hoipage batch status`.
#[derive(Args, Debug)]
pub struct StatusArgs {
    /// The batch folder.
    pub output: PathBuf,
    /// Seconds after which a claim is stale (as the batch's --stale-after).
    #[arg(long, default_value_t = 300, value_name = "SECONDS")]
    pub stale_after: u64,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `hoipage batch report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The batch folder.
    pub output: PathBuf,
    /// Group the summary by these job fields (repeatable): status, seed, steps, paths, keep,
    /// ablation, without, bundle, or a tag.
    #[arg(long, value_name = "FIELD")]
    pub group_by: Vec<String>,
}

/// Runs the command.
pub fn run(args: BatchArgs) -> Result<u8> {
    match args.command {
        Some(BatchCommand::Status(a)) => status(a),
        Some(BatchCommand::Report(a)) => report(a),
        None => run_batch(args.run),
    }
}

fn settings(a: &RunArgs) -> batch::JobSettings {
    batch::JobSettings {
        seed: a.seed,
        steps: a.steps,
        paths: a.paths,
        keep: a.keep,
        ablation: a
            .ablation
            .map(|x| pipeline::optimize::ablation_name(x.ablation()).to_string()),
        without: a.without.clone(),
    }
}

/// The settings as flags again, for the array tasks.
fn settings_flags(a: &RunArgs) -> Vec<String> {
    let mut f = Vec::new();
    let mut put = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            f.push(format!("--{k}"));
            f.push(v);
        }
    };
    put("seed", a.seed.map(|v| v.to_string()));
    put("steps", a.steps.map(|v| v.to_string()));
    put("paths", a.paths.map(|v| v.to_string()));
    put("keep", a.keep.map(|v| v.to_string()));
    put("ablation", settings(a).ablation);
    put("stale-after", Some(a.stale_after.to_string()));
    for w in &a.without {
        put("without", Some(w.clone()));
    }
    if a.retry_failed {
        f.push("--retry-failed".into());
    }
    if a.no_eval {
        f.push("--no-eval".into());
    }
    f
}

fn run_batch(a: RunArgs) -> Result<u8> {
    let (Some(jobs_spec), Some(out)) = (a.jobs.clone(), a.output.clone()) else {
        bail!("hoipage batch needs JOBS and -o OUT");
    };
    let jobs = batch::read_jobs(&jobs_spec)?;
    let shard = a
        .shard
        .as_deref()
        .map(batch::jobs::parse_shard)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--shard {e}"))?;
    let base = settings(&a);
    if a.slurm {
        if a.redo || shard.is_some() {
            bail!(
                "--slurm submits every shard itself and never redoes done jobs: leave out --redo and --shard (run `hoipage batch --redo` here first if you must)"
            );
        }
        let out = batch::run::prepare_output(&out, &jobs)?;
        batch::run::write_batch_file(&out, &jobs, &base)?;
        let array = a
            .array_size
            .unwrap_or_else(|| jobs.len().div_ceil(8).clamp(1, 1000))
            .clamp(1, jobs.len());
        let hoipage = std::env::current_exe()?;
        let spec = std::path::absolute(&jobs_spec)
            .map(|p| p.display().to_string())
            .unwrap_or(jobs_spec);
        let o = batch::slurm::SlurmOptions {
            partition: a.partition.clone(),
            time: a.time.clone(),
            cpus_per_task: a.cpus_per_task,
            mem_per_cpu: a.mem_per_cpu.clone(),
            array_size: array,
            max_running: a.max_running,
            dry_run: a.dry_run,
        };
        let (script, id) = batch::slurm::submit(&hoipage, &spec, &out, &settings_flags(&a), &o)?;
        match id {
            Some(id) => {
                println!(
                    "submitted Slurm job {id}: {array} array task(s) over {} job(s) ({})",
                    jobs.len(),
                    script.display()
                );
                println!(
                    "watch it: hoipage batch status {} (or squeue -j {id}); logs in {}",
                    out.display(),
                    out.join("slurm").display()
                );
                println!(
                    "when it is done: hoipage batch report {}; a task that died is finished by submitting again",
                    out.display()
                );
            }
            None => println!("wrote {} (not submitted: --dry-run)", script.display()),
        }
        return Ok(crate::exit::OK);
    }
    let mut options = batch::BatchOptions::new(out);
    options.settings = base;
    options.parallel = a.parallel;
    options.threads_per_job = a.threads;
    options.shard = shard;
    options.redo = a.redo;
    options.retry_failed = a.retry_failed;
    options.stale_after = Duration::from_secs(a.stale_after.max(1));
    options.evaluate = !a.no_eval;
    let progress = crate::progress::Bars::new(a.quiet, a.json);
    use pipeline::Progress;
    let in_shard = shard.map_or(jobs.len(), |(i, n)| batch::jobs::shard(&jobs, i, n).len());
    let (p, t) = batch::run::split(
        batch::run::available_cores(),
        in_shard,
        options.parallel,
        options.threads_per_job,
    );
    progress.note(&format!(
        "{} job(s){}; {p} at a time, {t} thread(s) each",
        jobs.len(),
        shard
            .map(|(i, n)| format!(", shard {i}/{n}: {in_shard} of them"))
            .unwrap_or_default(),
    ));
    // Ctrl-C once: finish the jobs in flight; twice: abandon them.
    crate::progress::cancel_flag();
    let stop = batch::Stop::default();
    let watching = std::sync::atomic::AtomicBool::new(true);
    let outcome = std::thread::scope(|s| {
        s.spawn(|| {
            let mut told = 0;
            while watching.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let n = crate::progress::interrupts();
                if n >= 1 && told < 1 {
                    stop.finish.store(true, Ordering::Relaxed);
                    progress.warn("Ctrl-C: finishing the jobs in flight, starting no new one (Ctrl-C again abandons them)");
                    told = 1;
                }
                if n >= 2 && told < 2 {
                    stop.abandon.store(true, Ordering::Relaxed);
                    progress.warn("Ctrl-C again: abandoning the jobs in flight");
                    told = 2;
                }
            }
        });
        let r = batch::run_batch(&jobs, &options, &progress, &stop);
        watching.store(false, Ordering::Relaxed);
        r
    })?;
    let report = if a.no_report {
        None
    } else {
        Some(batch::write_report(&options.out, &a.group_by)?)
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "outcome": outcome,
                "report": report.as_ref().map(|r| &r.groups),
            }))?
        );
    } else {
        println!(
            "{} job(s) in this shard: {} fitted now, {} failed now, {} done before, {} failed before, {} held by another process{}{} in {:.1} s",
            outcome.in_shard,
            outcome.ran.len(),
            outcome.failed.len(),
            outcome.already_done.len(),
            outcome.already_failed.len(),
            outcome.held_elsewhere.len(),
            if outcome.abandoned.is_empty() {
                String::new()
            } else {
                format!(", {} abandoned", outcome.abandoned.len())
            },
            if outcome.not_started.is_empty() {
                String::new()
            } else {
                format!(", {} not started", outcome.not_started.len())
            },
            outcome.seconds
        );
        for (name, e) in &outcome.failed {
            println!("  failed {name}: {e}");
        }
        if let Some(r) = &report {
            println!(
                "\n{}\nreport: {}",
                batch::report::to_markdown(r),
                options.out.join("report.json").display()
            );
        }
    }
    Ok(if outcome.failed.is_empty() {
        crate::exit::OK
    } else {
        crate::exit::INVALID
    })
}

fn status(a: StatusArgs) -> Result<u8> {
    let s = batch::batch_status(&a.output, Duration::from_secs(a.stale_after.max(1)))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(crate::exit::OK);
    }
    println!(
        "{}: {} job(s): {} done, {} failed, {} running, {} stale (taken over by the next run), {} pending",
        a.output.display(),
        s.jobs.len(),
        s.done,
        s.failed,
        s.running,
        s.stale,
        s.pending
    );
    for (name, state, holder) in &s.jobs {
        if matches!(state, batch::JobState::Running | batch::JobState::Stale) {
            println!(
                "  {name}: {} by {}",
                if *state == batch::JobState::Running {
                    "running"
                } else {
                    "stale claim"
                },
                holder.as_deref().unwrap_or("?")
            );
        }
    }
    if let Some(q) = &s.slurm {
        let states: Vec<String> = q.states.iter().map(|(k, n)| format!("{n} {k}")).collect();
        println!(
            "slurm job(s) {}: {}",
            q.job_ids.join(", "),
            if states.is_empty() {
                "none in the queue".to_string()
            } else {
                states.join(", ")
            }
        );
    }
    Ok(crate::exit::OK)
}

fn report(a: ReportArgs) -> Result<u8> {
    let r = batch::write_report(&a.output, &a.group_by)?;
    println!("{}", batch::report::to_markdown(&r));
    println!(
        "wrote {}, report.csv and report.md",
        a.output.join("report.json").display()
    );
    Ok(crate::exit::OK)
}
