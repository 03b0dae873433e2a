//! `hoipage bundle new` and `bundle check` (docs/bundle.md §11): the worked example's commands
//! run as the docs write them, on a chair of our own with PHOSA-style vertex labels and a group
//! structure that means nothing.

use std::path::Path;
use std::process::Command;

/// The worked example's shell block of docs/bundle.md §11, one command per entry, continuation
/// lines joined and comments dropped.
fn example_commands() -> Vec<String> {
    let doc = include_str!("../docs/bundle.md");
    let section = &doc[doc.find("## 11.").expect("docs/bundle.md §11")..];
    let start = section.find("```sh\n").expect("a shell block") + 6;
    let block = &section[start..start + section[start..].find("```").unwrap()];
    let mut commands = Vec::new();
    let mut current = String::new();
    for line in block.lines() {
        let line = match line.find(" #") {
            Some(i) if !line[..i].contains('"') || line[..i].matches('"').count() % 2 == 0 => {
                &line[..i]
            }
            _ => line,
        };
        let line = line.trim_end();
        if let Some(head) = line.strip_suffix('\\') {
            current.push_str(head);
            current.push(' ');
        } else {
            current.push_str(line);
            if !current.trim().is_empty() {
                commands.push(current.trim().to_string());
            }
            current.clear();
        }
    }
    commands
}

/// Splits a command line into words: whitespace outside double quotes separates them.
fn words(line: &str) -> Vec<String> {
    let (mut out, mut word, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            c if c.is_whitespace() && !quoted => {
                if !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
            }
            c => word.push(c),
        }
    }
    if !word.is_empty() {
        out.push(word);
    }
    out
}

fn hoipage_in(dir: &Path, args: &[String]) -> (String, String, i32) {
    let out = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
        out.status.code().unwrap_or(-1),
    )
}

/// A chair of boxes: every box its own 8 vertices and 6 quads. Groups named like a CAD export
/// (`g Body001` …), plus 16 empty groups, and a material library that is not there.
fn write_chair(dir: &Path) {
    let boxes: [(&str, [f64; 3], [f64; 3]); 6] = [
        ("seat", [0.0, 0.45, 0.0], [0.22, 0.02, 0.22]),
        ("backrest", [0.0, 0.75, -0.2], [0.22, 0.28, 0.02]),
        ("legs", [0.2, 0.215, 0.2], [0.02, 0.215, 0.02]),
        ("legs", [-0.2, 0.215, 0.2], [0.02, 0.215, 0.02]),
        ("legs", [0.2, 0.215, -0.2], [0.02, 0.215, 0.02]),
        ("legs", [-0.2, 0.215, -0.2], [0.02, 0.215, 0.02]),
    ];
    let mut obj = String::from("mtllib chair.mtl\n");
    for k in 0..16 {
        obj.push_str(&format!("g unused_{k}\n"));
    }
    let mut labels: Vec<(&str, Vec<usize>)> =
        vec![("seat", vec![]), ("backrest", vec![]), ("legs", vec![])];
    for (b, (part, c, h)) in boxes.iter().enumerate() {
        obj.push_str(&format!("g Body{b:03}\n"));
        let base = b * 8;
        for i in 0..8 {
            let s = |bit: usize| if i & bit != 0 { 1.0 } else { -1.0 };
            obj.push_str(&format!(
                "v {} {} {}\n",
                c[0] + s(1) * h[0],
                c[1] + s(2) * h[1],
                c[2] + s(4) * h[2]
            ));
            labels
                .iter_mut()
                .find(|(n, _)| n == part)
                .unwrap()
                .1
                .push(base + i);
        }
        for f in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            obj.push_str(&format!(
                "f {} {} {} {}\n",
                base + f[0] + 1,
                base + f[1] + 1,
                base + f[2] + 1,
                base + f[3] + 1
            ));
        }
    }
    std::fs::write(dir.join("chair.obj"), obj).unwrap();
    let json: serde_json::Map<String, serde_json::Value> = labels
        .into_iter()
        .map(|(n, v)| (n.to_string(), serde_json::json!(v)))
        .collect();
    std::fs::write(
        dir.join("chair_labels.json"),
        serde_json::to_string(&json).unwrap(),
    )
    .unwrap();
    let pag = serde_json::json!({
        "object part nodes": ["chair, seat", "chair, backrest", "chair, legs"],
        "body part nodes": ["person 1, hips"],
        "interaction edges": [
            {"nodes": ["chair, seat", "person 1, hips"], "is_rel_static": false, "is_continuous": false}
        ],
        "interaction": "A person walks up to a wooden chair and sits down on it.",
        "object states": [
            {"name": "chair", "is_translational": false, "is_rotational": false, "description": "a wooden chair"}
        ],
        "human states": [{"name": "person 1", "description": "the person who sits down"}]
    });
    std::fs::write(dir.join("chair_pag.json"), pag.to_string()).unwrap();
}

