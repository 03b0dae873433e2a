//! Running a batch: each job of this process's shard that is not done yet is claimed, fitted
//! through [`pipeline::optimize()`] into `OUT/<job>/result`, evaluated into `OUT/<job>/eval.json`
//! and recorded in `OUT/<job>/job.json` (written last: a job is done when its record says so).

use crate::claim::{self, Claimed};
use crate::error::BatchError;
use crate::jobs::{Job, JobSettings};
use pipeline::{OptimizeOptions, Progress, Task};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The file in `OUT` that marks it as a batch folder and lists its jobs.
pub const BATCH_FILE: &str = "batch.json";
/// A job's record, in its folder.
pub const JOB_FILE: &str = "job.json";
/// A job's metrics, in its folder.
pub const EVAL_FILE: &str = "eval.json";
/// Names in `OUT` that are not jobs.
pub const RESERVED: [&str; 5] = [
    BATCH_FILE,
    "report.json",
    "report.csv",
    "report.md",
    "slurm",
];

/// How a batch runs.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// The output folder.
    pub out: PathBuf,
    /// Settings for every job that does not set them itself.
    pub settings: JobSettings,
    /// Jobs at a time in this process [`None`: see [`split`]].
    pub parallel: Option<usize>,
    /// Threads each job's restarts share [`None`: see [`split`]].
    pub threads_per_job: Option<usize>,
    /// This process's shard `(I, N)`: jobs `I, I + N, …` of the list.
    pub shard: Option<(usize, usize)>,
    /// Run jobs again even when they are done (or failed).
    pub redo: bool,
    /// Run failed jobs again.
    pub retry_failed: bool,
    /// A claim whose heartbeat is older than this has lost its holder.
    pub stale_after: Duration,
    /// Evaluate every result (the report's metrics).
    pub evaluate: bool,
}

impl BatchOptions {
    /// Defaults for `out`: every core used ([`split`]).
    pub fn new(out: PathBuf) -> BatchOptions {
        BatchOptions {
            out,
            settings: JobSettings::default(),
            parallel: None,
            threads_per_job: None,
            shard: None,
            redo: false,
            retry_failed: false,
            stale_after: Duration::from_secs(300),
            evaluate: true,
        }
    }
}

/// The cores this process may use.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// How `cores` are split between `jobs` waiting jobs and each job's restarts, `(jobs at a
/// time, threads per job)`, where the caller fixed neither: one thread per job and as many jobs
/// as cores (measured on 2 cores: 1.12× the throughput of one job on two threads, docs/batch.md),
/// and the cores left over shared by the jobs when there are fewer jobs than cores. A value the
/// caller fixed is kept; the other is derived from it.
pub fn split(
    cores: usize,
    jobs: usize,
    parallel: Option<usize>,
    threads: Option<usize>,
) -> (usize, usize) {
    let cores = cores.max(1);
    match (parallel, threads) {
        (Some(p), Some(t)) => (p.max(1), t.max(1)),
        (Some(p), None) => (p.max(1), (cores / p.max(1)).max(1)),
        (None, Some(t)) => ((cores / t.max(1)).max(1), t.max(1)),
        (None, None) => {
            let p = cores.min(jobs.max(1));
            (p, (cores / p).max(1))
        }
    }
}

/// What happened to a job in this run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// Fitted (and evaluated) now or before.
    Done,
    /// Failed; its record says why.
    Failed,
}

/// `OUT/<job>/job.json`: what ran, how it ended, how long it took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// The job's name.
    pub name: String,
    /// Its bundle.
    pub bundle: PathBuf,
    /// Done or failed.
    pub status: JobStatus,
    /// The settings it ran with (the batch's, overridden by the job's).
    pub settings: JobSettings,
    /// The job's tags.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub tags: BTreeMap<String, serde_json::Value>,
    /// Why it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Seconds per stage (`load_s`, `search_s`, `optimize_s`, `eval_s`, `total_s`).
    pub seconds: BTreeMap<String, f64>,
    /// The chosen restart's final loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_loss: Option<f64>,
    /// Where and by whom it ran.
    pub host: String,
    /// The process.
    pub pid: u32,
    /// The shard (`I/N`) or Slurm array task.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// Threads its restarts shared.
    pub threads: usize,
    /// When it ended (seconds since 1970).
    pub finished_unix: f64,
    /// The hoipage that ran it.
    pub version: String,
}

