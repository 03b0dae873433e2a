//! Point-map alignment: per-frame similarities that carry the video's point maps onto the fixed
//! people (docs/align.md), fitted, graded against a true alignment, and written into the bundle.

use crate::error::{PipelineError, Result};
use crate::fs::{record_written, write_manifest};
use crate::progress::{Progress, Task};
use align::{AlignFrame, AlignProblem, AlignSettings, PersonFrame, Similarity};
use bundle::write::write_in_place;
use bundle::{LoadOptions, LoadedBundle};
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// What to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignOptions {
    /// The solver's settings.
    pub settings: AlignSettings,
    /// Mask pixels per person and frame in the 2D term (even subsampling); 0 uses all.
    pub pixels: usize,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions {
            settings: AlignSettings::default(),
            pixels: 2000,
        }
    }
}

/// What [`align_bundle`] did.
#[derive(Debug)]
pub struct AlignOutcome {
    /// The fit: transforms (internal frame), per-frame reports, loss history.
    pub fit: align::Alignment,
    /// The transforms in the bundle's declared axes, as written to `alignment.npy`.
    pub declared: Vec<Similarity>,
    /// Errors against the bundle's true alignment, when it has one.
    pub against_truth: Option<serde_json::Value>,
    /// `align_report.json`'s content.
    pub report: serde_json::Value,
    /// The manifest's earlier alignment file, when it named another one.
    pub replaced: Option<String>,
    /// The updated manifest.
    pub manifest_path: PathBuf,
}

/// Checks options that come from users.
pub fn check_align_options(options: &AlignOptions) -> Result<()> {
    let s = &options.settings;
    if !(s.smoothness.is_finite() && s.smoothness >= 0.0) {
        return Err(PipelineError::Options(format!(
            "--smoothness {}: expected a number ≥ 0",
            s.smoothness
        )));
    }
    if s.steps == 0 || !(s.learning_rate.is_finite() && s.learning_rate > 0.0) {
        return Err(PipelineError::Options(
            "--steps must be at least 1 and --learning-rate positive".into(),
        ));
    }
    Ok(())
}

