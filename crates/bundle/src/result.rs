//! The result folder hoipage writes (docs/bundle.md §8): `result.json`, `poses.npy` and one
//! pose file per restart, all in the bundle's declared axes.

use crate::error::BundleError;
use crate::load::LoadedBundle;
use crate::manifest::RESULT_VERSION;
use crate::write::AtomicDir;
use geom::Poses;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `result.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultManifest {
    /// Format version.
    pub hoipage_result: u32,
    /// The hoipage version that wrote it.
    pub hoipage_version: String,
    /// The bundle manifest, relative to this file.
    pub bundle: String,
    /// Frames.
    pub frame_count: usize,
    /// Frame rate.
    pub fps: f64,
    /// The bundle's axes, as declared.
    pub axes: serde_json::Value,
    /// Object names, the order of `poses.npy`'s first axis.
    pub objects: Vec<String>,
    /// The chosen poses.
    pub poses: String,
    /// Index of the chosen restart.
    pub chosen_restart: usize,
    /// Every restart.
    pub restarts: Vec<RestartEntry>,
    /// Loss per step of every restart.
    pub loss_history: LossHistoryEntry,
    /// Every setting used.
    pub settings: serde_json::Value,
    /// Wall-clock seconds.
    pub timings: BTreeMap<String, f64>,
    /// True when stopped early.
    pub interrupted: bool,
    /// The interaction components (objects coupled by object–object edges) and the restart
    /// each took: `poses.npy` combines them (absent in results written before 0.1 components).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub components: Vec<ComponentEntry>,
    /// Each object's unweighted final terms, on its own (edges to other objects left out).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub object_terms: BTreeMap<String, BTreeMap<String, f64>>,
    /// Per object, the scale about the camera centre at which each frame's observed 3D points
    /// were fitted (1: as observed; docs/objective.md, "Observation scale"); absent when the
    /// scales were not fitted.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub observation_scales: BTreeMap<String, Vec<f64>>,
    /// Per object, the offset (metres, the bundle's axes) added after the scale to each frame's
    /// observed 3D points as fitted (0: as observed; docs/objective.md,
    /// "Observation offset"); absent when the offsets were not fitted.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub observation_offsets: BTreeMap<String, Vec<[f64; 3]>>,
}

/// One interaction component in `result.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentEntry {
    /// Its objects.
    pub objects: Vec<String>,
    /// The restart whose poses it takes.
    pub restart: usize,
    /// Every restart's final loss on this component alone.
    pub restart_losses: Vec<f64>,
    /// The chosen restart's unweighted terms on this component alone.
    pub final_terms: BTreeMap<String, f64>,
}

/// One restart in `result.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartEntry {
    /// Index.
    pub index: usize,
    /// Initial yaw per object, degrees (when the restart started from yaws).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub yaw_deg: BTreeMap<String, f64>,
    /// Where it started: `search path K` (the global pose search's K-th path) or `yaws`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    /// Pose file of this restart.
    pub poses: String,
    /// Weighted total after the last step, with the last step's weights.
    pub final_loss: f64,
    /// Unweighted terms after the last step.
    pub final_terms: BTreeMap<String, f64>,
    /// Steps taken.
    pub steps: usize,
    /// Stopped after the screening's steps (successive halving, docs/search.md): never chosen.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub screened_out: bool,
}

/// `loss_history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossHistoryEntry {
    /// Recorded every this many steps.
    pub every: usize,
    /// Per restart.
    pub restarts: Vec<RestartHistory>,
}

/// One restart's history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartHistory {
    /// Weighted totals.
    pub total: Vec<f64>,
    /// Unweighted terms.
    pub terms: BTreeMap<String, Vec<f64>>,
}

/// One restart as the result records it: its final poses, final loss and terms, and the loss
/// history (the solver's `RestartResult`, seen by the file format).
#[derive(Debug, Clone, Copy)]
pub struct RestartRecord<'a> {
    /// Restart index.
    pub index: usize,
    /// Final poses (internal frame).
    pub poses: &'a Poses,
    /// The weighted total at the final poses.
    pub final_loss: f64,
    /// Each term's unweighted value at the final poses, in objective order.
    pub final_terms: &'a [(&'static str, f64, f64)],
    /// The weighted total per step.
    pub history_total: &'a [f64],
    /// Each term's unweighted value per step.
    pub history_terms: &'a [(&'static str, Vec<f64>)],
    /// Steps taken.
    pub steps: usize,
    /// Stopped by the screening.
    pub screened_out: bool,
}

