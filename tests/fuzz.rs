//! A bounded mutation fuzzer for every parser of user files, on stable Rust: each target starts
//! from valid seed files, mutates them (bit flips, byte runs, cut and repeated chunks, numbers
//! swapped for extreme ones) and feeds them to the parser, which must return `Ok` or `Err`,
//! never panic. Every file under `tests/data/bad/<target>/` (inputs that once crashed, or
//! hostile hand-written ones) is replayed first. Seeds that are not shipped elsewhere live in
//! `tests/data/fuzz/`.
//!
//! Time per target: `HOIPAGE_FUZZ_SECS` (default 2 s). A panic prints the input's path under
//! `target/fuzz-crashes/`, to be kept as a regression file under `tests/data/bad/`.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// xorshift64*: deterministic per target, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const EXTREMES: [&[u8]; 12] = [
    b"0",
    b"-1",
    b"1e308",
    b"-1e308",
    b"NaN",
    b"99999999999999999999",
    b"18446744073709551616",
    b"{frame:065536}",
    b"\"",
    b"\xc3\xa9",
    b"\x00\x00\x00\x00",
    b"\xff\xff\xff\xff",
];

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = v.len();
        match rng.below(7) {
            0 if len > 0 => {
                let i = rng.below(len);
                v[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                v[i] = rng.next() as u8;
            }
            2 if len > 0 => {
                let i = rng.below(len);
                let n = rng.below(16).min(len - i);
                v.drain(i..i + n);
            }
            3 => {
                let i = rng.below(len + 1);
                let e = EXTREMES[rng.below(EXTREMES.len())];
                v.splice(i..i, e.iter().copied());
            }
            4 if len > 0 => {
                // Replace a run of digits by an extreme number.
                let i = rng.below(len);
                if let Some(s) = v[i..].iter().position(|b| b.is_ascii_digit()) {
                    let s = i + s;
                    let e = v[s..]
                        .iter()
                        .position(|b| !b.is_ascii_digit())
                        .map_or(len, |x| s + x);
                    let r = EXTREMES[rng.below(7)];
                    v.splice(s..e, r.iter().copied());
                }
            }
            5 if len > 0 => {
                // Repeat a chunk.
                let i = rng.below(len);
                let n = (1 + rng.below(64)).min(len - i);
                let chunk = v[i..i + n].to_vec();
                let at = rng.below(len + 1);
                v.splice(at..at, chunk);
            }
            _ => v.truncate(rng.below(len + 1)),
        }
    }
    v
}

/// A parser under test: bytes in, and a scratch folder for parsers that read files.
type Parse = Box<dyn Fn(&[u8], &Path)>;

/// One parser: a name, seed inputs, and a function that parses bytes (written to `scratch` when
/// the parser reads files).
struct Target {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    parse: Parse,
}

fn file_parser(ext: &'static str, f: impl Fn(&Path) + 'static) -> Parse {
    Box::new(move |bytes: &[u8], scratch: &Path| {
        let p = scratch.join(format!("input.{ext}"));
        std::fs::write(&p, bytes).unwrap();
        f(&p);
    })
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(root().join(rel)).unwrap()
}