/// Fits the alignment of a loaded bundle's point maps to its people (in memory), reporting
/// one unit per step; `None` when `cancel` stopped it.
pub fn fit_alignment(
    problem: &AlignProblem,
    settings: &AlignSettings,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Option<align::Alignment> {
    progress.begin(&Task {
        label: "aligning",
        bars: 1,
        length: settings.steps as u64,
        unit: "steps",
    });
    let step = std::sync::atomic::AtomicU64::new(0);
    let fit = align::align(problem, settings, &|_, loss| {
        let n = step.fetch_add(1, Ordering::Relaxed) + 1;
        progress.advance(0, n, Some(&format!("{loss:.3e}")));
        !cancel.load(Ordering::Relaxed)
    });
    progress.end();
    (!fit.interrupted).then_some(fit)
}

/// Fits the alignment of the bundle at `bundle_path` and writes `alignment.npy`,
/// `align_report.json` and the updated manifest into it.
pub fn align_bundle(
    bundle_path: &Path,
    options: &AlignOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<AlignOutcome> {
    check_align_options(options)?;
    let (dir, manifest_path) = bundle::manifest_location(bundle_path);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    if manifest.observations.humans.is_empty() {
        return Err(PipelineError::NothingToDo {
            path: manifest_path,
            message: "observations.humans is empty; alignment needs the people's lifted points and masks (run `hoipage lift` on raw observations first)".into(),
        });
    }
    let loaded = LoadedBundle::from_manifest(
        dir.clone(),
        manifest_path.clone(),
        manifest.clone(),
        &LoadOptions {
            sdf_nodes: 2,
            ..Default::default()
        },
        &bundle::InMemoryFiles::new(),
    )?;
    let t = manifest.frame_count;
    let problem = align_problem(&loaded, options.pixels, &bundle::InMemoryFiles::new())?;
    let fit = fit_alignment(&problem, &options.settings, progress, cancel)
        .ok_or(PipelineError::Interrupted("while aligning"))?;
    let declared = in_bundle_axes(&fit.transforms, &loaded.axes);
    let rows: Vec<f64> = declared
        .iter()
        .flat_map(|x| geom::rigid::join_rows(x.rotation * x.scale, x.translation))
        .collect();
    let against_truth = match manifest
        .ground_truth
        .as_ref()
        .and_then(|g| g.alignment.clone())
    {
        Some(rel) => Some(grade(
            &declared,
            &bundle::read_similarities(bundle::BundleFiles::on_disk(&dir), &rel, t)?,
            &problem,
        )),
        None => None,
    };
    let report = serde_json::json!({
        "settings": options.settings,
        "pixels_per_person": options.pixels,
        "frames": fit.frames,
        "loss_history": fit.loss_history,
        "against_ground_truth": against_truth,
    });
    let report_text = serde_json::to_string_pretty(&report)
        .map_err(|e| PipelineError::Failed(format!("the report cannot be serialised: {e}")))?
        + "\n";
    write_in_place(
        &dir.join("alignment.npy"),
        &bundle::npy::encode_npy(&[t, 4, 4], &rows),
    )?;
    write_in_place(&dir.join("align_report.json"), report_text.as_bytes())?;
    let replaced = manifest
        .alignment
        .replace("alignment.npy".to_string())
        .filter(|o| o != "alignment.npy");
    write_manifest(&manifest_path, &manifest)?;
    record_written(&dir, &["alignment.npy", "align_report.json"], progress);
    Ok(AlignOutcome {
        fit,
        declared,
        against_truth,
        report,
        replaced,
        manifest_path,
    })
}

/// Transforms of the internal (OpenCV) frame in the bundle's axes: `M_b = A·M·Aᵀ`, with `A` the
/// internal → declared change of axes.
pub fn in_bundle_axes(transforms: &[Similarity], axes: &bundle::axes::Axes) -> Vec<Similarity> {
    let a = DMat3::from_cols(
        axes.point_out(DVec3::X),
        axes.point_out(DVec3::Y),
        axes.point_out(DVec3::Z),
    );
    transforms
        .iter()
        .map(|x| Similarity {
            scale: x.scale,
            rotation: a * x.rotation * a.transpose(),
            translation: a * x.translation,
        })
        .collect()
}

/// The alignment problem of a loaded bundle: its people's lifted observations (from the disk, or
/// from `in_memory`) and meshes.
pub fn align_problem(
    loaded: &LoadedBundle,
    pixels: usize,
    in_memory: &bundle::InMemoryFiles,
) -> Result<AlignProblem> {
    let m = &loaded.manifest;
    let t = m.frame_count;
    let mut observed = Vec::new();
    for h in &loaded.humans {
        observed.push(match m.observations.humans.get(&h.name) {
            Some(spec) => Some(bundle::read_lifted_human(
                bundle::BundleFiles {
                    dir: &loaded.dir,
                    in_memory,
                },
                spec,
                t,
                &loaded.axes,
            )?),
            None => None,
        });
    }
    let frames = (0..t)
        .map(|f| AlignFrame {
            camera: loaded.cameras[f],
            people: loaded
                .humans
                .iter()
                .zip(&observed)
                .map(|(h, obs)| {
                    let (points, px) = obs.as_ref().map_or((Vec::new(), Vec::new()), |o| {
                        (o[f].points.clone(), o[f].pixels.clone())
                    });
                    let keep = lift::filter::even_subset(px.len(), pixels);
                    PersonFrame {
                        points,
                        pixels: keep.into_iter().map(|i| px[i]).collect(),
                        vertices: h.vertices[f * h.vertex_count..(f + 1) * h.vertex_count].to_vec(),
                    }
                })
                .collect(),
        })
        .collect();
    Ok(AlignProblem { frames })
}

/// Errors against a true alignment: scale, rotation, and how far the people's observed points
/// land from where the true transform puts them.
pub fn grade(
    found: &[Similarity],
    truth: &[Similarity],
    problem: &AlignProblem,
) -> serde_json::Value {
    let mut scale = Vec::new();
    let mut rot = Vec::new();
    let mut point = Vec::new();
    for (f, (x, g)) in found.iter().zip(truth).enumerate() {
        scale.push(100.0 * (x.scale / g.scale - 1.0).abs());
        rot.push(geom::rigid::angle_between(x.rotation, g.rotation).to_degrees());
        let pts: Vec<DVec3> = problem.frames[f]
            .people
            .iter()
            .flat_map(|p| p.points.iter().copied())
            .collect();
        if !pts.is_empty() {
            let e: f64 = pts
                .iter()
                .map(|p| (x.apply(*p) - g.apply(*p)).length())
                .sum::<f64>()
                / pts.len() as f64;
            point.push(100.0 * e);
        }
    }
    let stats = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (
            if v.is_empty() { 0.0 } else { v[v.len() / 2] },
            v.last().copied().unwrap_or(0.0),
        )
    };
    let (s_med, s_max) = stats(scale);
    let (r_med, r_max) = stats(rot);
    let (p_med, p_max) = stats(point);
    serde_json::json!({
        "scale_error_pct_median": s_med, "scale_error_pct_max": s_max,
        "rotation_error_deg_median": r_med, "rotation_error_deg_max": r_max,
        "point_error_cm_median": p_med, "point_error_cm_max": p_max,
    })
}
