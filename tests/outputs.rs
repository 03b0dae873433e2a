//! The output policy of every command that writes a folder (docs/outputs.md): nothing hoipage
//! did not write is ever replaced, inputs are never written over, an earlier output of the same
//! kind needs --force, the location is checked before the work, stale partial folders are
//! cleaned, and two runs into one folder cannot both succeed.

mod common;

use common::{SceneOptions, arg, hoipage, write_scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Every file under `dir` with its bytes, for before/after comparisons.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn small_scene(dir: &Path) -> PathBuf {
    write_scene(
        dir,
        &SceneOptions {
            frames: 4,
            ..Default::default()
        },
    );
    dir.to_path_buf()
}

fn optimize(bundle: &Path, out: &Path, extra: &[&str]) -> (String, String, i32) {
    let mut args = vec![
        "optimize",
        arg(bundle),
        "-o",
        arg(out),
        "--steps",
        "5",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    hoipage(&args)
}

/// Starts an optimisation that would run for hours unless stopped.
fn start_long_optimize(bundle: &Path, out: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args([
            "optimize",
            arg(bundle),
            "-o",
            arg(out),
            "--steps",
            "1000000",
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn thesis(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("figures")).unwrap();
    std::fs::write(dir.join("thesis.tex"), "\\chapter{Results}").unwrap();
    std::fs::write(dir.join("figures/plot.pdf"), "%PDF").unwrap();
    dir.to_path_buf()
}

#[test]
fn the_input_bundle_and_folders_holding_it_are_never_written_over() {
    let tmp = tempfile::tempdir().unwrap();
    let b = small_scene(&tmp.path().join("data/bundle"));
    let before = snapshot(tmp.path());
    for out in [b.clone(), tmp.path().join("data"), b.join("..")] {
        let (_, err, code) = optimize(&b, &out, &["--force"]);
        assert_eq!(code, 2, "{}: {err}", out.display());
        assert!(err.contains("input"), "{err}");
    }
    assert_eq!(snapshot(tmp.path()), before, "nothing changed");
    // The default result folder inside the bundle is fine.
    let (_, err, code) = optimize(&b, &b.join("result"), &[]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn folders_hoipage_did_not_write_are_refused_by_every_command() {
    let tmp = tempfile::tempdir().unwrap();
    let b = small_scene(&tmp.path().join("bundle"));
    let res = tmp.path().join("res");
    assert_eq!(optimize(&b, &res, &[]).2, 0);
    let t = thesis(&tmp.path().join("thesis"));
    let before = snapshot(&t);
    let mesh = b.join("objects/suitcase.obj");
    let commands: Vec<Vec<&str>> = vec![
        vec![
            "optimize",
            arg(&b),
            "-o",
            arg(&t),
            "--steps",
            "5",
            "--quiet",
        ],
        vec!["synth", "box-lift", "-o", arg(&t)],
        vec!["demo", "-o", arg(&t)],
        vec!["render", arg(&res), "-o", arg(&t), "--frames", "0"],
        vec!["export", arg(&res), "--format", "obj", "-o", arg(&t)],
        vec![
            "segment",
            arg(&mesh),
            "--parts",
            "handle",
            "--render",
            arg(&t),
        ],
        vec![
            "segment",
            arg(&mesh),
            "--parts",
            "handle",
            "--from-names",
            "-o",
            arg(&t),
        ],
    ];
    for c in &commands {
        for force in [false, true] {
            let mut args = c.clone();
            if force {
                args.push("--force");
            }
            let (_, err, code) = hoipage(&args);
            assert_eq!(code, 2, "{args:?}: {err}");
            assert!(
                err.contains("not written by hoipage") && err.contains("thesis.tex"),
                "{args:?}: {err}"
            );
        }
    }
    assert_eq!(snapshot(&t), before, "the thesis is intact");
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "no partial or lock files left: {left:?}");
}

#[test]
fn an_earlier_output_needs_force_and_the_same_kind() {
    let tmp = tempfile::tempdir().unwrap();
    let b = small_scene(&tmp.path().join("bundle"));
    let res = tmp.path().join("res");
    assert_eq!(optimize(&b, &res, &[]).2, 0);
    let (_, err, code) = optimize(&b, &res, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("--force"), "{err}");
    let first = std::fs::read(res.join("result.json")).unwrap();
    let (_, err, code) = optimize(&b, &res, &["--force", "--seed", "3"]);
    assert_eq!(code, 0, "{err}");
    assert_ne!(
        std::fs::read(res.join("result.json")).unwrap(),
        first,
        "replaced"
    );
    // A result is not a bundle, a render or an OBJ sequence.
    let (_, err, code) = hoipage(&["synth", "box-lift", "-o", arg(&res), "--force"]);
    assert_eq!(code, 2);
    assert!(err.contains("not a bundle"), "{err}");
    let (_, err, code) = hoipage(&["export", arg(&res), "--format", "obj", "-o", arg(&res)]);
    assert_eq!(code, 2, "{err}");
    // A file the user put into an earlier result keeps it.
    std::fs::write(res.join("notes.md"), "keep me").unwrap();
    let (_, err, code) = optimize(&b, &res, &["--force"]);
    assert_eq!(code, 2);
    assert!(err.contains("notes.md"), "{err}");
    assert!(res.join("notes.md").exists());
    // synth replaces its own bundle with --force only.
    let s = tmp.path().join("synth");
    assert_eq!(hoipage(&["synth", "box-lift", "-o", arg(&s)]).2, 0);
    assert_eq!(hoipage(&["synth", "box-lift", "-o", arg(&s)]).2, 2);
    assert_eq!(
        hoipage(&["synth", "box-lift", "-o", arg(&s), "--force"]).2,
        0
    );
}

#[test]
fn an_unwritable_output_fails_before_the_optimisation() {
    let tmp = tempfile::tempdir().unwrap();
    let b = small_scene(&tmp.path().join("bundle"));
    // A path through a file cannot be created (root ignores permission bits; this it cannot).
    let blocker = tmp.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    let out = blocker.join("result");
    let mut child = start_long_optimize(&b, &out);
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("the output was not checked before the optimisation");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(2));
}

#[test]
fn stale_partial_folders_are_removed_and_concurrent_runs_cannot_both_succeed() {
    let tmp = tempfile::tempdir().unwrap();
    let b = small_scene(&tmp.path().join("bundle"));
    let res = tmp.path().join("res");
    // What a killed run leaves: a partial folder with hoipage's marker.
    let stale = tmp.path().join(".res.partial-AbC123");
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(
        stale.join(".hoipage-output.json"),
        r#"{"hoipage_output": "result", "hoipage_version": "0.1.0", "files": []}"#,
    )
    .unwrap();
    std::fs::write(stale.join("poses.npy"), "half").unwrap();
    let (_, err, code) = optimize(&b, &res, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("removed") && err.contains(".res.partial-AbC123"),
        "{err}"
    );
    assert!(!stale.exists());

    // A long run holds the folder; a second run into it is refused at once.
    let out = tmp.path().join("shared");
    let mut first = start_long_optimize(&b, &out);
    let lock = tmp.path().join(".shared.lock");
    let start = Instant::now();
    while !lock.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the first run never claimed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let (_, err, code) = optimize(&b, &out, &["--force"]);
    let _ = first.kill();
    let _ = first.wait();
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("another hoipage run"), "{err}");
}

#[test]
fn files_written_into_a_synthetic_bundle_keep_it_hoipage_s_own() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    assert_eq!(hoipage(&["synth", "suitcase-carry", "-o", arg(&b)]).2, 0);
    let mesh = b.join("objects/suitcase.obj");
    let (_, err, code) = hoipage(&[
        "segment",
        arg(&mesh),
        "--parts",
        "handle,main compartment",
        "--from-names",
        "--bundle",
        arg(&b),
        "--object",
        "suitcase",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(b.join("objects/suitcase_points.npy").exists());
    // segment recorded its files in the bundle's marker: --force may replace it.
    let (_, err, code) = hoipage(&["synth", "suitcase-carry", "-o", arg(&b), "--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(!b.join("objects/suitcase_points.npy").exists());
}