fn png(w: u32, h: u32) -> Vec<u8> {
    let img = image::GrayImage::from_fn(w, h, |x, y| image::Luma([((x + y) % 2 * 255) as u8]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn targets() -> Vec<Target> {
    let mut pag_seeds: Vec<Vec<u8>> = std::fs::read_dir(root().join("assets/pag"))
        .unwrap()
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    pag_seeds.push(read("tests/data/pag/broken/22_case_and_spacing.txt"));
    let motion = body::SmplxMotion {
        global_orient: vec![glam::DVec3::ZERO; 2],
        body_pose: vec![[glam::DVec3::ZERO; 21]; 2],
        betas: vec![vec![0.0; 10]],
        transl: vec![glam::DVec3::ZERO; 2],
        hand_pose: vec![[glam::DVec3::new(0.1, 0.0, -0.2); 30]; 2],
    };
    let ply_ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec();
    let mut ply_binary = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        ply_binary.extend(v.to_le_bytes());
    }
    ply_binary.push(3);
    for i in [0i32, 1, 2] {
        ply_binary.extend(i.to_le_bytes());
    }
    vec![
        Target {
            name: "pag",
            seeds: pag_seeds,
            parse: Box::new(|b, _| {
                let text = String::from_utf8_lossy(b);
                let _ = pag::check(&text, &pag::CheckOptions { repair: true });
            }),
        },
        Target {
            name: "manifest",
            seeds: vec![read("assets/examples/suitcase/scene.json")],
            parse: Box::new(|b, _| {
                if let Ok(m) = serde_json::from_slice::<bundle::Manifest>(b) {
                    let p = Path::new("scene.json");
                    let _ = bundle::check::check_manifest(p, &m);
                    let _ = bundle::check::check_names(p, &m);
                }
            }),
        },
        Target {
            name: "npy",
            seeds: vec![
                read("assets/examples/suitcase/gt/poses.npy"),
                read("assets/examples/suitcase/humans/person_1_parts.npy"),
            ],
            parse: Box::new(|b, _| {
                let _ = bundle::npy::parse_npy(b);
            }),
        },
        Target {
            name: "npz",
            seeds: vec![read("assets/examples/suitcase/observed/suitcase.npz")],
            parse: Box::new(|b, _| {
                let _ = bundle::npy::Npz::from_bytes(Path::new("x.npz"), b);
            }),
        },
        Target {
            name: "obj",
            seeds: vec![read("assets/examples/suitcase/objects/suitcase.obj")],
            parse: file_parser("obj", |p| {
                let _ = geom::TriMesh::load(p);
            }),
        },
        Target {
            name: "ply",
            seeds: vec![ply_ascii, ply_binary],
            parse: file_parser("ply", |p| {
                let _ = geom::TriMesh::load(p);
            }),
        },
        Target {
            name: "gltf",
            seeds: vec![read("tests/data/fuzz/triangle.gltf")],
            parse: file_parser("gltf", |p| {
                let _ = geom::TriMesh::load(p);
            }),
        },
        Target {
            name: "glb",
            seeds: vec![read("tests/data/fuzz/triangle.glb")],
            parse: file_parser("glb", |p| {
                let _ = geom::TriMesh::load(p);
            }),
        },
        Target {
            name: "vertex-labels",
            seeds: vec![br#"{"seat": [0, 2, 3], "leg": [1, 4], "back": []}"#.to_vec()],
            parse: Box::new(|b, _| {
                let _ = bundle::load::vertex_labels::parse_vertex_labels(
                    Path::new("labels.json"),
                    b,
                    6,
                    &[],
                );
                let parts = ["a".to_string(), "b".to_string()];
                let _ = bundle::load::vertex_labels::parse_vertex_labels(
                    Path::new("labels.npy"),
                    b,
                    6,
                    &parts,
                );
            }),
        },
        Target {
            name: "obj-vertices",
            seeds: vec![read("assets/examples/suitcase/objects/suitcase.obj")],
            parse: file_parser("obj", |p| {
                if let (Ok(mesh), Ok(v)) = (
                    geom::TriMesh::load(p),
                    geom::mesh::vertex_labels::file_vertex_positions(p),
                ) {
                    let labels: Vec<i32> = (0..v.len()).map(|i| (i % 3) as i32 - 1).collect();
                    let _ = geom::mesh::vertex_labels::faces_from_vertex_labels(&mesh, &v, &labels);
                }
            }),
        },
        Target {
            name: "png",
            seeds: vec![png(8, 6)],
            parse: file_parser("png", |p| {
                let _ = lift::images::read_mask(p, 0, [8, 6]);
                let _ = lift::images::read_values(p, 0, [8, 6], true);
            }),
        },
        Target {
            name: "motion",
            seeds: vec![bundle::body::encode_motion(&motion)],
            parse: file_parser("npz", |p| {
                let _ = bundle::body::read_motion(p);
            }),
        },
        Target {
            name: "result",
            seeds: vec![
                br#"{"hoipage_result": 1, "hoipage_version": "0.1.0", "bundle": "../scene.json", "frame_count": 2, "fps": 8.0, "axes": {}, "objects": ["a"], "poses": "poses.npy", "chosen_restart": 0, "restarts": [], "loss_history": {"every": 1, "restarts": []}, "settings": {}, "timings": {}, "interrupted": false}"#.to_vec(),
            ],
            parse: file_parser("json", |p| {
                let _ = bundle::read_result(p);
            }),
        },
    ]
}

#[test]
fn no_parser_panics_on_mutated_or_hostile_input() {
    let budget = Duration::from_secs_f64(
        std::env::var("HOIPAGE_FUZZ_SECS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(2.0),
    );
    let scratch = tempfile::tempdir().unwrap();
    let crashes = root().join("target/fuzz-crashes");
    // Panics are caught and reported below; the default hook would print each one.
    std::panic::set_hook(Box::new(|_| {}));
    let mut failures = Vec::new();
    let mut summary = Vec::new();
    for (ti, t) in targets().into_iter().enumerate() {
        let mut inputs: Vec<Vec<u8>> = Vec::new();
        let bad = root().join("tests/data/bad").join(t.name);
        if let Ok(dir) = std::fs::read_dir(&bad) {
            let mut files: Vec<PathBuf> = dir.map(|e| e.unwrap().path()).collect();
            files.sort();
            inputs.extend(files.iter().map(|f| std::fs::read(f).unwrap()));
        }
        let replayed = inputs.len();
        inputs.extend(t.seeds.iter().cloned());
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ (ti as u64 + 1));
        let start = Instant::now();
        let mut runs = 0usize;
        let mut k = 0usize;
        loop {
            let input = if k < inputs.len() {
                inputs[k].clone()
            } else {
                if start.elapsed() >= budget {
                    break;
                }
                let seed = &t.seeds[rng.below(t.seeds.len())];
                mutate(&mut rng, seed)
            };
            k += 1;
            runs += 1;
            let ok =
                std::panic::catch_unwind(AssertUnwindSafe(|| (t.parse)(&input, scratch.path())));
            if ok.is_err() {
                std::fs::create_dir_all(&crashes).unwrap();
                let path = crashes.join(format!("{}-{runs}.bin", t.name));
                std::fs::write(&path, &input).unwrap();
                failures.push(format!("{}: panicked on {}", t.name, path.display()));
                if failures.len() > 20 {
                    break;
                }
            }
        }
        summary.push(format!(
            "{:<9} {runs:>8} inputs ({replayed} regression files) in {:.1} s",
            t.name,
            start.elapsed().as_secs_f64()
        ));
    }
    let _ = std::panic::take_hook();
    println!("{}", summary.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
