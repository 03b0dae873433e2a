//! Claim files: how processes that share an output folder (shards, array tasks, machines on one
//! file system) keep from running a job twice, with no coordinator (docs/batch.md, "Claims").
//!
//! A job is claimed by creating `<job>/claim` exclusively (`O_EXCL`, atomic on local file
//! systems and on NFS v3+). The holder rewrites the file's modification time every few seconds
//! (a heartbeat) and removes it when done. A claim is stale when its holder is gone: on the same
//! host, when its process no longer exists; anywhere, when its heartbeat is older than the
//! batch's `stale_after`. A stale claim is taken over by renaming it to a unique name (only one
//! renamer can succeed) and creating a fresh one.

use serde::{Deserialize, Serialize};
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// What a claim file says about its holder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClaimInfo {
    /// Unique per claim: host, process, time and a counter.
    pub token: String,
    /// The holder's host name.
    pub host: String,
    /// The holder's process id.
    pub pid: u32,
    /// When the claim was made (seconds since 1970).
    pub since_unix: f64,
    /// The holder's shard (`I/N`) or Slurm array task, for status.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

/// A claim this process holds; dropping it without [`Claim::release`] leaves the file (as a
/// crash would), which the heartbeat rule then makes stale.
#[derive(Debug)]
pub struct Claim {
    path: PathBuf,
    info: ClaimInfo,
}

/// The result of trying to claim a job.
#[derive(Debug)]
pub enum Claimed {
    /// This process holds the job now.
    Mine(Claim),
    /// Another live holder has it.
    Held(ClaimInfo),
}

/// This machine's host name (for claims and status).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}

fn now_unix() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Whether process `pid` on this host still runs; `None` where that cannot be told (no /proc).
fn process_alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    proc.join("self")
        .exists()
        .then(|| proc.join(pid.to_string()).exists())
}

impl ClaimInfo {
    fn new(shard: Option<&str>) -> ClaimInfo {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let (host, pid, since) = (host_name(), std::process::id(), now_unix());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        ClaimInfo {
            token: format!("{host}-{pid}-{since:.6}-{n}"),
            host,
            pid,
            since_unix: since,
            shard: shard.map(String::from),
        }
    }
}

/// The claim file of the job folder `dir`.
pub fn claim_path(dir: &Path) -> PathBuf {
    dir.join("claim")
}

/// Reads the claim in `dir`, if any, with the age of its heartbeat.
pub fn read_claim(dir: &Path) -> Option<(Option<ClaimInfo>, Duration)> {
    let path = claim_path(dir);
    let meta = std::fs::metadata(&path).ok()?;
    let age = meta
        .modified()
        .ok()
        .and_then(|m| SystemTime::now().duration_since(m).ok())
        .unwrap_or_default();
    let info = std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    Some((info, age))
}

/// Whether a claim read by [`read_claim`] has lost its holder.
pub fn is_stale(info: Option<&ClaimInfo>, age: Duration, stale_after: Duration) -> bool {
    if age > stale_after {
        return true;
    }
    match info {
        // a claim being written, or left half-written by a crash: stale once a few seconds old
        None => age > Duration::from_secs(10),
        Some(i) => i.host == host_name() && process_alive(i.pid) == Some(false),
    }
}

/// Claims the job folder `dir` (which must exist), taking a stale claim over.
pub fn try_claim(
    dir: &Path,
    stale_after: Duration,
    shard: Option<&str>,
) -> std::io::Result<Claimed> {
    let path = claim_path(dir);
    for _ in 0..3 {
        let info = ClaimInfo::new(shard);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                f.write_all(&serde_json::to_vec(&info).unwrap_or_default())?;
                f.sync_all()?;
                return Ok(Claimed::Mine(Claim { path, info }));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
        let Some((held, age)) = read_claim(dir) else {
            continue; // released meanwhile: try again
        };
        if !is_stale(held.as_ref(), age, stale_after) {
            if let Some(h) = held {
                return Ok(Claimed::Held(h));
            }
            // being written right now by someone: theirs
            return Ok(Claimed::Held(ClaimInfo {
                token: String::new(),
                host: "?".into(),
                pid: 0,
                since_unix: now_unix(),
                shard: None,
            }));
        }
        // Take the stale claim over: one rename wins; check it moved the stale file and not a
        // fresh claim someone made meanwhile (then put that back).
        let aside = dir.join(format!("claim.stale.{}", info.token));
        if std::fs::rename(&path, &aside).is_err() {
            continue;
        }
        let moved: Option<ClaimInfo> = std::fs::read(&aside)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        if moved.as_ref().map(|m| &m.token) != held.as_ref().map(|h| &h.token) {
            let _ = std::fs::hard_link(&aside, &path);
            let _ = std::fs::remove_file(&aside);
            if let Some(m) = moved {
                return Ok(Claimed::Held(m));
            }
            continue;
        }
        let _ = std::fs::remove_file(&aside);
    }
    Err(std::io::Error::other(format!(
        "{}: could not claim the job (claims keep changing hands)",
        path.display()
    )))
}