/// What one run of [`run_batch`] did, by job name.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BatchOutcome {
    /// Jobs this process fitted now.
    pub ran: Vec<String>,
    /// Jobs that failed now (name, error).
    pub failed: Vec<(String, String)>,
    /// Jobs done before (skipped).
    pub already_done: Vec<String>,
    /// Jobs that failed before (skipped; `--retry-failed` runs them).
    pub already_failed: Vec<String>,
    /// Jobs another live process holds.
    pub held_elsewhere: Vec<String>,
    /// Jobs stopped by a second Ctrl-C (not recorded as done).
    pub abandoned: Vec<String>,
    /// Jobs not started because of a first Ctrl-C.
    pub not_started: Vec<String>,
    /// Jobs of the list in this shard.
    pub in_shard: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// How a caller stops a batch: `finish` takes no new job (in-flight ones end normally);
/// `abandon` also stops in-flight fits (their claims are released, nothing is recorded).
#[derive(Debug, Default)]
pub struct Stop {
    /// Take no new job.
    pub finish: AtomicBool,
    /// Stop the jobs in flight too.
    pub abandon: AtomicBool,
}

/// The record in `dir`, if readable.
pub fn read_record(dir: &Path) -> Option<JobRecord> {
    let bytes = std::fs::read(dir.join(JOB_FILE)).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// What `OUT/batch.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchFile {
    /// Always `"hoipage-batch"`.
    pub kind: String,
    /// The job list (every shard's).
    pub jobs: Vec<Job>,
    /// The batch's settings.
    pub settings: JobSettings,
}

/// Reads `OUT/batch.json`.
pub fn read_batch_file(out: &Path) -> Result<BatchFile, BatchError> {
    let path = out.join(BATCH_FILE);
    let bytes = std::fs::read(&path).map_err(|e| BatchError::Output {
        path: out.into(),
        message: format!("not a batch folder ({BATCH_FILE}: {e})"),
    })?;
    let file: BatchFile = serde_json::from_slice(&bytes).map_err(|e| BatchError::Output {
        path: path.clone(),
        message: format!("is not a hoipage batch file: {e}"),
    })?;
    if file.kind != "hoipage-batch" {
        return Err(BatchError::Output {
            path,
            message: format!("kind is {:?}, expected \"hoipage-batch\"", file.kind),
        });
    }
    Ok(file)
}

/// Writes `bytes` to `path` atomically, with the bundle crate's one in-place writer (a
/// temporary sibling, then a rename: docs/outputs.md).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BatchError> {
    bundle::write::write_in_place(path, bytes).map_err(|e| BatchError::io(path, e))
}

