//! `hoipage batch --slurm` on a real Slurm: a one-node cluster started on this machine from a
//! configuration in a temporary folder (Debian's `slurm-wlm` and `munge`, which tools/setup.sh
//! installs), a job array over small synthetic bundles, a killed array task finished by a
//! resubmission, and results identical to the same batch run without Slurm.
//!
//! The daemons need root (SlurmUser=root). Where Slurm is missing or the user is not root the
//! test says so loudly and passes, except under `.ci/run` (`HOIPAGE_REQUIRE_SLURM`) or with
//! `CI` set, where it fails.

mod common;

use common::{SceneOptions, hoipage, write_scene};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn which(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A one-node Slurm cluster, stopped when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    socket: PathBuf,
    slurmd: Option<Child>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        for d in ["state", "spool", "log", "munge"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        use std::os::unix::fs::PermissionsExt;
        let munge = dir.join("munge");
        std::fs::set_permissions(&munge, std::fs::Permissions::from_mode(0o700)).unwrap();
        let key = munge.join("munge.key");
        let bytes: Vec<u8> = (0..1024u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(&key, bytes).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        let socket = munge.join("munge.socket");
        let status = Command::new("munged")
            .arg("-f")
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--log-file={}", munge.join("munged.log").display()))
            .arg(format!("--pid-file={}", munge.join("munged.pid").display()))
            .arg(format!("--seed-file={}", munge.join("seed").display()))
            .status()
            .unwrap();
        assert!(status.success(), "munged did not start");
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let conf = dir.join("slurm.conf");
        let d = dir.display();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=hoipage-test\nSlurmctldHost=localhost\nSlurmUser=root\nSlurmdUser=root\n\
                 AuthType=auth/munge\nAuthInfo=socket={sock}\nCredType=cred/munge\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU_Memory\nDefMemPerCPU=256\n\
                 SchedulerType=sched/backfill\nSchedulerParameters=sched_interval=1,bf_interval=1\nStateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
                 SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
                 SlurmctldLogFile={d}/log/slurmctld.log\nSlurmdLogFile={d}/log/slurmd.log\n\
                 SlurmctldPort={p1}\nSlurmdPort={p2}\nReturnToService=2\nMpiDefault=none\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 KillWait=2\nMinJobAge=2\n\
                 NodeName=localhost CPUs={cpus} RealMemory=2048 State=UNKNOWN\n\
                 PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n",
                sock = socket.display(),
                p1 = free_port(),
                p2 = free_port(),
            ),
        )
        .unwrap();
        let mut cluster = Cluster {
            dir: dir.to_path_buf(),
            conf: conf.clone(),
            socket,
            slurmd: None,
        };
        let ok = Command::new("slurmctld")
            .arg("-c")
            .env("SLURM_CONF", &conf)
            .status()
            .unwrap();
        assert!(ok.success(), "slurmctld did not start: {}", cluster.logs());
        cluster.slurmd = Some(
            Command::new("slurmd")
                .args(["-D", "-N", "localhost"])
                .env("SLURM_CONF", &conf)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        // the node comes up idle
        let start = Instant::now();
        loop {
            let out = cluster
                .cmd("sinfo")
                .args(["-h", "-o", "%t"])
                .output()
                .unwrap();
            let state = String::from_utf8_lossy(&out.stdout).trim().to_string();
            if state.starts_with("idle") {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "the node did not come up ({state}): {}",
                cluster.logs()
            );
            std::thread::sleep(Duration::from_millis(300));
        }
        cluster
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn logs(&self) -> String {
        ["slurmctld.log", "slurmd.log"]
            .iter()
            .map(|f| {
                let t = std::fs::read_to_string(self.dir.join("log").join(f)).unwrap_or_default();
                let tail: Vec<&str> = t.lines().rev().take(15).collect();
                format!(
                    "--- {f}\n{}",
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Waits until Slurm's queue holds none of `job`'s tasks.
    fn wait_for(&self, job: &str, limit: Duration) {
        let start = Instant::now();
        loop {
            let out = self.cmd("squeue").args(["-h", "-j", job]).output().unwrap();
            if String::from_utf8_lossy(&out.stdout).trim().is_empty() {
                return;
            }
            assert!(
                start.elapsed() < limit,
                "job {job} still queued: {}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(300));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self.cmd("scontrol").arg("shutdown").status();
        if let Some(mut d) = self.slurmd.take() {
            let _ = d.kill();
            let _ = d.wait();
        }
        let _ = Command::new("munged")
            .arg("-s")
            .arg(format!("--socket={}", self.socket.display()))
            .status();
    }
}

/// Runs `hoipage batch … --slurm` with `SLURM_CONF` set; returns the job id it printed.
fn submit(cluster: &Cluster, args: &[&str]) -> String {
    let out = cluster
        .cmd(env!("CARGO_BIN_EXE_hoipage"))
        .args(args)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{args:?}: {}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    text.split("submitted Slurm job ")
        .nth(1)
        .and_then(|t| t.split(':').next())
        .unwrap_or_else(|| panic!("no job id in {text}"))
        .to_string()
}

fn status(out: &Path) -> serde_json::Value {
    let (o, e, code) = hoipage(&["batch", "status", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{e}");
    serde_json::from_str(&o).unwrap()
}

#[test]
fn a_slurm_job_array_fits_the_batch_and_a_resubmission_finishes_a_killed_task() {
    let required =
        std::env::var_os("HOIPAGE_REQUIRE_SLURM").is_some() || std::env::var_os("CI").is_some();
    let missing: Vec<&str> = [
        "slurmctld",
        "slurmd",
        "munged",
        "sbatch",
        "squeue",
        "scancel",
    ]
    .into_iter()
    .filter(|c| !which(c))
    .collect();
    if !missing.is_empty() || !is_root() {
        let why = if missing.is_empty() {
            "the Slurm daemons need root".to_string()
        } else {
            format!("{} not installed", missing.join(", "))
        };
        assert!(
            !required,
            "Slurm test required here, but {why} (tools/setup.sh installs Slurm)"
        );
        eprintln!(
            "\n\n*** SKIPPED: {why}, so hoipage batch --slurm is not run on a real Slurm. ***\n"
        );
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let phase = |what: &str| {
        eprintln!(
            "slurm test: {what} after {:.1} s",
            t0.elapsed().as_secs_f64()
        )
    };
    let cluster = Cluster::start(&tmp.path().join("slurm"));
    phase("cluster up");
    let bundles = tmp.path().join("bundles");
    for i in 0..6 {
        let o = SceneOptions {
            yaw_deg: 15.0 + 20.0 * i as f64,
            seed: i + 1,
            ..SceneOptions::default()
        };
        write_scene(&bundles.join(format!("scene{i}")), &o);
    }
    let j = bundles.to_str().unwrap();
    let settings = ["--steps", "15", "--paths", "2"];

    // 1. six jobs over three array tasks
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    let mut args = vec![
        "batch",
        j,
        "-o",
        o,
        "--slurm",
        "--array-size",
        "3",
        "--cpus-per-task",
        "1",
    ];
    args.extend(settings);
    let id = submit(&cluster, &args);
    cluster.wait_for(&id, Duration::from_secs(300));
    phase("first array done");
    let s = status(&out);
    assert_eq!(s["done"], 6, "{s}\n{}", cluster.logs());
    assert_eq!(s["slurm"]["job_ids"][0], id.as_str());
    let mut tasks = std::collections::BTreeSet::new();
    for i in 0..6 {
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(format!("scene{i}/job.json"))).unwrap())
                .unwrap();
        let shard = r["shard"].as_str().unwrap().to_string();
        assert!(
            shard.starts_with(&format!("{}/3 (slurm {id}_", i % 3)),
            "{shard}"
        );
        tasks.insert(shard);
    }
    assert_eq!(tasks.len(), 3, "three array tasks ran: {tasks:?}");
    let (_, e, code) = hoipage(&["batch", "report", o]);
    assert_eq!(code, 0, "{e}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["groups"][0]["done"], 6);

    // 2. the same batch without Slurm: the same poses, to the byte
    let local = tmp.path().join("local");
    let mut args = vec!["batch", j, "-o", local.to_str().unwrap(), "--quiet"];
    args.extend(settings);
    let (_, e, code) = hoipage(&args);
    assert_eq!(code, 0, "{e}");
    for i in 0..6 {
        let p = format!("scene{i}/result/poses.npy");
        assert_eq!(
            std::fs::read(out.join(&p)).unwrap(),
            std::fs::read(local.join(&p)).unwrap(),
            "{p}: Slurm and local runs differ"
        );
    }

    phase("local batch done");
    // 3. kill one array task mid-run; a resubmission finishes only what it left
    let out2 = tmp.path().join("out2");
    let o2 = out2.to_str().unwrap();
    let slow = [
        "batch",
        j,
        "-o",
        o2,
        "--slurm",
        "--array-size",
        "3",
        "--cpus-per-task",
        "1",
        "--steps",
        "300",
        "--paths",
        "2",
        "--no-eval",
    ];
    let id = submit(&cluster, &slow);
    let start = Instant::now();
    while !out2.join("scene0/claim").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "task 0 never started: {}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let killed = cluster
        .cmd("scancel")
        .arg(format!("{id}_0"))
        .status()
        .unwrap();
    assert!(killed.success());
    phase("task 0 killed");
    cluster.wait_for(&id, Duration::from_secs(300));
    phase("second array done");
    let s = status(&out2);
    // task 0 held scene0 and scene3: neither is done; the other four are
    assert_eq!(s["done"], 4, "{s}");
    let left: Vec<String> = s["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|j| j[1] != "done")
        .map(|j| j[0].as_str().unwrap().to_string())
        .collect();
    assert_eq!(left, ["scene0", "scene3"], "{s}");
    let before: Vec<Vec<u8>> = [1, 2, 4, 5]
        .iter()
        .map(|i| std::fs::read(out2.join(format!("scene{i}/job.json"))).unwrap())
        .collect();
    let id2 = submit(&cluster, &slow);
    cluster.wait_for(&id2, Duration::from_secs(300));
    phase("resubmission done");
    let s = status(&out2);
    assert_eq!(s["done"], 6, "{s}\n{}", cluster.logs());
    for (k, i) in [1, 2, 4, 5].iter().enumerate() {
        assert_eq!(
            std::fs::read(out2.join(format!("scene{i}/job.json"))).unwrap(),
            before[k],
            "scene{i} was fitted again"
        );
    }
    for i in [0, 3] {
        let r: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out2.join(format!("scene{i}/job.json"))).unwrap(),
        )
        .unwrap();
        assert!(
            r["shard"]
                .as_str()
                .unwrap()
                .contains(&format!("slurm {id2}_")),
            "scene{i} should be finished by the resubmission: {r}"
        );
    }
    drop(cluster);
}
