//! Slurm: a job-array script whose every task runs one shard of the batch, its submission, and
//! the queue's view of it (docs/batch.md, "Slurm").

use crate::error::BatchError;
use crate::status::SlurmQueue;
use std::path::{Path, PathBuf};
use std::process::Command;

/// What the array job asks Slurm for.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (Slurm's format, e.g. `2:00:00`).
    pub time: Option<String>,
    /// CPUs per array task (each task runs its shard with this many threads).
    pub cpus_per_task: usize,
    /// `--mem-per-cpu` (e.g. `2G`).
    pub mem_per_cpu: Option<String>,
    /// Array tasks (shards).
    pub array_size: usize,
    /// At most this many tasks at once (`%N`).
    pub max_running: Option<usize>,
    /// Write the script, do not submit it.
    pub dry_run: bool,
}

/// The script's path in a batch folder.
pub fn script_path(out: &Path) -> PathBuf {
    out.join("slurm").join("batch.sbatch")
}

fn quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-=:+,@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The `sbatch` script: an array of `array_size` tasks, task `i` running
/// `hoipage batch JOBS -o OUT --shard i/N --parallel 1 --threads C` plus `batch_args`
/// (the batch's settings as flags).
pub fn script(
    hoipage: &Path,
    jobs: &str,
    out: &Path,
    batch_args: &[String],
    o: &SlurmOptions,
) -> String {
    let n = o.array_size.max(1);
    let mut s = String::from(
        "#!/bin/bash\n# Written by hoipage batch --slurm (docs/batch.md). Each array task runs one shard;\n# a task that dies leaves claims that the next run takes over.\n",
    );
    s += "#SBATCH --job-name=hoipage-batch\n";
    s += &format!(
        "#SBATCH --array=0-{}{}\n",
        n - 1,
        o.max_running.map(|m| format!("%{m}")).unwrap_or_default()
    );
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task.max(1));
    s += "#SBATCH --ntasks=1\n";
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(m) = &o.mem_per_cpu {
        s += &format!("#SBATCH --mem-per-cpu={m}\n");
    }
    s += &format!(
        "#SBATCH --output={}\n",
        out.join("slurm").join("%A_%a.log").display()
    );
    s += "set -euo pipefail\n";
    let mut cmd = vec![
        quote(&hoipage.display().to_string()),
        "batch".into(),
        quote(jobs),
        "-o".into(),
        quote(&out.display().to_string()),
        "--shard".into(),
        format!("\"${{SLURM_ARRAY_TASK_ID}}/{n}\""),
        "--jobs".into(),
        o.cpus_per_task.max(1).to_string(),
        "--threads".into(),
        "1".into(),
        "--no-report".into(),
    ];
    cmd.extend(batch_args.iter().map(|a| quote(a)));
    s += &format!("exec {}\n", cmd.join(" "));
    s
}

/// Writes the script into `OUT/slurm/` and, unless `dry_run`, submits it with `sbatch`;
/// returns the script's path and the job id.
pub fn submit(
    hoipage: &Path,
    jobs: &str,
    out: &Path,
    batch_args: &[String],
    o: &SlurmOptions,
) -> Result<(PathBuf, Option<String>), BatchError> {
    let path = script_path(out);
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).map_err(|e| BatchError::io(&dir, e))?;
    crate::run::write_atomic(&path, script(hoipage, jobs, out, batch_args, o).as_bytes())?;
    if o.dry_run {
        return Ok((path, None));
    }
    let output = Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .map_err(|e| {
            BatchError::Slurm(format!("could not run sbatch ({e}); is Slurm installed?"))
        })?;
    if !output.status.success() {
        return Err(BatchError::Slurm(format!(
            "sbatch refused {}: {}",
            path.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    let id = String::from_utf8_lossy(&output.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    let ids = dir.join("jobs.txt");
    let mut known = std::fs::read_to_string(&ids).unwrap_or_default();
    known += &format!("{id}\n");
    crate::run::write_atomic(&ids, known.as_bytes())?;
    Ok((path, Some(id)))
}

/// The queue's view of the Slurm jobs `OUT/slurm/jobs.txt` lists, when `squeue` runs.
pub fn queue(out: &Path) -> Option<SlurmQueue> {
    let ids: Vec<String> = std::fs::read_to_string(out.join("slurm").join("jobs.txt"))
        .ok()?
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty())
        .collect();
    if ids.is_empty() {
        return None;
    }
    let output = Command::new("squeue")
        .args(["-h", "-r", "-o", "%T", "-j", &ids.join(",")])
        .output()
        .ok()?;
    let mut states: Vec<(String, usize)> = Vec::new();
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        let s = line.trim().to_string();
        if s.is_empty() {
            continue;
        }
        match states.iter_mut().find(|(k, _)| *k == s) {
            Some((_, n)) => *n += 1,
            None => states.push((s, 1)),
        }
    }
    Some(SlurmQueue {
        job_ids: ids,
        states,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_runs_one_shard_per_array_task() {
        let o = SlurmOptions {
            partition: Some("gpu".into()),
            time: Some("1:00:00".into()),
            cpus_per_task: 4,
            mem_per_cpu: None,
            array_size: 3,
            max_running: Some(2),
            dry_run: true,
        };
        let s = script(
            Path::new("/opt/hoipage"),
            "/data/my jobs.jsonl",
            Path::new("/scratch/out"),
            &["--steps".into(), "300".into()],
            &o,
        );
        assert!(s.starts_with("#!/bin/bash\n"));
        for want in [
            "#SBATCH --array=0-2%2\n",
            "#SBATCH --cpus-per-task=4\n",
            "#SBATCH --partition=gpu\n",
            "#SBATCH --time=1:00:00\n",
            "#SBATCH --output=/scratch/out/slurm/%A_%a.log\n",
            "exec /opt/hoipage batch '/data/my jobs.jsonl' -o /scratch/out --shard \"${SLURM_ARRAY_TASK_ID}/3\" --jobs 4 --threads 1 --no-report --steps 300\n",
        ] {
            assert!(s.contains(want), "{want}\n{s}");
        }
        assert!(!s.contains("--mem-per-cpu"));
    }
}
