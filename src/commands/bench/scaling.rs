//! `hoipage bench --scaling`: how the objective's cost grows with the scene. Each case is the
//! standard scene with one size changed (frames, canonical object points, mask pixels per
//! frame, people, objects), measured in a child process of its own so that its peak resident
//! memory is its own.

use anyhow::{Context, Result, bail};
use glam::{DVec2, DVec3};
use optim::{
    ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Objective,
    ObjectiveSettings, PoseGradient, Poses, Problem,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// The sizes of one case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneSize {
    /// Frames T.
    pub frames: usize,
    /// Canonical points of each object.
    pub object_points: usize,
    /// Mask pixels of each object per frame.
    pub pixels: usize,
    /// People.
    pub people: usize,
    /// Objects.
    pub objects: usize,
}

/// The sizes of a loaded scene (its first object and frame).
pub fn size_of(problem: &Problem) -> SceneSize {
    let object = &problem.objects[0];
    SceneSize {
        frames: problem.frame_count,
        object_points: object.points.len(),
        pixels: object.frames.first().map_or(0, |f| f.pixels.len()),
        people: problem.humans.len(),
        objects: problem.objects.len(),
    }
}

/// The table's cases: the scene itself, then one size changed at a time (the grid: T =
/// 49…392, 1k/5k/20k object points, 2k/20k pixels, 1/2/4 people, 1/2/4 objects).
pub fn cases(base: SceneSize) -> Vec<(&'static str, SceneSize)> {
    let mut out = vec![("base", base)];
    let mut add = |what: &'static str, change: &dyn Fn(&mut SceneSize)| {
        let mut size = base;
        change(&mut size);
        out.push((what, size));
    };
    for k in [2, 4, 8] {
        add("frames", &|s| s.frames = base.frames * k);
    }
    for n in [1_000, 20_000] {
        add("object points", &|s| s.object_points = n);
    }
    add("pixels", &|s| s.pixels = base.pixels * 10);
    for k in [2, 4] {
        add("people", &|s| s.people = base.people * k);
    }
    for k in [2, 4] {
        add("objects", &|s| s.objects = base.objects * k);
    }
    out
}

/// A deterministic offset in [-1, 1)³ for item `i`, so that resampled points and pixels are
/// not exact duplicates.
fn jitter(i: usize) -> DVec3 {
    let mut r = geom::Rng::new(i as u64);
    DVec3::new(
        r.uniform(-1.0, 1.0),
        r.uniform(-1.0, 1.0),
        r.uniform(-1.0, 1.0),
    )
}

/// `n` items from `items`: evenly spaced ones when fewer, and the items again with `shift(i)`
/// applied when more.
fn resample<T: Copy>(items: &[T], n: usize, shift: impl Fn(T, usize) -> T) -> Vec<T> {
    if items.is_empty() {
        return Vec::new();
    }
    if n <= items.len() {
        return (0..n).map(|i| items[i * items.len() / n]).collect();
    }
    (0..n)
        .map(|i| {
            let x = items[i % items.len()];
            if i < items.len() { x } else { shift(x, i) }
        })
        .collect()
}

/// Frame `f` of a clip stretched to any length by playing the original forwards and backwards.
fn source_frame(f: usize, frames: usize) -> usize {
    let p = f % (2 * frames);
    if p < frames { p } else { 2 * frames - 1 - p }
}

