//! Golden-file tests of `hoipage pag check`: every broken reply under `tests/data/pag/broken`
//! must yield exactly its `.report` (and, where listed in `REPAIR`, its `.repair.report`).
//!
//! Set `HOIPAGE_UPDATE_GOLDEN=1` to rewrite the golden files after an intended change, then
//! review the diff.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> (String, String, i32) {
    let out = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("hoipage runs");
    (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
        out.status.code().unwrap_or(-1),
    )
}

fn golden(path: &Path, actual: &str) -> Result<(), String> {
    if std::env::var_os("HOIPAGE_UPDATE_GOLDEN").is_some() {
        std::fs::write(path, actual).unwrap();
        return Ok(());
    }
    let expected = std::fs::read_to_string(path)
        .map_err(|e| format!("missing golden file {}: {e}", path.display()))?;
    if expected != actual {
        return Err(format!(
            "{} differs\n--- expected\n{expected}\n--- actual\n{actual}",
            path.display()
        ));
    }
    Ok(())
}

#[test]
fn broken_replies_match_their_golden_reports() {
    let dir = root().join("tests/data/pag/broken");
    let repair_list = std::fs::read_to_string(dir.join("REPAIR")).unwrap();
    let mut failures = Vec::new();
    let mut count = 0;
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    names.sort();
    for path in names {
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let rel = format!("tests/data/pag/broken/{stem}.txt");
        let mut modes = vec![(vec!["pag", "check", rel.as_str()], format!("{stem}.report"))];
        if repair_list.lines().any(|l| l.trim() == stem) {
            modes.push((
                vec!["pag", "check", "--repair", rel.as_str()],
                format!("{stem}.repair.report"),
            ));
        }
        for (args, golden_name) in modes {
            let (stdout, stderr, code) = run(&args);
            assert!(stderr.is_empty(), "{rel}: unexpected stderr: {stderr}");
            let actual = format!("{stdout}[exit {code}]\n");
            if let Err(e) = golden(&dir.join(golden_name), &actual) {
                failures.push(e);
            }
            count += 1;
        }
    }
    assert!(count >= 15, "only {count} golden reports");
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn paper_examples_and_shipped_graphs_are_valid() {
    for name in [
        "umbrella_suitcase",
        "bike",
        "guitar",
        "ironing",
        "two_people_box",
    ] {
        let rel = format!("assets/pag/{name}.json");
        let (stdout, _, code) = run(&["pag", "check", &rel]);
        assert_eq!(code, 0, "{rel}:\n{stdout}");
        assert!(
            stdout.contains(": valid: 0 errors, 0 warnings"),
            "{rel}:\n{stdout}"
        );
    }
}

#[test]
fn json_report_lists_every_diagnostic_with_code_and_path() {
    let (stdout, _, code) = run(&[
        "pag",
        "check",
        "--json",
        "tests/data/pag/broken/06_unknown_body_part.txt",
    ]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["valid"], false);
    assert_eq!(v["errors"], 4);
    let first = &v["diagnostics"][0];
    assert_eq!(first["severity"], "error");
    assert_eq!(first["code"], "unknown-body-part");
    assert_eq!(first["path"], "$[\"body part nodes\"][0]");
}

#[test]
fn repaired_output_is_written_only_when_valid() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.json");
    let bad = dir.path().join("bad.json");
    let (_, _, code) = run(&[
        "pag",
        "check",
        "--repair",
        "tests/data/pag/broken/22_case_and_spacing.txt",
        "-o",
        good.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let written = std::fs::read_to_string(&good).unwrap();
    assert!(written.contains("\"person 1, right hand\""));
    // The written file is itself valid with nothing left to repair.
    let (stdout, _, code) = run(&["pag", "check", "--repair", good.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(!stdout.contains("repaired at"), "{stdout}");

    let (_, _, code) = run(&[
        "pag",
        "check",
        "--repair",
        "tests/data/pag/broken/06_unknown_body_part.txt",
        "-o",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(!bad.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary files left"
    );
}

#[test]
fn unreadable_input_is_a_usage_or_io_error() {
    let (stdout, stderr, code) = run(&["pag", "check", "tests/data/pag/does-not-exist.json"]);
    assert_eq!(code, 2);
    assert!(stdout.is_empty());
    assert!(
        stderr.contains("cannot read tests/data/pag/does-not-exist.json"),
        "{stderr}"
    );
    let (_, _, code) = run(&["pag", "check"]);
    assert_eq!(code, 2);
}

#[test]
fn thousands_of_unknown_owners_give_a_short_report_with_exact_counts() {
    let text = std::fs::read_to_string(root().join("assets/pag/umbrella_suitcase.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["object states"] = (0..5000)
        .map(|i| serde_json::json!({"name": format!("obj{i}"), "is_translational": true, "is_rotational": false, "description": "x"}))
        .collect();
    doc["object part nodes"] = (0..5000)
        .map(|i| serde_json::Value::String(format!("thing{i}, part")))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("big.json");
    std::fs::write(&p, doc.to_string()).unwrap();
    let (stdout, _, code) = run(&["pag", "check", p.to_str().unwrap()]);
    assert_eq!(code, 1);
    // Was 270 MB: every message listed every object.
    assert!(stdout.len() < 20_000, "{} bytes", stdout.len());
    assert!(
        stdout.contains("and 4980 more unknown-object problems"),
        "{stdout}"
    );
    assert!(
        stdout.contains("and 4990 more"),
        "name lists are cut at 10: {stdout}"
    );
    assert!(stdout.contains("invalid: 5002 errors"), "{stdout}");
    let (json, _, _) = run(&["pag", "check", "--json", p.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["errors"], 5002);
    assert!(v["diagnostics"].as_array().unwrap().len() <= 100);
}
