//! Fitting every object's pose in every frame to a bundle (HOI-PAGE §3.4): load, lift and align
//! in memory when asked, search global pose hypotheses, run the restarts, choose per
//! interaction component, and write the result folder.

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::{Progress, Task};
use bundle::{LoadOptions, LoadedBundle, ResultInfo, write_result};
use optim::objective::Ablation;
use optim::settings::{ContactSide, DistanceBackend};
use optim::{
    AdamSettings, IndexSettings, Objective, ObjectiveSettings, RestartResult, SolverSettings,
    best_restart, optimize_starts,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Where the restarts start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// The global pose search's paths (docs/search.md).
    Search,
    /// The yaws: the bundle's `init`, else [`OptimizeOptions::yaw`] (the reference's four).
    Yaws,
    /// The search's paths, then the yaws.
    Both,
}

/// Everything `hoipage optimize` can be asked, with its defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeOptions {
    /// The result folder [default: the bundle's `result`].
    pub output: Option<PathBuf>,
    /// Replace an earlier result folder at the output.
    pub force: bool,
    /// Adam steps per restart.
    pub steps: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Where restarts start [default: search; yaws when `yaw` is given or with `reference`].
    pub init: Option<Start>,
    /// Paths the global search returns per object, one restart each.
    pub paths: usize,
    /// Rotations the global search scores per frame.
    pub search_rotations: usize,
    /// Initial yaws in degrees when the bundle has no `init` [default: 0, 90, 180, 270].
    pub yaw: Option<Vec<f64>>,
    /// Seed of anything sampled.
    pub seed: u64,
    /// Reproduce the reference code in every switch (docs/objective.md).
    pub reference: bool,
    /// Exact nearest-neighbour distances instead of distance grids.
    pub exact: bool,
    /// Which body side a contact edge uses [default: the objective's].
    pub contact_side: Option<ContactSide>,
    /// Every hand and foot contact uses the mean of this fraction of the part's closest
    /// vertices [default: chosen per edge from the part's shape].
    pub contact_fraction: Option<f64>,
    /// One of the paper's ablations.
    pub ablation: Option<Ablation>,
    /// Terms left out by name.
    pub without: Vec<String>,
    /// Fit the point-map alignment to the observed people first, in memory.
    pub align: bool,
    /// How raw-only bundles are lifted in memory.
    pub lift: lift::LiftSettings,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            output: None,
            force: false,
            steps: 600,
            learning_rate: 1e-2,
            init: None,
            paths: 2,
            search_rotations: 2048,
            yaw: None,
            seed: 0,
            reference: false,
            exact: false,
            contact_side: None,
            contact_fraction: None,
            ablation: None,
            without: Vec::new(),
            align: false,
            lift: lift::LiftSettings::default(),
        }
    }
}

impl OptimizeOptions {
    /// Where the restarts start once defaults are applied.
    pub fn start(&self) -> Start {
        match (self.init, self.reference, &self.yaw) {
            (Some(i), _, _) => i,
            (None, true, _) | (None, _, Some(_)) => Start::Yaws,
            (None, false, None) => Start::Search,
        }
    }
}

/// What [`optimize`] did.
#[derive(Debug)]
pub struct OptimizeOutcome {
    /// The result folder, in place.
    pub written: PathBuf,
    /// Every restart, in order.
    pub restarts: Vec<RestartResult>,
    /// The restart with the lowest pooled loss.
    pub chosen: usize,
    /// Each interaction component's objects (by name) and the restart it took.
    pub components: Vec<(Vec<String>, usize)>,
    /// Whether components took different restarts (the written poses combine them).
    pub combines: bool,
    /// Whether the cancel flag stopped the restarts (the best so far was written).
    pub interrupted: bool,
    /// Seconds: `load_s`, `search_s`, `optimize_s`, `total_s`.
    pub timings: BTreeMap<String, f64>,
}

impl OptimizeOutcome {
    /// The chosen restart.
    pub fn best(&self) -> &RestartResult {
        &self.restarts[self.chosen]
    }
}

