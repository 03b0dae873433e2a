//! `hoipage batch`: many fits from one job list, resumable after a crash or a kill, split across
//! processes (`--shard I/N`) or Slurm array tasks with no coordinator, and an aggregated report
//! (docs/batch.md).
//!
//! Files → [`jobs`] (the job list) → [`run`] (claims, fits through the pipeline library,
//! records) → the batch folder → [`status`] and [`report`]. [`slurm`] writes and submits an
//! array job whose tasks are shards of the same batch.
//!
//! A batch folder `OUT` holds `batch.json` (the job list and settings), one folder per job with
//! `result/` (as `hoipage optimize` writes it), `eval.json` (the metrics), `job.json` (the
//! record, written last) and, while a process runs it, `claim`; and `report.json`,
//! `report.csv`, `report.md`, `slurm/`.

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod claim;
pub mod error;
pub mod jobs;
pub mod report;
pub mod run;
pub mod slurm;
pub mod status;

pub use error::BatchError;
pub use jobs::{Job, JobSettings, read_jobs};
pub use report::{Report, write_report};
pub use run::{BatchOptions, BatchOutcome, Stop, run_batch};
pub use status::{BatchStatus, JobState, batch_status};