/// The scene resized to `size`: frames played back and forth, object points and pixels
/// resampled (copies moved by up to 1 mm or half a pixel), people and objects copied with their
/// contact edges (every copy of an object is held by every copy of a person, as the original
/// is), poses following their frames.
pub fn resized(
    problem: &Problem,
    poses: &Poses,
    size: SceneSize,
    index: IndexSettings,
) -> Result<(Problem, Poses)> {
    let base = size_of(problem);
    if size.frames == 0 || size.object_points == 0 || size.people == 0 || size.objects == 0 {
        bail!("a resized scene needs at least one frame, point, person and object: {size:?}");
    }
    let frame_map: Vec<usize> = (0..size.frames)
        .map(|f| source_frame(f, base.frames))
        .collect();
    let pixel_factor = size.pixels as f64 / base.pixels.max(1) as f64;
    let pixels = |px: &[DVec2]| -> Vec<DVec2> {
        let n = (px.len() as f64 * pixel_factor).round() as usize;
        resample(px, n, |p, i| p + jitter(i).truncate() * 0.5)
    };
    let mut objects = Vec::new();
    let mut object_poses = Vec::new();
    for copy in 0..size.objects {
        let o = copy % problem.objects.len();
        let obj = &problem.objects[o];
        let labelled: Vec<(DVec3, i32)> = obj
            .points
            .iter()
            .copied()
            .zip(obj.point_part.iter().copied())
            .collect();
        let labelled = resample(&labelled, size.object_points, |(p, l), i| {
            (p + jitter(i) * 1e-3, l)
        });
        let frames: Vec<ObjectFrame> = frame_map
            .iter()
            .map(|&t| {
                let f = &obj.frames[t];
                ObjectFrame {
                    points: f.points.clone(),
                    part_points: f.part_points.clone(),
                    pixels: pixels(&f.pixels),
                    part_pixels: f.part_pixels.iter().map(|p| pixels(p)).collect(),
                }
            })
            .collect();
        let name = if copy < problem.objects.len() {
            obj.name.clone()
        } else {
            format!("{} {}", obj.name, copy + 1)
        };
        objects.push(
            ObjectModel::new(
                name,
                obj.parts.clone(),
                labelled.iter().map(|x| x.0).collect(),
                labelled.iter().map(|x| x.1).collect(),
                obj.sdf.clone(),
                obj.is_translational,
                obj.is_rotational,
                frames,
                index,
            )
            .with_context(|| format!("resizing object {}", obj.name))?,
        );
        object_poses.push(frame_map.iter().map(|&t| poses[o][t]).collect::<Vec<_>>());
    }
    let mut humans = Vec::new();
    for copy in 0..size.people {
        let h = &problem.humans[copy % problem.humans.len()];
        let vertices: Vec<DVec3> = frame_map
            .iter()
            .flat_map(|&t| h.frame(t).iter().copied())
            .collect();
        let name = if copy < problem.humans.len() {
            h.name.clone()
        } else {
            format!("person {}", copy + 1)
        };
        humans.push(
            HumanTrack::new(name, vertices, h.vertex_count, h.part_labels.clone())
                .with_context(|| format!("resizing {}", h.name))?,
        );
    }
    let mut edges = Vec::new();
    for e in &problem.edges {
        for object in (e.object..size.objects).step_by(problem.objects.len()) {
            match e.other {
                ContactOther::Body { human, part } => {
                    for human in (human..size.people).step_by(problem.humans.len()) {
                        edges.push(optim::ContactEdge {
                            object,
                            other: ContactOther::Body { human, part },
                            ..*e
                        });
                    }
                }
                ContactOther::ObjectPart { .. } => edges.push(optim::ContactEdge { object, ..*e }),
            }
        }
    }
    let out = Problem {
        frame_count: size.frames,
        cameras: frame_map.iter().map(|&t| problem.cameras[t]).collect(),
        alignment: frame_map.iter().map(|&t| problem.alignment[t]).collect(),
        objects,
        humans,
        edges,
        image_size: problem.image_size,
        silhouettes: Default::default(),
    };
    out.validate().context("the resized scene")?;
    Ok((out, object_poses))
}

/// What one case's child process reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseTiming {
    /// Building the resized scene's indices (object grids and trees, people's chunks), seconds.
    pub setup_s: f64,
    /// One evaluation with gradient on one thread, milliseconds.
    pub ms_per_evaluation: f64,
    /// Peak resident memory of the process, megabytes (Linux's VmHWM; absent elsewhere).
    pub peak_mb: Option<f64>,
}

/// The process's peak resident set, megabytes, where the system says it.
fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