/// Checks that `out` can hold this batch and makes it: a new or empty folder, or an earlier
/// batch folder; never a bundle of the batch or a folder that holds or is inside one. Returns
/// the absolute path; [`write_batch_file`] then marks it.
pub fn prepare_output(out: &Path, jobs: &[Job]) -> Result<PathBuf, BatchError> {
    let out = std::path::absolute(out).map_err(|e| BatchError::io(out, e))?;
    let canonical = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let out_c = canonical(&out);
    for j in jobs {
        let b = canonical(&j.bundle);
        if b.starts_with(&out_c) || out_c.starts_with(&b) {
            return Err(BatchError::Output {
                path: out,
                message: format!(
                    "is, holds or lies inside the bundle of job {:?} ({}); choose an output \
                     folder apart from the bundles",
                    j.name,
                    j.bundle.display()
                ),
            });
        }
        if RESERVED.contains(&j.name.as_str()) {
            return Err(BatchError::Output {
                path: out,
                message: format!("a job may not be named {:?} (the batch's own file)", j.name),
            });
        }
    }
    if out.exists() && !out.is_dir() {
        return Err(BatchError::Output {
            path: out,
            message: "exists and is not a folder".into(),
        });
    }
    std::fs::create_dir_all(&out).map_err(|e| BatchError::io(&out, e))?;
    if out.join(BATCH_FILE).exists() {
        read_batch_file(&out)?;
        return Ok(out);
    }
    // Empty, or only another shard's batch file being written (a `.hoipage-` temporary).
    let foreign = std::fs::read_dir(&out)
        .map_err(|e| BatchError::io(&out, e))?
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .find(|n| !n.starts_with(".hoipage-") && n != BATCH_FILE);
    if let Some(n) = foreign {
        // Another shard may have written its batch file (and claimed jobs) between the looks.
        if out.join(BATCH_FILE).exists() {
            read_batch_file(&out)?;
        } else {
            return Err(BatchError::Output {
                path: out,
                message: format!(
                    "is not empty ({n}) and not a batch folder (no {BATCH_FILE}); hoipage \
                     writes a batch into a new or empty folder, or continues its own"
                ),
            });
        }
    }
    Ok(out)
}

/// Writes `OUT/batch.json`: the job list and the batch's settings (every shard of one batch
/// writes the same).
pub fn write_batch_file(
    out: &Path,
    jobs: &[Job],
    settings: &JobSettings,
) -> Result<(), BatchError> {
    let file = BatchFile {
        kind: "hoipage-batch".into(),
        jobs: jobs.to_vec(),
        settings: settings.clone(),
    };
    let bytes = serde_json::to_vec_pretty(&file).map_err(|e| BatchError::io(out, e))?;
    write_atomic(&out.join(BATCH_FILE), &bytes)
}

/// The optimize options of a job's effective settings, writing into `result`.
pub fn optimize_options(settings: &JobSettings, result: PathBuf) -> OptimizeOptions {
    let mut o = OptimizeOptions {
        output: Some(result),
        force: true,
        ..OptimizeOptions::default()
    };
    if let Some(v) = settings.seed {
        o.seed = v;
    }
    if let Some(v) = settings.steps {
        o.steps = v;
    }
    if let Some(v) = settings.paths {
        o.paths = v;
    }
    if let Some(v) = settings.keep {
        o.keep = v;
    }
    o.ablation = settings
        .ablation
        .as_deref()
        .and_then(pipeline::optimize::ablation_named);
    o.without = settings.without.clone();
    o
}

enum Ended {
    Ran,
    Failed(String),
    AlreadyDone,
    AlreadyFailed,
    Held,
    Abandoned,
}

