//! Where a batch stands, from its folder alone (and Slurm's queue when there is one).

use crate::claim::{is_stale, read_claim};
use crate::error::BatchError;
use crate::run::{JobStatus, read_batch_file, read_record};
use serde::Serialize;
use std::path::Path;
use std::time::Duration;

/// One job's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Done (its record says so).
    Done,
    /// Failed (its record says why).
    Failed,
    /// Claimed by a live process.
    Running,
    /// Claimed by a process that is gone: the next run takes it over.
    Stale,
    /// Not started.
    Pending,
}

/// Counts and per-job states of a batch folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchStatus {
    /// Every job with its state (and the holder of a running one).
    pub jobs: Vec<(String, JobState, Option<String>)>,
    /// Done jobs.
    pub done: usize,
    /// Failed jobs.
    pub failed: usize,
    /// Running jobs.
    pub running: usize,
    /// Jobs with a stale claim.
    pub stale: usize,
    /// Jobs not started.
    pub pending: usize,
    /// Slurm jobs this folder submitted, with `squeue`'s state counts (when `squeue` runs).
    pub slurm: Option<SlurmQueue>,
}

/// What `squeue` says about the batch's Slurm jobs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlurmQueue {
    /// The submitted job ids (`OUT/slurm/jobs.txt`).
    pub job_ids: Vec<String>,
    /// Array tasks per state (`PENDING`, `RUNNING`, …) still in the queue.
    pub states: Vec<(String, usize)>,
}

/// Reads the state of every job of the batch folder `out`.
pub fn batch_status(out: &Path, stale_after: Duration) -> Result<BatchStatus, BatchError> {
    let batch = read_batch_file(out)?;
    let mut jobs = Vec::new();
    for j in &batch.jobs {
        let dir = out.join(&j.name);
        let (state, holder) = match read_record(&dir).map(|r| r.status) {
            Some(JobStatus::Done) => (JobState::Done, None),
            Some(JobStatus::Failed) => (JobState::Failed, None),
            None => match read_claim(&dir) {
                Some((info, age)) => {
                    let who = info.as_ref().map(|i| {
                        format!(
                            "{} pid {}{}",
                            i.host,
                            i.pid,
                            i.shard
                                .as_ref()
                                .map(|s| format!(", shard {s}"))
                                .unwrap_or_default()
                        )
                    });
                    if is_stale(info.as_ref(), age, stale_after) {
                        (JobState::Stale, who)
                    } else {
                        (JobState::Running, who)
                    }
                }
                None => (JobState::Pending, None),
            },
        };
        jobs.push((j.name.clone(), state, holder));
    }
    let count = |s: JobState| jobs.iter().filter(|j| j.1 == s).count();
    Ok(BatchStatus {
        done: count(JobState::Done),
        failed: count(JobState::Failed),
        running: count(JobState::Running),
        stale: count(JobState::Stale),
        pending: count(JobState::Pending),
        slurm: crate::slurm::queue(out),
        jobs,
    })
}
