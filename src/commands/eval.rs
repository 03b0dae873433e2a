//! `hoipage eval`: the paper's metrics of one or more results (docs/metrics.md).

use anyhow::{Context, Result, bail};
use bundle::{LoadOptions, LoadedBundle, read_result};
use clap::Args;
use eval::{Metrics, ObjectGeometry, evaluate, object_diversity};
use optim::{IndexSettings, Poses};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Flags of `hoipage eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Result folders (or their result.json); several results of one bundle also give the
    /// motion diversity. A bundle with ground truth instead evaluates that ground truth.
    #[arg(required = true)]
    pub results: Vec<PathBuf>,
    /// A bundle whose `ground_truth` poses to compare with [default: the result's own bundle's,
    /// when it has one].
    #[arg(long, value_name = "BUNDLE")]
    pub gt: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// One evaluated result.
pub struct Evaluated {
    /// The result folder.
    pub result: PathBuf,
    /// Its metrics.
    pub metrics: Metrics,
    /// Its poses (internal frame).
    pub poses: Poses,
    /// Its bundle's manifest path.
    pub bundle: PathBuf,
}

/// Evaluates one result folder.
pub fn evaluate_result(result: &Path, gt: Option<&Path>) -> Result<(Evaluated, optim::Problem)> {
    // A bundle instead of a result: evaluate its ground truth (what a perfect fit scores).
    let is_bundle = result.join("scene.json").is_file() && !result.join("result.json").is_file()
        || result.file_name().is_some_and(|n| n == "scene.json");
    if is_bundle {
        let bundle = LoadedBundle::load(result, &LoadOptions::default())?;
        let Some(poses) = bundle.ground_truth.clone() else {
            bail!(
                "{}: a bundle without \"ground_truth\" has nothing to evaluate; give a result folder",
                result.display()
            );
        };
        let problem = bundle.problem(IndexSettings::exact())?;
        let metrics = metrics_of(&bundle, &problem, &poses, Some(&poses));
        let manifest = bundle.dir.join("scene.json");
        return Ok((
            Evaluated {
                result: result.to_path_buf(),
                metrics,
                poses,
                bundle: manifest,
            },
            problem,
        ));
    }
    let (manifest, bundle_path) = read_result(result)?;
    let bundle = LoadedBundle::load(&bundle_path, &LoadOptions::default())
        .with_context(|| format!("loading the bundle of {}", result.display()))?;
    let problem = bundle.problem(IndexSettings::exact())?;
    let poses = bundle::result::read_result_poses(result, &manifest, &bundle)?;
    let truth = match gt {
        Some(g) => {
            let b = LoadedBundle::load(g, &LoadOptions::default())?;
            let Some(t) = b.ground_truth else {
                bail!("{}: the bundle has no \"ground_truth\"", g.display());
            };
            if t.len() != poses.len() || t.first().map(Vec::len) != poses.first().map(Vec::len) {
                bail!(
                    "{}: its ground truth has {} objects × {} frames; the result has {} × {}",
                    g.display(),
                    t.len(),
                    t.first().map_or(0, Vec::len),
                    poses.len(),
                    poses.first().map_or(0, Vec::len)
                );
            }
            Some(t)
        }
        None => bundle.ground_truth.clone(),
    };
    let metrics = metrics_of(&bundle, &problem, &poses, truth.as_ref());
    Ok((
        Evaluated {
            result: result.to_path_buf(),
            metrics,
            poses,
            bundle: bundle_path,
        },
        problem,
    ))
}

fn metrics_of(
    bundle: &LoadedBundle,
    problem: &optim::Problem,
    poses: &Poses,
    truth: Option<&Poses>,
) -> Metrics {
    let geometry: Vec<ObjectGeometry> = bundle
        .objects
        .iter()
        .zip(&bundle.manifest.objects)
        .map(|(o, spec)| ObjectGeometry {
            mesh: &o.mesh,
            up: o.up,
            symmetry: declared_symmetry(spec),
        })
        .collect();
    evaluate(problem, &geometry, poses, truth)
}

/// The readable table of one result's metrics.
pub fn table(m: &Metrics) -> String {
    let mut s = String::new();
    let row = |s: &mut String, k: &str, v: String| {
        let _ = writeln!(s, "  {k:<34} {v}");
    };
    row(
        &mut s,
        "human smoothness (m)",
        format!("{:.4}", m.human_smoothness),
    );
    row(
        &mut s,
        "object smoothness (m)",
        format!("{:.4}", m.object_smoothness),
    );
    row(&mut s, "non-collision", format!("{:.4}", m.non_collision));
    row(&mut s, "contact (≤ 1 cm)", format!("{:.3}", m.contact));
    row(
        &mut s,
        "contact (paper: colliding frames)",
        format!("{:.3}", m.contact_colliding),
    );
    let a = m.part_contact_accuracy;
    row(
        &mut s,
        "part contact accuracy @1/3/5 cm",
        format!("{:.3} / {:.3} / {:.3}", a[0], a[1], a[2]),
    );
    row(
        &mut s,
        "part contact distance (m)",
        format!("{:.4}", m.part_contact_distance),
    );
    for e in &m.edges {
        let med = {
            let mut v = e.per_frame.clone();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let min = e.per_frame.iter().copied().fold(f64::INFINITY, f64::min);
        let _ = writeln!(
            s,
            "    edge {} ({}): median {:.4} m, closest {:.4} m",
            e.name,
            if e.continuous {
                "continuous"
            } else {
                "not continuous"
            },
            med,
            min
        );
    }
    if let Some(errs) = &m.pose_errors {
        let _ = writeln!(
            s,
            "  {:<20} {:>9} {:>9} {:>9} {:>10} {:>10}",
            "vs ground truth", "rot med°", "rot max°", "tilt med°", "trans med", "trans max"
        );
        for e in errs {
            let _ = writeln!(
                s,
                "  {:<20} {:>9.2} {:>9.2} {:>9.2} {:>7.2} cm {:>7.2} cm",
                e.object,
                e.rotation_median_deg,
                e.rotation_max_deg,
                e.tilt_median_deg,
                e.translation_median_cm,
                e.translation_max_cm
            );
        }
    }
    s
}

/// Runs the command.
pub fn run(args: EvalArgs) -> Result<u8> {
    let mut all = Vec::new();
    let mut problem = None;
    for r in &args.results {
        let (e, p) = evaluate_result(r, args.gt.as_deref())?;
        all.push(e);
        problem.get_or_insert(p);
    }
    let same_bundle = all.iter().all(|e| e.bundle == all[0].bundle);
    let diversity = match (&problem, same_bundle) {
        (Some(p), true) => {
            object_diversity(p, &all.iter().map(|e| e.poses.clone()).collect::<Vec<_>>())
        }
        _ => None,
    };
    if args.json {
        let out = serde_json::json!({
            "results": all.iter().map(|e| serde_json::json!({
                "result": e.result.display().to_string(),
                "metrics": e.metrics,
            })).collect::<Vec<_>>(),
            "object_diversity": diversity,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for e in &all {
            println!("{}", e.result.display());
            print!("{}", table(&e.metrics));
        }
        if let Some(d) = diversity {
            println!(
                "object motion diversity over {} results (m): {d:.4}",
                all.len()
            );
        } else if all.len() > 1 {
            println!(
                "object motion diversity: the results come from different bundles; not computed"
            );
        }
    }
    Ok(crate::exit::OK)
}

/// The symmetry group a manifest object declares, in its mesh's canonical axes (the world's
/// declared axes do not touch them); `None`: detect it.
fn declared_symmetry(spec: &bundle::manifest::ObjectSpec) -> Option<eval::symmetry::SymmetryGroup> {
    use bundle::manifest::{SymmetryGeneratorSpec as G, SymmetrySpec as S};
    use eval::symmetry::{SymmetryGenerator, SymmetryGroup};
    let axis = |a: &[f64; 3]| *a;
    match spec.symmetry.as_ref()? {
        S::Keyword(k) if k == "none" => Some(SymmetryGroup::trivial()),
        S::Keyword(_) => None,
        S::Generators(list) => {
            let gens: Vec<SymmetryGenerator> = list
                .iter()
                .map(|g| match g {
                    G::Revolution { revolution } => SymmetryGenerator::Revolution {
                        revolution: axis(revolution),
                    },
                    G::Discrete { axis: a, fold } => SymmetryGenerator::Discrete {
                        axis: axis(a),
                        fold: *fold,
                    },
                })
                .collect();
            // Checked at load: the generators are valid.
            SymmetryGroup::from_generators(&gens).ok()
        }
    }
}