/// Runs the jobs of this process's shard (see the module comment). Returns the batch-level
/// error only for what stops every job (an unusable output folder; jobs done before with other
/// settings); a job's own failure is recorded in its folder and in the outcome.
pub fn run_batch(
    jobs: &[Job],
    options: &BatchOptions,
    progress: &dyn Progress,
    stop: &Stop,
) -> Result<BatchOutcome, BatchError> {
    let start = Instant::now();
    let out = prepare_output(&options.out, jobs)?;
    let (si, sn) = options.shard.unwrap_or((0, 1));
    let mine = crate::jobs::shard(jobs, si, sn);
    let shard_label = options.shard.map(|(i, n)| match slurm_task() {
        Some(t) => format!("{i}/{n} (slurm {t})"),
        None => format!("{i}/{n}"),
    });
    // done before with other settings: refuse rather than mix two batches in one folder
    if !options.redo {
        let changed: Vec<String> = mine
            .iter()
            .filter_map(|(_, j)| {
                let r = read_record(&out.join(&j.name))?;
                let want = j.settings.over(&options.settings);
                (r.status == JobStatus::Done && (r.settings != want || r.bundle != j.bundle))
                    .then(|| j.name.clone())
            })
            .collect();
        if !changed.is_empty() {
            return Err(BatchError::Output {
                path: out,
                message: format!(
                    "{} job(s) here were done with other settings or another bundle ({}); \
                     use --redo to fit them again, or another output folder",
                    changed.len(),
                    changed.join(", ")
                ),
            });
        }
    }
    write_batch_file(&out, jobs, &options.settings)?;
    let outcome = Mutex::new(BatchOutcome {
        in_shard: mine.len(),
        ..BatchOutcome::default()
    });
    progress.begin(&Task {
        label: "jobs",
        bars: 1,
        length: mine.len() as u64,
        unit: "jobs",
    });
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let (workers, threads) = split(
        available_cores(),
        mine.len(),
        options.parallel,
        options.threads_per_job,
    );
    let workers = workers.clamp(1, mine.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build();
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some((_, job)) = mine.get(k) else { break };
                    if stop.finish.load(Ordering::Relaxed) || stop.abandon.load(Ordering::Relaxed) {
                        lock(&outcome).not_started.push(job.name.clone());
                        continue;
                    }
                    let run = || run_job(job, &out, options, shard_label.as_deref(), stop);
                    let ended = match &pool {
                        Ok(p) => p.install(run),
                        Err(_) => run(),
                    };
                    let done = finished.fetch_add(1, Ordering::SeqCst) + 1;
                    let mut o = lock(&outcome);
                    let line = match ended {
                        Ended::Ran => {
                            o.ran.push(job.name.clone());
                            let r = read_record(&out.join(&job.name));
                            let secs = r
                                .as_ref()
                                .and_then(|r| r.seconds.get("total_s").copied())
                                .unwrap_or(0.0);
                            let loss = r.and_then(|r| r.final_loss).unwrap_or(f64::NAN);
                            format!("done {} ({secs:.1} s, loss {loss:.6})", job.name)
                        }
                        Ended::Failed(e) => {
                            o.failed.push((job.name.clone(), e.clone()));
                            format!("FAILED {}: {e}", job.name)
                        }
                        Ended::AlreadyDone => {
                            o.already_done.push(job.name.clone());
                            format!("skipped {} (done before)", job.name)
                        }
                        Ended::AlreadyFailed => {
                            o.already_failed.push(job.name.clone());
                            format!(
                                "skipped {} (failed before; --retry-failed runs it)",
                                job.name
                            )
                        }
                        Ended::Held => {
                            o.held_elsewhere.push(job.name.clone());
                            format!("skipped {} (another process has it)", job.name)
                        }
                        Ended::Abandoned => {
                            o.abandoned.push(job.name.clone());
                            format!("abandoned {}", job.name)
                        }
                    };
                    drop(o);
                    progress.note(&line);
                    progress.advance(0, done as u64, Some(&job.name));
                }
            });
        }
    });
    progress.end();
    let mut o = outcome.into_inner().unwrap_or_else(|e| e.into_inner());
    o.seconds = start.elapsed().as_secs_f64();
    Ok(o)
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// This process's Slurm array task, when it is one (`JOB_TASK`).
pub fn slurm_task() -> Option<String> {
    let job = std::env::var("SLURM_ARRAY_JOB_ID").ok()?;
    let task = std::env::var("SLURM_ARRAY_TASK_ID").ok()?;
    Some(format!("{job}_{task}"))
}