#[test]
fn the_worked_example_runs_as_written() {
    let tmp = tempfile::tempdir().unwrap();
    write_chair(tmp.path());
    let commands = example_commands();
    assert_eq!(commands.len(), 3, "{commands:?}");
    let mut outputs = Vec::new();
    for c in &commands {
        let w = words(c);
        assert_eq!(w[0], "hoipage", "{c}");
        let (out, err, code) = hoipage_in(tmp.path(), &w[1..]);
        assert_eq!(code, 0, "{c}\n{out}\n{err}");
        outputs.push(out);
    }
    // The bundle loads as optimize would: the chair's faces in its three parts, the person on
    // the floor 1 m below the camera, 3.2 m ahead.
    let b = bundle::LoadedBundle::load(&tmp.path().join("chair_sit"), &Default::default()).unwrap();
    let faces = b.objects[0].face_part.clone().unwrap();
    for p in 0..3 {
        assert!(faces.contains(&p), "part {p} has no face");
    }
    assert!(faces.iter().all(|&l| l >= 0));
    let h = &b.humans[0];
    let floor = h.vertices[..h.vertex_count]
        .iter()
        .map(|v| v.y)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((floor - 1.0).abs() < 1e-6, "soles at {floor}");
    // `bundle check` names what a fit would stumble on: the empty groups, the missing material
    // library, and that nothing observes the chair yet.
    let check = &outputs[2];
    assert!(check.contains("16 group(s) without faces"), "{check}");
    assert!(check.contains("chair.mtl"), "{check}");
    assert!(check.contains("no observed points"), "{check}");
    assert!(check.contains("chair_sit: 0 errors"), "{check}");
}

#[test]
fn bundle_check_refuses_what_a_fit_cannot_use() {
    let tmp = tempfile::tempdir().unwrap();
    write_chair(tmp.path());
    let d = tmp.path();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // Labels without the seat, which the PAG's edge needs: optimize would refuse the bundle.
    let labels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("chair_labels.json")).unwrap())
            .unwrap();
    let mut no_seat = labels.clone();
    no_seat.as_object_mut().unwrap().remove("seat");
    std::fs::write(d.join("no_seat.json"), no_seat.to_string()).unwrap();
    let base = [
        "bundle",
        "new",
        "--pag",
        "chair_pag.json",
        "--mesh",
        "chair=chair.obj",
        "--clip",
        "person 1=sit",
        "--start",
        "person 1=0,1.0,3.2",
        "--frames",
        "12",
        "--fps",
        "8",
    ];
    let mut args = s(&base);
    args.extend(s(&["-o", "a", "--labels", "chair=no_seat.json"]));
    let (out, err, code) = hoipage_in(d, &args);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        out.contains("error at \"chair, seat\"") && out.contains("contact edge needs it"),
        "{out}"
    );
    let (out, _, code) = hoipage_in(d, &s(&["bundle", "check", "a"]));
    assert_eq!(code, 1);
    assert!(out.contains("a: 1 errors"), "{out}");
    // A chair in centimetres declared as metres.
    let mut args = s(&base);
    args.extend(s(&[
        "-o",
        "b",
        "--labels",
        "chair=chair_labels.json",
        "--scale",
        "chair=100",
    ]));
    let (out, err, code) = hoipage_in(d, &args);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("a unit slip"), "{out}");
    // Missing pieces are refused before anything is written.
    let mut args = s(&base[..6]);
    args.extend(s(&["--frames", "12", "--fps", "8", "-o", "c"]));
    let (_, err, code) = hoipage_in(d, &args);
    assert_ne!(code, 0);
    assert!(err.contains("\"person 1\" has no motion"), "{err}");
    assert!(!d.join("c").exists());
    let mut args = s(&base);
    args.extend(s(&["-o", "e", "--mesh", "table=chair.obj"]));
    let (_, err, code) = hoipage_in(d, &args);
    assert_ne!(code, 0);
    assert!(err.contains("\"table\": the PAG has no object"), "{err}");
    assert!(!d.join("e").exists());
    // A missing file in `bundle check` is one located error.
    let (out, _, code) = hoipage_in(d, &s(&["bundle", "check", "nowhere"]));
    assert_eq!(code, 1);
    assert!(out.contains("error at") && out.contains("nowhere"), "{out}");
}
