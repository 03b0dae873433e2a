//! `hoipage batch`: resumable, failures recorded, shards and racing processes that never run a
//! job twice, Ctrl-C, the report, and results identical to `hoipage optimize`.

mod common;

use common::{SceneOptions, hoipage, run, write_scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `n` small bundles (12 frames, a box carried by a hand of points), different yaws.
fn bundles(dir: &Path, n: usize) -> Vec<PathBuf> {
    (0..n)
        .map(|i| {
            let opts = SceneOptions {
                yaw_deg: 10.0 + 25.0 * i as f64,
                seed: i as u64 + 1,
                ..SceneOptions::default()
            };
            write_scene(&dir.join(format!("scene{i}")), &opts)
        })
        .collect()
}

fn record(out: &Path, job: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join(job).join("job.json")).unwrap()).unwrap()
}

fn json_out(args: &[&str]) -> serde_json::Value {
    let (out, err, code) = hoipage(args);
    assert!(code == 0 || code == 1, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}\n{err}"))
}

const FAST: [&str; 4] = ["--steps", "15", "--paths", "2"];

#[test]
fn a_batch_records_failures_resumes_and_matches_optimize() {
    let tmp = tempfile::tempdir().unwrap();
    let b = bundles(&tmp.path().join("bundles"), 3);
    // a fourth job whose bundle is broken
    let broken = tmp.path().join("bundles/broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("scene.json"), "{ not json").unwrap();
    let lines = tmp.path().join("jobs.jsonl");
    std::fs::write(
        &lines,
        format!(
            "{{\"bundle\": \"bundles/scene0\", \"tags\": {{\"method\": \"ours\"}}}}\n\
             {{\"bundle\": \"bundles/scene1\", \"seed\": 3, \"tags\": {{\"method\": \"ours\"}}}}\n\
             {{\"bundle\": \"bundles/broken\", \"tags\": {{\"method\": \"ours\"}}}}\n\
             {{\"bundle\": \"{}\", \"name\": \"pc-off\", \"ablation\": \"pc\", \"tags\": {{\"method\": \"w/o PC\"}}}}\n",
            b[2].display()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let (o, l) = (out.to_str().unwrap(), lines.to_str().unwrap());
    let mut args = vec!["batch", l, "-o", o, "--json", "--group-by", "method"];
    args.extend(FAST);
    let first = json_out(&args);
    let ran: Vec<&str> = first["outcome"]["ran"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(ran.len(), 3, "{first}");
    for j in ["scene0", "scene1-s3", "pc-off"] {
        assert!(ran.contains(&j), "{j}: {first}");
        assert_eq!(record(&out, j)["status"], "done");
        assert!(out.join(j).join("result/result.json").is_file());
        assert!(out.join(j).join("eval.json").is_file());
        assert!(!out.join(j).join("claim").exists(), "claim left behind");
    }
    // the failure is recorded with a located error and did not stop the batch
    let failed = &first["outcome"]["failed"][0];
    assert_eq!(failed[0], "broken", "{first}");
    let r = record(&out, "broken");
    assert_eq!(r["status"], "failed");
    assert!(
        r["error"].as_str().unwrap().contains("scene.json"),
        "the error names the file: {r}"
    );
    // settings recorded as they ran
    assert_eq!(record(&out, "scene1-s3")["settings"]["seed"], 3);
    assert_eq!(record(&out, "pc-off")["settings"]["ablation"], "pc");
    assert_eq!(record(&out, "scene0")["settings"]["steps"], 15);

    // the report: one row per job, grouped by the tag
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["jobs"].as_array().unwrap().len(), 4);
    let groups = report["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 2);
    let ours = groups
        .iter()
        .find(|g| g["key"]["method"] == "ours")
        .unwrap();
    assert_eq!(
        (
            ours["jobs"].as_u64(),
            ours["done"].as_u64(),
            ours["failed"].as_u64()
        ),
        (Some(3), Some(2), Some(1))
    );
    let nc = &ours["metrics"]["non_collision"];
    assert_eq!(nc["count"], 2);
    assert!(nc["worst"].as_f64().unwrap() <= nc["mean"].as_f64().unwrap() + 1e-12);
    // the pose errors (the bundles have ground truth) and the time are there
    assert!(
        ours["metrics"]["rotation_median_deg"]["mean"]
            .as_f64()
            .is_some()
    );
    assert!(ours["metrics"]["seconds"]["mean"].as_f64().unwrap() > 0.0);
    let csv = std::fs::read_to_string(out.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert!(csv.lines().next().unwrap().contains("non_collision"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| method |") && md.contains("| w/o PC |"),
        "{md}"
    );

    // resume: nothing is fitted again; the failed job stays failed until asked
    let before = std::fs::read(out.join("scene0/job.json")).unwrap();
    let again = json_out(&args);
    assert_eq!(
        again["outcome"]["ran"].as_array().unwrap().len(),
        0,
        "{again}"
    );
    assert_eq!(
        again["outcome"]["already_done"].as_array().unwrap().len(),
        3
    );
    assert_eq!(again["outcome"]["already_failed"][0], "broken");
    assert_eq!(std::fs::read(out.join("scene0/job.json")).unwrap(), before);
    // a crash after the fit but before the record: the job is fitted again
    std::fs::remove_file(out.join("scene0/job.json")).unwrap();
    let third = json_out(&args);
    assert_eq!(third["outcome"]["ran"][0], "scene0", "{third}");
    // other settings into the same folder are refused, naming the jobs
    let (_, err, code) = hoipage(&["batch", l, "-o", o, "--steps", "16", "--paths", "2"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("other settings") && err.contains("scene0"),
        "{err}"
    );

    // the same fit as `hoipage optimize` with the same settings, to the byte
    let single = tmp.path().join("single");
    run(&[
        "optimize",
        b[1].to_str().unwrap(),
        "-o",
        single.to_str().unwrap(),
        "--steps",
        "15",
        "--paths",
        "2",
        "--seed",
        "3",
        "--quiet",
    ]);
    assert_eq!(
        std::fs::read(single.join("poses.npy")).unwrap(),
        std::fs::read(out.join("scene1-s3/result/poses.npy")).unwrap(),
        "batch and optimize disagree"
    );

    // status reads the folder alone
    let status = json_out(&["batch", "status", o, "--json"]);
    assert_eq!(
        (
            status["done"].as_u64(),
            status["failed"].as_u64(),
            status["pending"].as_u64()
        ),
        (Some(3), Some(1), Some(0))
    );
}

#[test]
fn shards_and_racing_processes_never_run_a_job_twice() {
    let tmp = tempfile::tempdir().unwrap();
    bundles(&tmp.path().join("bundles"), 6);
    let jobs = tmp.path().join("bundles");
    let j = jobs.to_str().unwrap();
    // two shards one after the other cover the batch
    let out = tmp.path().join("sharded");
    let o = out.to_str().unwrap();
    let mut ran = Vec::new();
    for shard in ["0/2", "1/2"] {
        let mut a = vec!["batch", j, "-o", o, "--shard", shard, "--json", "--no-eval"];
        a.extend(FAST);
        let r = json_out(&a);
        assert_eq!(r["outcome"]["in_shard"], 3);
        ran.extend(
            r["outcome"]["ran"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string()),
        );
    }
    ran.sort();
    assert_eq!(ran, (0..6).map(|i| format!("scene{i}")).collect::<Vec<_>>());

    // two processes started together on one folder, no shards: claims split the jobs
    let out = tmp.path().join("raced");
    let o = out.to_str().unwrap();
    let spawn = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_hoipage"));
        c.args([
            "batch",
            j,
            "-o",
            o,
            "--json",
            "--no-eval",
            "--jobs",
            "1",
            "--threads",
            "1",
        ])
        .args(FAST)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        c.spawn().unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let racers = [a.id() as u64, b.id() as u64];
    let mut ran: Vec<String> = Vec::new();
    for child in [a, b] {
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        ran.extend(
            v["outcome"]["ran"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_str().unwrap().to_string()),
        );
    }
    ran.sort();
    assert_eq!(
        ran,
        (0..6).map(|i| format!("scene{i}")).collect::<Vec<_>>(),
        "every job ran exactly once"
    );
    // and each record names the racer that fitted it
    for i in 0..6 {
        let pid = record(&out, &format!("scene{i}"))["pid"].as_u64().unwrap();
        assert!(
            racers.contains(&pid),
            "scene{i}: pid {pid} is neither racer {racers:?}"
        );
    }
}

#[cfg(unix)]
#[test]
fn ctrl_c_finishes_the_job_in_flight_and_twice_abandons_it() {
    let tmp = tempfile::tempdir().unwrap();
    bundles(&tmp.path().join("bundles"), 3);
    let j = tmp.path().join("bundles");
    for presses in [1, 2] {
        let out = tmp.path().join(format!("out{presses}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_hoipage"))
            .args(["batch", j.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .args([
                "--json",
                "--no-eval",
                "--jobs",
                "1",
                "--steps",
                "1500",
                "--paths",
                "2",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // wait until the first job is claimed (it is then fitting)
        let start = Instant::now();
        while !out.join("scene0/claim").exists() {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "no claim appeared"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        for _ in 0..presses {
            Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            std::thread::sleep(Duration::from_millis(300));
        }
        let start = Instant::now();
        while child.try_wait().unwrap().is_none() {
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "the batch did not stop"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let o = child.wait_with_output().unwrap();
        let v: serde_json::Value = serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
        let names = |k: &str| v["outcome"][k].as_array().unwrap().len();
        assert_eq!(names("not_started"), 2, "{v}");
        if presses == 1 {
            // the job in flight ran to its end and is recorded
            assert_eq!(names("ran"), 1, "{v}");
            assert_eq!(record(&out, "scene0")["status"], "done");
        } else {
            assert_eq!(names("abandoned"), 1, "{v}");
            assert!(!out.join("scene0/job.json").exists());
        }
        for i in 0..3 {
            assert!(
                !out.join(format!("scene{i}/claim")).exists(),
                "a claim was left"
            );
        }
    }
}

#[test]
fn bad_batch_inputs_are_refused_with_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let b = bundles(&tmp.path().join("bundles"), 1);
    // the output inside a bundle
    let inside = b[0].join("out");
    let (_, err, code) = hoipage(&[
        "batch",
        b[0].to_str().unwrap(),
        "-o",
        inside.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bundle of job"), "{err}");
    assert!(!inside.exists());
    // a folder with someone's files
    let theirs = tmp.path().join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("thesis.tex"), "…").unwrap();
    let (_, err, code) = hoipage(&[
        "batch",
        b[0].to_str().unwrap(),
        "-o",
        theirs.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a batch folder"), "{err}");
    assert_eq!(std::fs::read_dir(&theirs).unwrap().count(), 1);
    // a bad job line, a bad shard
    let lines = tmp.path().join("jobs.jsonl");
    std::fs::write(&lines, "{\"bundle\": \"bundles/scene0\", \"seeds\": 3}\n").unwrap();
    let out = tmp.path().join("out");
    let (_, err, code) = hoipage(&[
        "batch",
        lines.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("jobs.jsonl line 1") && err.contains("\"seeds\""),
        "{err}"
    );
    let (_, err, code) = hoipage(&[
        "batch",
        b[0].to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--shard",
        "2/2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--shard"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_dry_run_writes_the_slurm_script_and_submits_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    bundles(&tmp.path().join("bundles"), 3);
    let out = tmp.path().join("out");
    let j = tmp.path().join("bundles");
    let stdout = run(&[
        "batch",
        j.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--slurm",
        "--dry-run",
        "--array-size",
        "2",
        "--cpus-per-task",
        "4",
        "--time",
        "0:30:00",
        "--steps",
        "50",
    ]);
    assert!(stdout.contains("not submitted"), "{stdout}");
    let script = std::fs::read_to_string(out.join("slurm/batch.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-1\n",
        "#SBATCH --cpus-per-task=4\n",
        "#SBATCH --time=0:30:00\n",
        "--shard \"${SLURM_ARRAY_TASK_ID}/2\" --jobs 4 --threads 1",
        "--steps 50",
    ] {
        assert!(script.contains(want), "{want}:\n{script}");
    }
    assert!(!out.join("slurm/jobs.txt").exists());
    // the folder is a batch already; status reads it
    let (s, e, code) = hoipage(&["batch", "status", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{e}");
    assert!(
        s.contains("3 job(s): 0 done, 0 failed, 0 running, 0 stale"),
        "{s}"
    );
    // --redo and --shard make no sense with --slurm
    let (_, e, code) = hoipage(&[
        "batch",
        j.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--slurm",
        "--redo",
    ]);
    assert_eq!(code, 2);
    assert!(e.contains("--redo"), "{e}");
}