/// The short name of an ablation (`pf`, `pc`, `oms`), as flags and result.json spell it.
pub fn ablation_name(a: Ablation) -> &'static str {
    match a {
        Ablation::NoPartFitting => "pf",
        Ablation::NoPartContact => "pc",
        Ablation::NoMotionStates => "oms",
    }
}

/// Fits the bundle at `bundle_path` (its folder or `scene.json`) and writes the result folder.
///
/// The output is claimed before any work; `cancel` stops every restart at its next step and the
/// best so far is written (during loading, lifting, aligning and the search it aborts with
/// [`PipelineError::Interrupted`] and nothing is written).
pub fn optimize(
    bundle_path: &Path,
    opts: &OptimizeOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<OptimizeOutcome> {
    let start = Instant::now();
    let options = LoadOptions {
        seed: opts.seed,
        ..Default::default()
    };
    let (dir, manifest_path) = bundle::manifest_location(bundle_path);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    // The output is checked and claimed before any work: a forbidden or unwritable location
    // fails now, not after the optimisation.
    let out = opts.output.clone().unwrap_or_else(|| dir.join("result"));
    let out = open_output(
        &out,
        bundle::OutputKind::Result,
        opts.force,
        &[dir.clone(), manifest_path.clone()],
        progress,
    )?;
    let mut in_memory = bundle::InMemoryFiles::new();
    let lifted_in_memory =
        manifest.observations.has_raw() && manifest.observations.objects.is_empty();
    if lifted_in_memory {
        // Raw observations only: lift them here, as `hoipage lift` would, without writing.
        progress.note(
            "the bundle has raw observations only; lifting them in memory (`hoipage lift` writes them)",
        );
        let lifted =
            crate::lift::lift_in_memory(&dir, &manifest_path, &manifest, &opts.lift, progress)?;
        lifted.apply_to(&mut manifest);
        in_memory = lifted.in_memory();
    }
    if manifest.alignment.is_none() && !manifest.observations.humans.is_empty() && !opts.align {
        progress.note(
            "note: the bundle has observed people but no alignment; --align (or `hoipage align`) fits one",
        );
    }
    let mut bundle =
        LoadedBundle::from_manifest(dir.clone(), manifest_path, manifest, &options, &in_memory)?;
    if opts.align {
        // Point-map alignment in memory, with `hoipage align`'s defaults.
        let defaults = crate::align::AlignOptions::default();
        let problem = crate::align::align_problem(&bundle, &dir, defaults.pixels, &in_memory)?;
        progress
            .note("aligning the point maps to the people in memory (`hoipage align` writes them)");
        let fit = crate::align::fit_alignment(&problem, &defaults.settings, progress, cancel)
            .ok_or(PipelineError::Interrupted("while aligning"))?;
        let declared = crate::align::in_bundle_axes(&fit.transforms, &bundle.axes);
        bundle.set_alignment(declared);
    }
    let mut settings = if opts.reference {
        ObjectiveSettings::reference()
    } else {
        ObjectiveSettings::default()
    };
    let mut index = if opts.reference {
        IndexSettings::exact()
    } else {
        IndexSettings::default()
    };
    if opts.exact {
        settings.distance = DistanceBackend::Exact;
        index.distance_grid_nodes = 0;
    }
    if let Some(side) = opts.contact_side {
        settings.contact_side = side;
    }
    if let Some(f) = opts.contact_fraction {
        settings.contact_fraction = f;
        settings.grip_ratio = 0.0;
    }
    settings
        .validate()
        .map_err(|e| PipelineError::Options(format!("objective: {e}")))?;
    let problem = optim::from_bundle::problem(&bundle, index)?;
    let load_s = start.elapsed().as_secs_f64();
    let mut objective = Objective::standard(settings);
    if let Some(a) = opts.ablation {
        objective = objective.ablate(a);
    }
    for name in &opts.without {
        if !objective.remove(name) {
            let known: Vec<&str> = Objective::standard(settings)
                .terms
                .iter()
                .map(|(t, _)| t.name())
                .collect();
            return Err(PipelineError::Options(format!(
                "--without {name}: no such term; terms are {}",
                known.join(", ")
            )));
        }
    }
    if opts.steps == 0 {
        return Err(PipelineError::Options("--steps must be at least 1".into()));
    }
    let init = opts.start();
    let yaw_list = opts
        .yaw
        .clone()
        .unwrap_or_else(|| vec![0.0, 90.0, 180.0, 270.0]);
    if opts.paths == 0 || opts.search_rotations == 0 {
        return Err(PipelineError::Options(
            "--paths and --search-rotations must be at least 1".into(),
        ));
    }
    let inits = optim::from_bundle::initial_rotations(&bundle, &yaw_list)?;
    let base = if opts.reference {
        SolverSettings::reference()
    } else {
        SolverSettings::default()
    };
    let solver = SolverSettings {
        steps: opts.steps,
        adam: AdamSettings {
            learning_rate: opts.learning_rate,
            ..Default::default()
        },
        ..base
    };
    solver
        .validate()
        .map_err(|e| PipelineError::Options(format!("solver: {e}")))?;

    if cancel.load(Ordering::Relaxed) {
        return Err(PipelineError::Interrupted("while loading"));
    }
    let search_start = Instant::now();
    let mut starts: Vec<optim::Poses> = Vec::new();
    let mut start_labels: Vec<String> = Vec::new();
    if init != Start::Yaws {
        progress.note(&format!(
            "searching {} rotations per frame for every object (--init yaws skips this)",
            opts.search_rotations
        ));
        let search = optim::SearchSettings {
            rotations: opts.search_rotations,
            paths: opts.paths,
            ..Default::default()
        };
        let found = optim::search_poses(
            &problem,
            &objective.settings,
            &search,
            solver.tie_static_motion,
            cancel,
        )
        .ok_or(PipelineError::Interrupted("during the pose search"))?;
        for k in 0..found.starts() {
            starts.push(found.start(k));
            start_labels.push(format!("search path {k}"));
        }
    }
    let search_s = search_start.elapsed().as_secs_f64();
    let yaw_offset = starts.len();
    if init != Start::Search {
        for rotations in &inits.rotations {
            starts.push(optim::initial_poses(&problem, rotations));
            start_labels.push("yaws".into());
        }
    }
    progress.note(&format!(
        "optimizing {} restart(s) × {} steps ({} objects, {} people, {} frames)",
        starts.len(),
        opts.steps,
        problem.objects.len(),
        problem.humans.len(),
        problem.frame_count
    ));
    progress.begin(&Task {
        label: "restart",
        bars: starts.len(),
        length: opts.steps as u64,
        unit: "steps",
    });
    let opt_start = Instant::now();
    let results = optimize_starts(
        &problem,
        &objective,
        starts,
        &solver,
        cancel,
        &|k, step, total| {
            if step % 5 == 0 || step + 1 == opts.steps {
                progress.advance(k, step as u64 + 1, Some(&format!("{total:.6}")));
            }
        },
    );
    progress.end();
    let optimize_s = opt_start.elapsed().as_secs_f64();
    let interrupted = cancel.load(Ordering::Relaxed);
    let chosen = best_restart(&results)
        .ok_or_else(|| PipelineError::Failed("every restart diverged (non-finite loss)".into()))?;
    // Objects the objective does not couple choose their restart apart (docs/search.md).
    let (combined, components) = optim::choose_per_component(
        &problem, &objective, &results, opts.steps,
    )
    .ok_or_else(|| {
        PipelineError::Failed("every restart diverged on some object (non-finite loss)".into())
    })?;
    let name = |o: usize| bundle.objects[o].name.clone();
    let terms_map = |terms: &[(&'static str, f64)]| -> BTreeMap<String, f64> {
        terms.iter().map(|(n, v)| (n.to_string(), *v)).collect()
    };
    let component_entries: Vec<bundle::ComponentEntry> = components
        .iter()
        .map(|c| bundle::ComponentEntry {
            objects: c.objects.iter().map(|&o| name(o)).collect(),
            restart: c.restart,
            restart_losses: c.restart_losses.clone(),
            final_terms: terms_map(&c.terms),
        })
        .collect();
    let object_terms: BTreeMap<String, BTreeMap<String, f64>> = (0..problem.objects.len())
        .map(|o| {
            let (_, terms) = optim::components::restricted_loss(
                &problem,
                &objective,
                &[o],
                &combined,
                opts.steps,
            );
            (name(o), terms_map(&terms))
        })
        .collect();
    let combines = components.iter().any(|c| c.restart != chosen);

    let restart_yaws: Option<Vec<Vec<f64>>> = match bundle
        .manifest
        .init
        .as_ref()
        .and_then(|i| i.yaw_deg.as_ref())
    {
        Some(bundle::manifest::YawSpec::PerObject(m)) => Some(
            (0..inits.rotations.len())
                .map(|k| bundle.objects.iter().map(|o| m[&o.name][k]).collect())
                .collect(),
        ),
        Some(bundle::manifest::YawSpec::All(l)) => {
            Some(l.iter().map(|&y| vec![y; bundle.objects.len()]).collect())
        }
        None if bundle.manifest.init.is_none() => Some(
            yaw_list
                .iter()
                .map(|&y| vec![y; bundle.objects.len()])
                .collect(),
        ),
        None => None,
    };
    let yaws = restart_yaws.filter(|_| init != Start::Search).map(|l| {
        let mut v = vec![Vec::new(); yaw_offset];
        v.extend(l);
        v
    });
    let mut timings = BTreeMap::new();
    timings.insert("load_s".to_string(), load_s);
    timings.insert("search_s".to_string(), search_s);
    timings.insert("optimize_s".to_string(), optimize_s);
    timings.insert("total_s".to_string(), start.elapsed().as_secs_f64());
    // Every setting the fit used, serialised from the typed settings (docs/bundle.md §9).
    let settings_json = serde_json::json!({
        "steps": opts.steps,
        "learning_rate": opts.learning_rate,
        "seed": opts.seed,
        "reference": opts.reference,
        "init": format!("{init:?}").to_lowercase(),
        "ablation": opts.ablation.map(ablation_name),
        "objective": objective.settings,
        "solver": solver,
        "index": index,
        "search": (init != Start::Yaws).then(|| optim::SearchSettings { rotations: opts.search_rotations, paths: opts.paths, ..Default::default() }),
        "terms": objective.terms.iter().map(|(t, w)| (t.name().to_string(), serde_json::json!({"start": w.start, "end": w.end}))).collect::<serde_json::Map<_, _>>(),
        "sdf": bundle.objects.iter().map(|o| (o.name.clone(), serde_json::Value::String(o.sdf_source.clone()))).collect::<serde_json::Map<_, _>>(),
        "lifted_in_memory": lifted_in_memory,
        "aligned_in_memory": opts.align,
    });
    let info = ResultInfo {
        chosen,
        yaws,
        settings: settings_json,
        timings: timings.clone(),
        interrupted,
        starts: start_labels,
        combined: combines.then(|| combined.clone()),
        components: component_entries,
        object_terms,
    };
    let records: Vec<bundle::RestartRecord> = results
        .iter()
        .map(|r| bundle::RestartRecord {
            index: r.index,
            poses: &r.poses,
            final_loss: r.final_evaluation.total,
            final_terms: &r.final_evaluation.terms,
            history_total: &r.history.total,
            history_terms: &r.history.terms,
            steps: r.steps_done,
        })
        .collect();
    let written = write_result(out, &bundle, &records, &info)?;
    Ok(OptimizeOutcome {
        written,
        chosen,
        components: components
            .iter()
            .map(|c| (c.objects.iter().map(|&o| name(o)).collect(), c.restart))
            .collect(),
        combines,
        interrupted,
        timings,
        restarts: results,
    })
}
