//! The paper's metrics of results (docs/metrics.md): each result against its bundle (and the
//! bundle's ground truth when it has one), and the motion diversity of several results of one
//! bundle.

use crate::error::{PipelineError, Result};
use bundle::{LoadOptions, LoadedBundle};
use eval::{Metrics, ObjectGeometry, evaluate, object_diversity};
use optim::{IndexSettings, Poses};
use std::path::{Path, PathBuf};

/// The metrics of several results.
#[derive(Debug)]
pub struct EvalOutcome {
    /// One entry per result, in the order given.
    pub results: Vec<Evaluated>,
    /// The object motion diversity (m) when there are several results of one bundle.
    pub diversity: Option<f64>,
    /// Whether every result comes from the same bundle.
    pub same_bundle: bool,
}

/// Evaluates result folders (or bundles, whose ground truth is then evaluated); `gt` is a
/// bundle whose ground truth to compare with instead of each result's own.
pub fn evaluate_results(results: &[PathBuf], gt: Option<&Path>) -> Result<EvalOutcome> {
    let all = results
        .iter()
        .map(|r| evaluate_result(r, gt))
        .collect::<Result<Vec<_>>>()?;
    Ok(outcome(all))
}

/// Evaluates motion written by other systems (`pose_files`, `.npz` or `.json`, see
/// [`bundle::load::ExternalMotion`]) on the scene of `bundle`, as [`evaluate_results`] does results;
/// `gt` as there.
pub fn evaluate_motions(
    bundle: &Path,
    pose_files: &[PathBuf],
    gt: Option<&Path>,
) -> Result<EvalOutcome> {
    let all = pose_files
        .iter()
        .map(|file| Ok(evaluate_scene(file, load_scene(bundle, Some(file), gt)?)))
        .collect::<Result<Vec<_>>>()?;
    Ok(outcome(all))
}

/// The outcome of evaluations, with the motion diversity when they share one bundle (the first
/// one's problem measures it).
fn outcome(evaluated: Vec<(Evaluated, optim::Problem)>) -> EvalOutcome {
    let mut problem = None;
    let mut all = Vec::with_capacity(evaluated.len());
    for (e, p) in evaluated {
        problem.get_or_insert(p);
        all.push(e);
    }
    let same_bundle = all.iter().all(|e| e.bundle == all[0].bundle);
    let diversity = match (&problem, same_bundle) {
        (Some(p), true) => {
            object_diversity(p, &all.iter().map(|e| e.poses.clone()).collect::<Vec<_>>())
        }
        _ => None,
    };
    EvalOutcome {
        results: all,
        diversity,
        same_bundle,
    }
}

/// The poses to compare with: those of the bundle `gt` when given (checked to fit), else the
/// bundle's own ground truth.
fn truth_for(bundle: &LoadedBundle, gt: Option<&Path>) -> Result<Option<Poses>> {
    let Some(g) = gt else {
        return Ok(bundle.ground_truth.clone());
    };
    let b = LoadedBundle::load(g, &LoadOptions::default())?;
    let Some(t) = b.ground_truth else {
        return Err(PipelineError::NothingToDo {
            path: g.to_path_buf(),
            message: "the bundle has no \"ground_truth\"".into(),
        });
    };
    let (objects, frames) = (bundle.objects.len(), bundle.manifest.frame_count);
    if t.len() != objects || t.first().map_or(0, Vec::len) != frames {
        return Err(PipelineError::Options(format!(
            "{}: its ground truth has {} objects × {} frames; the evaluated scene has {objects} × {frames}",
            g.display(),
            t.len(),
            t.first().map_or(0, Vec::len),
        )));
    }
    Ok(Some(t))
}

/// One evaluated result.
#[derive(Debug)]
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
    Ok(evaluate_scene(result, load_scene(result, None, gt)?))
}

/// The metrics of a loaded scene, labelled `label` (the result folder or pose file).
fn evaluate_scene(label: &Path, s: Scene) -> (Evaluated, optim::Problem) {
    let metrics = metrics_of(&s.bundle, &s.problem, &s.poses, s.truth.as_ref());
    (
        Evaluated {
            result: label.to_path_buf(),
            metrics,
            poses: s.poses,
            bundle: s.bundle.dir.join("scene.json"),
        },
        s.problem,
    )
}

/// What one evaluation reads: the scene (with any people's vertices another system replaced),
/// its problem, the evaluated poses and the poses to compare with.
pub(crate) struct Scene {
    /// The bundle, as evaluated.
    pub bundle: LoadedBundle,
    /// Its problem.
    pub problem: optim::Problem,
    /// The evaluated poses.
    pub poses: Poses,
    /// The ground truth, when there is one.
    pub truth: Option<Poses>,
}

/// The scene of a result folder, of a bundle's ground truth, or (with `poses_file`) of another
/// system's motion on the bundle `result`.
pub(crate) fn load_scene(
    result: &Path,
    poses_file: Option<&Path>,
    gt: Option<&Path>,
) -> Result<Scene> {
    if let Some(file) = poses_file {
        let mut bundle = LoadedBundle::load(result, &LoadOptions::default())?;
        let truth = truth_for(&bundle, gt)?;
        let motion = bundle.read_external_motion(file)?;
        for (h, v) in bundle.humans.iter_mut().zip(motion.people) {
            if let Some(v) = v {
                h.vertices = v;
            }
        }
        let problem = optim::from_bundle::problem(&bundle, IndexSettings::exact())?;
        return Ok(Scene {
            bundle,
            problem,
            poses: motion.poses,
            truth,
        });
    }
    // A bundle instead of a result: evaluate its ground truth (what a perfect fit scores).
    let is_bundle = result.join("scene.json").is_file() && !result.join("result.json").is_file()
        || result.file_name().is_some_and(|n| n == "scene.json");
    if is_bundle {
        let bundle = LoadedBundle::load(result, &LoadOptions::default())?;
        let Some(poses) = bundle.ground_truth.clone() else {
            return Err(PipelineError::NothingToDo {
                path: result.to_path_buf(),
                message: "a bundle without \"ground_truth\" has nothing to evaluate; give a result folder".into(),
            });
        };
        let problem = optim::from_bundle::problem(&bundle, IndexSettings::exact())?;
        return Ok(Scene {
            bundle,
            problem,
            truth: Some(poses.clone()),
            poses,
        });
    }
    let bundle::OpenedResult {
        manifest: _,
        bundle,
        poses,
    } = bundle::open_result(result, &LoadOptions::default())?;
    let problem = optim::from_bundle::problem(&bundle, IndexSettings::exact())?;
    let truth = truth_for(&bundle, gt)?;
    Ok(Scene {
        bundle,
        problem,
        poses,
        truth,
    })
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
            face_part: o.face_part.as_deref(),
            up: o.up,
            symmetry: declared_symmetry(spec),
        })
        .collect();
    evaluate(problem, &geometry, poses, truth, bundle.manifest.fps)
}

/// The symmetry group a manifest object declares, in its mesh's canonical axes (the world's
/// declared axes do not touch them); `None`: detect it.
pub fn declared_symmetry(
    spec: &bundle::manifest::ObjectSpec,
) -> Option<eval::symmetry::SymmetryGroup> {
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