/// Everything `write_result` needs besides the bundle and restarts.
#[derive(Debug, Clone)]
pub struct ResultInfo {
    /// The chosen restart.
    pub chosen: usize,
    /// Initial yaws per restart and object, when known.
    pub yaws: Option<Vec<Vec<f64>>>,
    /// Settings to record.
    pub settings: serde_json::Value,
    /// Timings to record.
    pub timings: BTreeMap<String, f64>,
    /// Whether the run was interrupted.
    pub interrupted: bool,
    /// Where each restart started (by restart index), when known.
    pub starts: Vec<String>,
    /// The poses written as the result when they combine several restarts (per component);
    /// `None` writes the chosen restart's.
    pub combined: Option<Poses>,
    /// The components and their choices.
    pub components: Vec<ComponentEntry>,
    /// Each object's final terms on its own.
    pub object_terms: BTreeMap<String, BTreeMap<String, f64>>,
    /// The written poses' observation scales, log, per object and frame: `None` for an object
    /// whose scales were not fitted (empty when none were).
    pub observation_scales: Vec<Option<Vec<f64>>>,
    /// The written poses' observation offsets (internal frame), per object and frame: `None` for
    /// an object whose offsets were not fitted (empty when none were).
    pub observation_offsets: Vec<Option<Vec<glam::DVec3>>>,
}

/// Poses (internal frame) as the (O, T, 4, 4) row-major array of the bundle's declared axes,
/// the layout of `poses.npy` and of every pose file hoipage writes.
pub fn pose_array(bundle: &LoadedBundle, poses: &Poses) -> (Vec<usize>, Vec<f64>) {
    let t = bundle.manifest.frame_count;
    let mut out = Vec::with_capacity(poses.len() * t * 16);
    for object in poses {
        for p in object {
            out.extend_from_slice(&geom::rigid::join_rows(
                bundle.axes.rotation_out(p.rotation),
                bundle.axes.point_out(p.translation),
            ));
        }
    }
    (vec![poses.len(), t, 4, 4], out)
}

/// Per-object, per-frame values keyed by the objects' names, each value through `out`; objects
/// without values (`None`) are left out.
fn by_object_name<T, U>(
    bundle: &LoadedBundle,
    values: &[Option<Vec<T>>],
    out: impl Fn(&T) -> U,
) -> BTreeMap<String, Vec<U>> {
    values
        .iter()
        .zip(&bundle.objects)
        .filter_map(|(v, o)| Some((o.name.clone(), v.as_ref()?.iter().map(&out).collect())))
        .collect()
}

/// Writes a result folder into `dir` (opened with [`crate::OutputKind::Result`] before the
/// optimisation, so that a forbidden or unwritable location fails before the work) and moves
/// it into place.
pub fn write_result(
    dir: AtomicDir,
    bundle: &LoadedBundle,
    restarts: &[RestartRecord],
    info: &ResultInfo,
) -> Result<PathBuf, BundleError> {
    let out = dir.target().to_path_buf();
    let chosen = &restarts[restarts
        .iter()
        .position(|r| r.index == info.chosen)
        .unwrap_or(0)];
    let (shape, data) = pose_array(bundle, info.combined.as_ref().unwrap_or(chosen.poses));
    dir.write_npy("poses.npy", &shape, &data)?;
    let names: Vec<String> = bundle.objects.iter().map(|o| o.name.clone()).collect();
    let mut entries = Vec::new();
    let mut histories = Vec::new();
    for r in restarts {
        let rel = format!("restarts/poses_{}.npy", r.index);
        let (shape, data) = pose_array(bundle, r.poses);
        dir.write_npy(&rel, &shape, &data)?;
        let yaw_deg = info
            .yaws
            .as_ref()
            .and_then(|y| y.get(r.index))
            .map(|y| names.iter().cloned().zip(y.iter().copied()).collect())
            .unwrap_or_default();
        entries.push(RestartEntry {
            index: r.index,
            yaw_deg,
            start: info.starts.get(r.index).cloned(),
            poses: rel,
            final_loss: r.final_loss,
            final_terms: r
                .final_terms
                .iter()
                .map(|(n, v, _)| (n.to_string(), *v))
                .collect(),
            steps: r.steps,
            screened_out: r.screened_out,
        });
        histories.push(RestartHistory {
            total: r.history_total.to_vec(),
            terms: r
                .history_terms
                .iter()
                .map(|(n, v)| (n.to_string(), v.clone()))
                .collect(),
        });
    }
    let abs_out = std::path::absolute(&out).unwrap_or_else(|_| out.clone());
    let abs_bundle = std::path::absolute(bundle.dir.join("scene.json"))
        .unwrap_or_else(|_| bundle.dir.join("scene.json"));
    let manifest = ResultManifest {
        hoipage_result: RESULT_VERSION,
        hoipage_version: env!("CARGO_PKG_VERSION").to_string(),
        bundle: relative(&abs_bundle, &abs_out),
        frame_count: bundle.manifest.frame_count,
        fps: bundle.manifest.fps,
        axes: serde_json::to_value(&bundle.manifest.axes).expect("serialisable"),
        objects: names,
        poses: "poses.npy".into(),
        chosen_restart: info.chosen,
        restarts: entries,
        loss_history: LossHistoryEntry {
            every: 1,
            restarts: histories,
        },
        settings: info.settings.clone(),
        timings: info.timings.clone(),
        interrupted: info.interrupted,
        components: info.components.clone(),
        object_terms: info.object_terms.clone(),
        observation_scales: by_object_name(bundle, &info.observation_scales, |x| x.exp()),
        observation_offsets: by_object_name(bundle, &info.observation_offsets, |v| {
            bundle.axes.point_out(*v).to_array()
        }),
    };
    dir.write_json("result.json", &manifest)?;
    dir.commit()
}

