//! `hoipage align`: per-frame point-map alignment against the fixed people (docs/align.md).

use crate::fsutil::write_atomic;
use align::{AlignFrame, AlignProblem, AlignSettings, PersonFrame, Similarity};
use anyhow::{Result, bail};
use bundle::{LoadOptions, LoadedBundle};
use clap::Args;
use glam::{DMat3, DVec3};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Flags of `hoipage align`.
#[derive(Args, Debug)]
pub struct AlignArgs {
    /// The bundle folder or its scene.json (with lifted people: run `hoipage lift` first).
    pub bundle: PathBuf,
    /// Adam steps.
    #[arg(long, default_value_t = AlignSettings::default().steps)]
    pub steps: usize,
    /// Adam step size.
    #[arg(long, default_value_t = AlignSettings::default().learning_rate)]
    pub learning_rate: f64,
    /// Weight of the temporal smoothness term; 0 aligns every frame on its own (the reference).
    #[arg(long, default_value_t = AlignSettings::default().smoothness)]
    pub smoothness: f64,
    /// Start from the identity, as the reference, instead of the best scale of a sweep.
    #[arg(long)]
    pub no_scale_sweep: bool,
    /// Mask pixels per person and frame in the 2D term (even subsampling); 0 uses all.
    #[arg(long, default_value_t = 2000)]
    pub pixels: usize,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(args: AlignArgs) -> Result<u8> {
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::Relaxed));
    }
    if !(args.smoothness.is_finite() && args.smoothness >= 0.0) {
        bail!("--smoothness {}: expected a number ≥ 0", args.smoothness);
    }
    if args.steps == 0 || !(args.learning_rate.is_finite() && args.learning_rate > 0.0) {
        bail!("--steps must be at least 1 and --learning-rate positive");
    }
    let (dir, manifest_path) = bundle::manifest_location(&args.bundle);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    if manifest.observations.humans.is_empty() {
        bail!(
            "{}: observations.humans is empty; alignment needs the people's lifted points and masks (run `hoipage lift` on raw observations first)",
            manifest_path.display()
        );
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
    let settings = AlignSettings {
        steps: args.steps,
        learning_rate: args.learning_rate,
        smoothness: args.smoothness,
        scale_sweep: !args.no_scale_sweep,
        ..AlignSettings::default()
    };
    let problem = align_problem(&loaded, &dir, args.pixels, &bundle::InMemoryFiles::new())?;
    let bar = ProgressBar::with_draw_target(
        Some(args.steps as u64),
        if args.quiet || args.json {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    bar.set_style(
        ProgressStyle::with_template(
            "aligning [{bar:30}] {pos}/{len} steps  loss {msg}  {elapsed}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let result = align::align(&problem, &settings, &|_, loss| {
        bar.inc(1);
        bar.set_message(format!("{loss:.3e}"));
        !cancel.load(Ordering::Relaxed)
    });
    bar.finish_and_clear();
    if result.interrupted {
        bail!("interrupted; nothing written");
    }
    let declared = in_bundle_axes(&result.transforms, &loaded.axes);
    let mut rows = Vec::with_capacity(t * 16);
    for x in &declared {
        let m = x.rotation * x.scale;
        for r in 0..3 {
            rows.extend([m.row(r).x, m.row(r).y, m.row(r).z, x.translation[r]]);
        }
        rows.extend([0.0, 0.0, 0.0, 1.0]);
    }
    let truth = match manifest
        .ground_truth
        .as_ref()
        .and_then(|g| g.alignment.clone())
    {
        Some(rel) => Some(grade(
            &declared,
            &bundle::read_similarities(&dir, &rel, t)?,
            &problem,
        )),
        None => None,
    };
    let report = serde_json::json!({
        "settings": settings,
        "pixels_per_person": args.pixels,
        "frames": result.frames,
        "loss_history": result.loss_history,
        "against_ground_truth": truth,
    });
    let report_text = serde_json::to_string_pretty(&report)? + "\n";
    write_atomic(
        &dir.join("alignment.npy"),
        &bundle::npy::encode_npy(&[t, 4, 4], &rows),
    )?;
    write_atomic(&dir.join("align_report.json"), report_text.as_bytes())?;
    let replaced = manifest.alignment.replace("alignment.npy".to_string());
    write_atomic(
        &manifest_path,
        (serde_json::to_string_pretty(&manifest)? + "\n").as_bytes(),
    )?;
    crate::fsutil::record_written(&dir, &["alignment.npy", "align_report.json"]);
    if args.json {
        print!("{report_text}");
        return Ok(crate::exit::OK);
    }
    let med = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(f64::total_cmp);
        if v.is_empty() { 0.0 } else { v[v.len() / 2] }
    };
    let obs: Vec<&align::FrameReport> = result.frames.iter().filter(|f| f.observed).collect();
    println!(
        "aligned {} frames ({} observed): median RMS 3D {:.1} → {:.1} cm, 2D {:.1} → {:.1} px; scale {:.3}–{:.3}",
        t,
        obs.len(),
        100.0 * med(obs.iter().map(|f| f.rms_3d[0]).collect()),
        100.0 * med(obs.iter().map(|f| f.rms_3d[1]).collect()),
        med(obs.iter().map(|f| f.rms_2d[0]).collect()),
        med(obs.iter().map(|f| f.rms_2d[1]).collect()),
        result
            .transforms
            .iter()
            .map(|x| x.scale)
            .fold(f64::INFINITY, f64::min),
        result
            .transforms
            .iter()
            .map(|x| x.scale)
            .fold(0.0, f64::max),
    );
    if let Some(g) = &truth {
        println!(
            "against the true alignment: scale error median {:.2} %, rotation {:.2}°, point error at the people median {:.2} cm, max {:.2} cm",
            g["scale_error_pct_median"].as_f64().unwrap_or(0.0),
            g["rotation_error_deg_median"].as_f64().unwrap_or(0.0),
            g["point_error_cm_median"].as_f64().unwrap_or(0.0),
            g["point_error_cm_max"].as_f64().unwrap_or(0.0),
        );
    }
    if let Some(old) = replaced.filter(|o| o != "alignment.npy") {
        eprintln!("note: the manifest's alignment {old:?} was replaced");
    }
    eprintln!(
        "wrote alignment.npy, align_report.json and the updated {}",
        manifest_path.display()
    );
    Ok(crate::exit::OK)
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
    dir: &std::path::Path,
    pixels: usize,
    in_memory: &bundle::InMemoryFiles,
) -> Result<AlignProblem> {
    let m = &loaded.manifest;
    let t = m.frame_count;
    let mut observed = Vec::new();
    for h in &loaded.humans {
        observed.push(match m.observations.humans.get(&h.name) {
            Some(spec) => Some(bundle::read_lifted_human(
                dir,
                spec,
                t,
                &loaded.axes,
                in_memory,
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
fn grade(
    found: &[Similarity],
    truth: &[optim::Similarity],
    problem: &AlignProblem,
) -> serde_json::Value {
    let mut scale = Vec::new();
    let mut rot = Vec::new();
    let mut point = Vec::new();
    for (f, (x, g)) in found.iter().zip(truth).enumerate() {
        scale.push(100.0 * (x.scale / g.scale - 1.0).abs());
        rot.push(optim::so3::angle_between(x.rotation, g.rotation).to_degrees());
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