fn run_job(
    job: &Job,
    out: &Path,
    options: &BatchOptions,
    shard: Option<&str>,
    stop: &Stop,
) -> Ended {
    let dir = out.join(&job.name);
    let settings = job.settings.over(&options.settings);
    let skip = |dir: &Path| -> Option<Ended> {
        if options.redo {
            return None;
        }
        match read_record(dir) {
            Some(r) if r.status == JobStatus::Done && dir.join("result/result.json").is_file() => {
                Some(Ended::AlreadyDone)
            }
            Some(r) if r.status == JobStatus::Failed && !options.retry_failed => {
                Some(Ended::AlreadyFailed)
            }
            _ => None,
        }
    };
    if let Some(e) = skip(&dir) {
        return e;
    }
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return Ended::Failed(format!("{}: {e}", dir.display()));
    }
    let c = match claim::try_claim(&dir, options.stale_after, shard) {
        Ok(Claimed::Mine(c)) => c,
        Ok(Claimed::Held(_)) => return Ended::Held,
        Err(e) => return Ended::Failed(e.to_string()),
    };
    // another process may have finished it between the check and the claim
    if let Some(e) = skip(&dir) {
        c.release();
        return e;
    }
    // an earlier record would say "done" for a fit that is about to be replaced
    let _ = std::fs::remove_file(dir.join(JOB_FILE));
    let start = Instant::now();
    let cancel = AtomicBool::new(false);
    let lost = AtomicBool::new(false);
    let running = AtomicBool::new(true);
    let beat = (options.stale_after / 5).clamp(Duration::from_millis(200), Duration::from_secs(30));
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            let mut last = Instant::now();
            while running.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                if stop.abandon.load(Ordering::Relaxed) {
                    cancel.store(true, Ordering::Relaxed);
                }
                if last.elapsed() >= beat {
                    last = Instant::now();
                    if !c.heartbeat() {
                        lost.store(true, Ordering::Relaxed);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
        });
        let r = fit_and_evaluate(job, &dir, &settings, options.evaluate, &cancel);
        running.store(false, Ordering::Relaxed);
        r
    });
    let mut record = JobRecord {
        name: job.name.clone(),
        bundle: job.bundle.clone(),
        status: JobStatus::Done,
        settings,
        tags: job.tags.clone(),
        error: None,
        seconds: BTreeMap::new(),
        final_loss: None,
        host: claim::host_name(),
        pid: std::process::id(),
        shard: shard.map(String::from),
        threads: rayon::current_num_threads(),
        finished_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
        version: env!("CARGO_PKG_VERSION").into(),
    };
    let ended = match result {
        _ if lost.load(Ordering::Relaxed) => {
            // someone took the claim over (this process stalled): theirs to record
            return Ended::Held;
        }
        Ok(fit) if fit.interrupted => Ended::Abandoned,
        Ok(fit) => {
            record.seconds = fit.seconds;
            record.final_loss = Some(fit.final_loss);
            Ended::Ran
        }
        Err(e) => {
            record.status = JobStatus::Failed;
            record.error = Some(e.clone());
            Ended::Failed(e)
        }
    };
    if !matches!(ended, Ended::Abandoned) {
        record
            .seconds
            .insert("total_s".into(), start.elapsed().as_secs_f64());
        let bytes = serde_json::to_vec_pretty(&record).unwrap_or_default();
        if let Err(e) = write_atomic(&dir.join(JOB_FILE), &bytes) {
            c.release();
            return Ended::Failed(e.to_string());
        }
    }
    c.release();
    ended
}

struct Fit {
    seconds: BTreeMap<String, f64>,
    final_loss: f64,
    interrupted: bool,
}

fn fit_and_evaluate(
    job: &Job,
    dir: &Path,
    settings: &JobSettings,
    evaluate: bool,
    cancel: &AtomicBool,
) -> Result<Fit, String> {
    let result = dir.join("result");
    let options = optimize_options(settings, result.clone());
    let o = match pipeline::optimize(&job.bundle, &options, &pipeline::Silent, cancel) {
        Ok(o) => o,
        // stopped before a result existed: abandoned, not failed
        Err(e) if e.is_interrupted() => {
            return Ok(Fit {
                seconds: BTreeMap::new(),
                final_loss: f64::NAN,
                interrupted: true,
            });
        }
        Err(e) => return Err(e.to_string()),
    };
    let mut seconds = o.timings.clone();
    let fit = Fit {
        seconds: BTreeMap::new(),
        final_loss: o.best().final_evaluation.total,
        interrupted: o.interrupted,
    };
    if fit.interrupted {
        return Ok(fit);
    }
    if evaluate {
        let t = Instant::now();
        let (evaluated, _) =
            pipeline::evaluate_result(&result, None).map_err(|e| format!("eval: {e}"))?;
        let bytes =
            serde_json::to_vec_pretty(&evaluated.metrics).map_err(|e| format!("eval: {e}"))?;
        write_atomic(&dir.join(EVAL_FILE), &bytes).map_err(|e| e.to_string())?;
        seconds.insert("eval_s".into(), t.elapsed().as_secs_f64());
    }
    Ok(Fit { seconds, ..fit })
}