/// A path to `target` written relative to the folder `from`, with `/`.
fn relative(target: &Path, from: &Path) -> String {
    let t: Vec<_> = target.components().collect();
    let f: Vec<_> = from.components().collect();
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = std::iter::repeat_n("..".to_string(), f.len() - common).collect();
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().to_string()),
    );
    parts.join("/")
}

/// `result.json` of a result given as its folder or as the file itself.
fn result_json(result: &Path) -> PathBuf {
    if result.is_dir() {
        result.join("result.json")
    } else {
        result.to_path_buf()
    }
}

/// Reads `result.json` and its chosen poses (internal frame, through the bundle's axes).
pub fn read_result(dir: &Path) -> Result<(ResultManifest, PathBuf), BundleError> {
    let path = result_json(dir);
    let text = geom::file::read_to_string(&path).map_err(|e| BundleError {
        file: path.clone(),
        key: None,
        message: format!("cannot read: {e}"),
    })?;
    let m: ResultManifest = serde_json::from_str(&text).map_err(|e| BundleError {
        file: path.clone(),
        key: None,
        message: format!("invalid result: {e}"),
    })?;
    if m.hoipage_result != RESULT_VERSION {
        return Err(BundleError {
            file: path,
            key: Some("hoipage_result".into()),
            message: format!("version {} is not one this build reads", m.hoipage_result),
        });
    }
    let bundle = path.parent().unwrap_or(Path::new(".")).join(&m.bundle);
    Ok((m, bundle))
}

/// The chosen poses of the result at `result` (its folder or `result.json`), after checking
/// that the result belongs to `bundle`: the same objects in the same order and the same frame
/// count (a result moved next to another bundle would otherwise be read against it).
pub fn read_result_poses(
    result: &Path,
    m: &ResultManifest,
    bundle: &LoadedBundle,
) -> Result<Poses, BundleError> {
    let json = result_json(result);
    let dir = json.parent().unwrap_or(Path::new(".")).to_path_buf();
    let names: Vec<&str> = bundle.objects.iter().map(|o| o.name.as_str()).collect();
    if m.objects != names {
        return Err(BundleError {
            file: json,
            key: Some("objects".into()),
            message: format!(
                "lists {:?}, but its bundle {} has {:?}; the result belongs to another bundle",
                m.objects,
                bundle.dir.display(),
                names
            ),
        });
    }
    if m.frame_count != bundle.manifest.frame_count {
        return Err(BundleError {
            file: json,
            key: Some("frame_count".into()),
            message: format!(
                "is {}, but its bundle {} has {} frames; the result belongs to another bundle",
                m.frame_count,
                bundle.dir.display(),
                bundle.manifest.frame_count
            ),
        });
    }
    crate::load::read_poses(
        crate::BundleFiles::on_disk(&dir),
        &m.poses,
        bundle.objects.len(),
        bundle.manifest.frame_count,
        &bundle.axes,
    )
}

#[cfg(test)]
mod tests {
    use super::relative;
    use std::path::Path;

    #[test]
    fn relative_paths() {
        assert_eq!(
            relative(Path::new("/a/b/scene.json"), Path::new("/a/b/result")),
            "../scene.json"
        );
        assert_eq!(
            relative(Path::new("/a/b/scene.json"), Path::new("/a/c/d")),
            "../../b/scene.json"
        );
    }
}

/// A result folder, opened: its `result.json`, its bundle (loaded) and its chosen poses.
#[derive(Debug, Clone)]
pub struct OpenedResult {
    /// `result.json`.
    pub manifest: ResultManifest,
    /// The bundle it was fitted to.
    pub bundle: LoadedBundle,
    /// The chosen (or combined) poses, internal frame.
    pub poses: Poses,
}

/// Opens the result at `result` (its folder or `result.json`): reads `result.json`, loads the
/// bundle it names with `options`, and reads its poses after checking that they belong to that
/// bundle. The one way eval, export and the viewer open results.
pub fn open_result(
    result: &Path,
    options: &crate::LoadOptions,
) -> Result<OpenedResult, BundleError> {
    let (manifest, bundle_path) = read_result(result)?;
    let bundle = LoadedBundle::load(&bundle_path, options)?;
    let poses = read_result_poses(result, &manifest, &bundle)?;
    Ok(OpenedResult {
        manifest,
        bundle,
        poses,
    })
}