/// Measures one case in this process: loads the scene, resizes it, times `evaluations`
/// evaluations on one thread.
pub fn measure(
    scene: &Path,
    size: SceneSize,
    exact: bool,
    evaluations: usize,
) -> Result<CaseTiming> {
    let (index, settings) = if exact {
        (IndexSettings::exact(), ObjectiveSettings::reference())
    } else {
        (
            IndexSettings::default(),
            ObjectiveSettings {
                contact_side: optim::settings::ContactSide::Closer,
                ..Default::default()
            },
        )
    };
    // The base scene is loaded without distance grids (only its k-d trees), so that most of
    // the peak is the resized scene's.
    let (problem, poses) = optim::refscene::load(scene, IndexSettings::exact())
        .with_context(|| format!("loading {}", scene.display()))?;
    let t0 = Instant::now();
    let (problem, poses) = resized(&problem, &poses, size, index)?;
    let setup_s = t0.elapsed().as_secs_f64();
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting a one-thread pool")?;
    let objective = Objective::standard(settings);
    let mut grad = PoseGradient::zeros_like(&poses);
    let mut i = 0;
    let ms = one_thread.install(|| {
        super::time_ms(evaluations, || {
            objective.evaluate(&problem, &poses, i, 600, &mut grad);
            i += 1;
        })
    });
    Ok(CaseTiming {
        setup_s,
        ms_per_evaluation: ms,
        peak_mb: peak_resident_mb(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> (Problem, Poses) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/refscene");
        optim::refscene::load(&dir, IndexSettings::exact()).expect("the conformance scene")
    }

    #[test]
    fn a_clip_played_back_and_forth_repeats_its_frames_in_order() {
        let frames: Vec<usize> = (0..10).map(|f| source_frame(f, 4)).collect();
        assert_eq!(frames, [0, 1, 2, 3, 3, 2, 1, 0, 0, 1]);
    }

    #[test]
    fn resampling_keeps_the_items_and_shifts_only_the_copies() {
        let items = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(resample(&items, 2, |x, _| x + 10.0), [1.0, 3.0]);
        assert_eq!(
            resample(&items, 6, |x, _| x + 10.0),
            [1.0, 2.0, 3.0, 4.0, 11.0, 12.0]
        );
        assert!((0..1000).all(|i| jitter(i).abs().max_element() <= 1.0));
    }

    /// Terms that average over frames, objects and people keep their value when the scene is
    /// tiled: what is measured is the same work repeated, not a different scene.
    #[test]
    fn a_resized_scene_has_its_sizes_and_the_same_averaged_fit() {
        let (problem, poses) = scene();
        let base = size_of(&problem);
        let objective = Objective::standard(ObjectiveSettings::reference());
        for (what, size) in cases(base) {
            // Longer clips only repeat more: twice the frames shows it.
            if what == "base" || what == "object points" || size.frames > 2 * base.frames {
                continue;
            }
            let (big, big_poses) =
                resized(&problem, &poses, size, IndexSettings::exact()).expect("resized");
            assert_eq!(size_of(&big), size, "{what}");
            assert_eq!(big_poses.len(), size.objects);
            assert!(big_poses.iter().all(|p| p.len() == size.frames));
            assert_eq!(
                big.edges.len(),
                problem.edges.len() * size.objects * size.people,
                "{what}"
            );
            if what == "pixels" {
                continue;
            }
            for term in [
                "object_cd3d",
                "object_part_cd3d",
                "object_cd2d",
                "intersect",
            ] {
                let a = objective
                    .evaluate_term(term, &problem, &poses)
                    .expect(term)
                    .0;
                let b = objective
                    .evaluate_term(term, &big, &big_poses)
                    .expect(term)
                    .0;
                assert!(
                    (a - b).abs() <= 1e-9 * a.abs().max(1e-12),
                    "{what} {term}: {a} vs {b}"
                );
            }
        }
    }
}

/// One row of the scaling table.
#[derive(Debug, Serialize)]
struct CaseRow {
    /// Which size changed ("base" for the scene itself).
    what: &'static str,
    /// The sizes.
    size: SceneSize,
    /// The changed size over the scene's own (1 for the base).
    size_ratio: f64,
    /// hoipage's default configuration.
    default: CaseTiming,
    /// The exact reference-compatible configuration.
    exact: CaseTiming,
    /// The default's time over the base case's default time.
    default_ratio: f64,
    /// The exact time over the base case's exact time.
    exact_ratio: f64,
}

/// What `hoipage bench --scaling --json` prints.
#[derive(Serialize)]
struct ScalingReport {
    /// Format version.
    hoipage_bench_scaling: u32,
    /// hoipage's version.
    version: &'static str,
    /// Seconds since 1970 (UTC) when the run started.
    unix_time: u64,
    /// Where it ran.
    machine: super::Machine,
    /// The scene folder.
    scene: String,
    /// Evaluations timed per case and configuration.
    evaluations: usize,
    /// The cases, the base first.
    cases: Vec<CaseRow>,
}

/// The changed size's ratio to the base's.
fn size_ratio(what: &str, size: SceneSize, base: SceneSize) -> f64 {
    let r = |a: usize, b: usize| a as f64 / b.max(1) as f64;
    match what {
        "frames" => r(size.frames, base.frames),
        "object points" => r(size.object_points, base.object_points),
        "pixels" => r(size.pixels, base.pixels),
        "people" => r(size.people, base.people),
        "objects" => r(size.objects, base.objects),
        _ => 1.0,
    }
}

/// Runs one case in a child process of this executable and reads its report.
fn run_case(
    args: &super::BenchArgs,
    size: SceneSize,
    exact: bool,
    evaluations: usize,
) -> Result<CaseTiming> {
    let exe = std::env::current_exe().context("finding hoipage's own executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("bench")
        .arg("--scene")
        .arg(&args.scene)
        .arg("--evaluations")
        .arg(evaluations.to_string())
        .arg("--scaling-case")
        .arg(serde_json::to_string(&size)?);
    if exact {
        cmd.arg("--scaling-exact");
    }
    let out = cmd.output().context("starting a scaling case")?;
    if !out.status.success() {
        bail!(
            "the scaling case {size:?} ({}) failed: {}",
            if exact { "exact" } else { "default" },
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    serde_json::from_slice(&out.stdout).with_context(|| {
        format!(
            "reading the scaling case's report: {}",
            String::from_utf8_lossy(&out.stdout).trim()
        )
    })
}

/// `hoipage bench --scaling`.
pub fn run(args: &super::BenchArgs) -> Result<u8> {
    let evaluations = args.evaluations.unwrap_or(5);
    let unix_time = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (problem, _) = optim::refscene::load(&args.scene, IndexSettings::exact())
        .with_context(|| format!("loading {}", args.scene.display()))?;
    let base = size_of(&problem);
    drop(problem);
    if !args.json {
        println!(
            "scene {}; one thread per evaluation, {evaluations} evaluations per case, each case in its own process",
            args.scene.display()
        );
        println!(
            "| changed | T | object points | pixels/frame | people | objects | default ms (× base) | exact ms (× base) | setup s (default) | peak MB default / exact |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
    }
    let mut rows: Vec<CaseRow> = Vec::new();
    for (what, size) in cases(base) {
        let default = run_case(args, size, false, evaluations)?;
        let exact = run_case(args, size, true, evaluations)?;
        let (d0, e0) = rows
            .first()
            .map_or((default.ms_per_evaluation, exact.ms_per_evaluation), |b| {
                (b.default.ms_per_evaluation, b.exact.ms_per_evaluation)
            });
        let row = CaseRow {
            what,
            size,
            size_ratio: size_ratio(what, size, base),
            default_ratio: default.ms_per_evaluation / d0.max(1e-9),
            exact_ratio: exact.ms_per_evaluation / e0.max(1e-9),
            default,
            exact,
        };
        if !args.json {
            let mb = |m: Option<f64>| m.map_or("?".to_string(), |m| format!("{m:.0}"));
            println!(
                "| {} | {} | {} | {} | {} | {} | {:.1} ({:.2}×) | {:.1} ({:.2}×) | {:.2} | {} / {} |",
                if what == "base" {
                    "—".to_string()
                } else {
                    format!("{what} ×{:.1}", row.size_ratio)
                },
                size.frames,
                size.object_points,
                size.pixels,
                size.people,
                size.objects,
                row.default.ms_per_evaluation,
                row.default_ratio,
                row.exact.ms_per_evaluation,
                row.exact_ratio,
                row.default.setup_s,
                mb(row.default.peak_mb),
                mb(row.exact.peak_mb),
            );
        }
        rows.push(row);
    }
    if args.json {
        let report = ScalingReport {
            hoipage_bench_scaling: 1,
            version: env!("CARGO_PKG_VERSION"),
            unix_time,
            machine: super::machine(),
            scene: args.scene.display().to_string(),
            evaluations,
            cases: rows,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(crate::exit::OK)
}