#[cfg(test)]
mod tests {
    use super::*;
    use optim::objective::Ablation;

    #[test]
    fn cores_go_to_jobs_first_then_to_their_restarts() {
        assert_eq!(split(2, 10, None, None), (2, 1));
        assert_eq!(split(8, 10, None, None), (8, 1));
        assert_eq!(split(8, 2, None, None), (2, 4));
        assert_eq!(split(2, 1, None, None), (1, 2));
        assert_eq!(split(1, 5, None, None), (1, 1));
        assert_eq!(split(8, 10, Some(2), None), (2, 4));
        assert_eq!(split(8, 10, None, Some(2)), (4, 2));
        assert_eq!(split(8, 10, Some(3), Some(5)), (3, 5));
    }

    #[test]
    fn an_output_folder_must_be_new_empty_or_a_batch_and_apart_from_the_bundles() {
        let tmp = tempfile::tempdir().unwrap();
        let bundle = tmp.path().join("b");
        std::fs::create_dir_all(&bundle).unwrap();
        let job = Job {
            name: "b".into(),
            bundle: bundle.clone(),
            settings: JobSettings::default(),
            tags: BTreeMap::new(),
        };
        let s = JobSettings::default();
        // new: made and marked; again: accepted
        let out = tmp.path().join("out");
        prepare_output(&out, std::slice::from_ref(&job)).unwrap();
        write_batch_file(&out, std::slice::from_ref(&job), &s).unwrap();
        assert!(read_batch_file(&out).is_ok());
        prepare_output(&out, std::slice::from_ref(&job)).unwrap();
        // a folder with someone's files is not taken
        let other = tmp.path().join("other");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "mine").unwrap();
        let e = prepare_output(&other, std::slice::from_ref(&job)).unwrap_err();
        assert!(e.to_string().contains("not a batch folder"), "{e}");
        assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1);
        // the bundle, its parent, a folder inside it
        for bad in [bundle.clone(), tmp.path().to_path_buf(), bundle.join("x")] {
            let e = prepare_output(&bad, std::slice::from_ref(&job)).unwrap_err();
            assert!(
                e.to_string().contains("bundle of job"),
                "{}: {e}",
                bad.display()
            );
        }
        assert!(!bundle.join("x").exists());
        // a job may not take the batch's own names
        let mut named = job.clone();
        named.name = "slurm".into();
        let e = prepare_output(&out, &[named]).unwrap_err();
        assert!(e.to_string().contains("may not be named"), "{e}");
    }

    #[test]
    fn settings_become_optimize_options() {
        let s = JobSettings {
            seed: Some(4),
            steps: Some(10),
            paths: Some(2),
            keep: Some(1),
            ablation: Some("pc".into()),
            without: vec!["intersect".into()],
        };
        let o = optimize_options(&s, PathBuf::from("/r"));
        assert_eq!((o.seed, o.steps, o.paths, o.keep), (4, 10, 2, 1));
        assert_eq!(o.ablation, Some(Ablation::NoPartContact));
        assert_eq!(o.without, ["intersect"]);
        assert!(o.force);
        let d = optimize_options(&JobSettings::default(), PathBuf::from("/r"));
        let base = OptimizeOptions::default();
        assert_eq!(
            (d.seed, d.steps, d.paths),
            (base.seed, base.steps, base.paths)
        );
    }
}