impl Claim {
    /// The holder's details.
    pub fn info(&self) -> &ClaimInfo {
        &self.info
    }

    /// Renews the heartbeat; `false` when the claim is no longer this process's (taken over
    /// after a stall, or removed), in which case the job must stop.
    pub fn heartbeat(&self) -> bool {
        let ours = std::fs::read(&self.path)
            .ok()
            .and_then(|b| serde_json::from_slice::<ClaimInfo>(&b).ok())
            .is_some_and(|i| i.token == self.info.token);
        if ours && let Ok(f) = OpenOptions::new().write(true).open(&self.path) {
            let _ = f.set_modified(SystemTime::now());
        }
        ours
    }

    /// Removes the claim file if it is still this process's.
    pub fn release(self) {
        let ours = std::fs::read(&self.path)
            .ok()
            .and_then(|b| serde_json::from_slice::<ClaimInfo>(&b).ok())
            .is_some_and(|i| i.token == self.info.token);
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LONG: Duration = Duration::from_secs(600);

    #[test]
    fn a_claim_is_exclusive_until_released() {
        let tmp = tempfile::tempdir().unwrap();
        let Claimed::Mine(a) = try_claim(tmp.path(), LONG, Some("0/2")).unwrap() else {
            panic!("first claim")
        };
        assert!(a.heartbeat());
        let Claimed::Held(h) = try_claim(tmp.path(), LONG, None).unwrap() else {
            panic!("second claim while held")
        };
        assert_eq!(h.token, a.info().token);
        assert_eq!(h.shard.as_deref(), Some("0/2"));
        a.release();
        assert!(!claim_path(tmp.path()).exists());
        assert!(matches!(
            try_claim(tmp.path(), LONG, None).unwrap(),
            Claimed::Mine(_)
        ));
    }

    #[test]
    fn a_dead_holder_s_claim_is_taken_over_and_the_old_holder_learns_it() {
        let tmp = tempfile::tempdir().unwrap();
        // a claim by a process of this host that no longer exists
        let mut dead = ClaimInfo::new(None);
        dead.pid = u32::MAX - 7;
        std::fs::write(claim_path(tmp.path()), serde_json::to_vec(&dead).unwrap()).unwrap();
        let (info, age) = read_claim(tmp.path()).unwrap();
        assert!(is_stale(info.as_ref(), age, LONG) || process_alive(1).is_none());
        if process_alive(1).is_none() {
            return; // no /proc: only the heartbeat rule applies (tested below)
        }
        let Claimed::Mine(c) = try_claim(tmp.path(), LONG, None).unwrap() else {
            panic!("a dead holder's claim should be taken over")
        };
        assert!(c.heartbeat());
        // no leftovers from the take-over
        let names: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["claim"]);
    }

    #[test]
    fn an_old_heartbeat_is_stale_and_a_live_one_is_not() {
        let live = ClaimInfo::new(None); // this process: alive
        assert!(!is_stale(Some(&live), Duration::from_secs(5), LONG));
        assert!(is_stale(Some(&live), LONG * 2, LONG));
        // elsewhere: only the heartbeat tells
        let mut remote = live.clone();
        remote.host = "another-node".into();
        remote.pid = u32::MAX - 7;
        assert!(!is_stale(Some(&remote), Duration::from_secs(5), LONG));
        // unreadable claims: being written (fresh) or crashed while writing (old)
        assert!(!is_stale(None, Duration::from_secs(1), LONG));
        assert!(is_stale(None, Duration::from_secs(11), LONG));
        // a claim whose heartbeat is older than stale_after is taken over
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(claim_path(tmp.path()), serde_json::to_vec(&remote).unwrap()).unwrap();
        let f = OpenOptions::new()
            .write(true)
            .open(claim_path(tmp.path()))
            .unwrap();
        f.set_modified(SystemTime::now() - Duration::from_secs(60))
            .unwrap();
        assert!(matches!(
            try_claim(tmp.path(), Duration::from_secs(30), None).unwrap(),
            Claimed::Mine(_)
        ));
    }

    #[test]
    fn a_claim_taken_over_tells_its_first_holder() {
        let tmp = tempfile::tempdir().unwrap();
        let Claimed::Mine(a) = try_claim(tmp.path(), LONG, None).unwrap() else {
            panic!()
        };
        // someone else replaced it (after deciding it was stale)
        let other = ClaimInfo::new(None);
        std::fs::write(claim_path(tmp.path()), serde_json::to_vec(&other).unwrap()).unwrap();
        assert!(!a.heartbeat());
        a.release(); // leaves the other holder's claim
        assert!(claim_path(tmp.path()).exists());
    }

    #[test]
    fn threads_racing_for_one_job_get_exactly_one_claim() {
        for _ in 0..20 {
            let tmp = tempfile::tempdir().unwrap();
            let wins: usize = std::thread::scope(|s| {
                let handles: Vec<_> = (0..8)
                    .map(|_| s.spawn(|| try_claim(tmp.path(), LONG, None).unwrap()))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| matches!(h.join().unwrap(), Claimed::Mine(_)) as usize)
                    .sum()
            });
            assert_eq!(wins, 1);
        }
    }
}
