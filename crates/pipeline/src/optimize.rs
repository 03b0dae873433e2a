//! Fitting every object's pose in every frame to a bundle (HOI-PAGE §3.4): load, lift and align
//! in memory when asked, search global pose hypotheses, run the restarts, choose per
//! interaction component, and write the result folder.

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::{Progress, Task};
use bundle::{LoadOptions, LoadedBundle, ResultInfo, write_result};
use optim::objective::Ablation;
use optim::settings::{ContactSide, DistanceBackend, SmoothFrame};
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
    /// The bundle's ground truth as the one start: a diagnostic of the objective itself (how
    /// far it moves a right answer, and whether it scores the truth better than a fit).
    Truth,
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
    /// Restarts kept per interaction component after the screening's first stretch of steps, at
    /// most: the best, and others within the screening's margin and outside its basin
    /// (successive halving; 0 runs every restart to the end).
    pub keep: usize,
    /// Steps every restart takes before the screening [default: a twelfth of `steps`].
    pub screen_steps: Option<usize>,
    /// Share of the steps fitted on coarse point and pixel budgets (coarse-to-fine; 0: every
    /// step on the full budgets) [default: the solver's, 2/3].
    pub coarse: Option<f64>,
    /// Share of the steps before the observation corrections are fitted [default: the
    /// solver's, 1/2].
    pub corrections_from: Option<f64>,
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
    /// Body contacts within this distance (metres) cost nothing [default: the objective's].
    pub contact_tolerance: Option<f64>,
    /// A contact edge's body part may be this deep (metres) inside its object before it pushes
    /// the object out [default: the objective's].
    pub contact_penetration: Option<f64>,
    /// Mask pixels within this distance (pixels) of the projected object cost nothing [default:
    /// the objective's].
    pub mask_tolerance: Option<f64>,
    /// Largest cell of the distance grids, metres [default: none, 96 nodes along the object's
    /// longest axis].
    pub grid_cell: Option<f64>,
    /// Only the mask-to-model side of the object's 2D term (the reference's).
    pub one_sided_masks: bool,
    /// The object-level 3D term measures observed points to the nearest model point too (the
    /// reference's), not along their lines of sight.
    pub nearest_points: bool,
    /// Weight of the observation scales' prior; 0 fits the points at their observed scale
    /// [default: the objective's, 100].
    pub scale_prior: Option<f64>,
    /// Weight of the observation offsets' prior; 0 fits the points without an offset
    /// [default: the objective's, 100].
    pub offset_prior: Option<f64>,
    /// What translation smoothness is measured against [default: the objective's, the world].
    pub smooth_frame: Option<SmoothFrame>,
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
            paths: 8,
            keep: 2,
            screen_steps: None,
            coarse: None,
            corrections_from: None,
            search_rotations: 2048,
            yaw: None,
            seed: 0,
            reference: false,
            exact: false,
            contact_side: None,
            contact_fraction: None,
            contact_tolerance: None,
            contact_penetration: None,
            mask_tolerance: None,
            grid_cell: None,
            one_sided_masks: false,
            nearest_points: false,
            scale_prior: None,
            offset_prior: None,
            smooth_frame: None,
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

/// Every ablation, in the paper's order.
pub const ABLATIONS: [Ablation; 3] = [
    Ablation::NoPartFitting,
    Ablation::NoPartContact,
    Ablation::NoMotionStates,
];

/// The short name of an ablation (`pf`, `pc`, `oms`), as flags and result.json spell it.
pub fn ablation_name(a: Ablation) -> &'static str {
    match a {
        Ablation::NoPartFitting => "pf",
        Ablation::NoPartContact => "pc",
        Ablation::NoMotionStates => "oms",
    }
}

/// The ablation a short name (`pf`, `pc`, `oms`) stands for.
pub fn ablation_named(name: &str) -> Option<Ablation> {
    ABLATIONS.into_iter().find(|&a| ablation_name(a) == name)
}

/// The objective, the static structures and the solver a fit uses.
pub struct FitSettings {
    /// The terms with their weights, and the switches.
    pub objective: Objective,
    /// Distance grids and projection budgets.
    pub index: IndexSettings,
    /// Steps, Adam, schedule.
    pub solver: SolverSettings,
}

impl OptimizeOptions {
    /// The settings these options ask for, checked: a bad option fails here, before any file
    /// is read.
    pub fn fit_settings(&self) -> Result<FitSettings> {
        let mut settings = if self.reference {
            ObjectiveSettings::reference()
        } else {
            ObjectiveSettings::default()
        };
        let mut index = if self.reference {
            IndexSettings::exact()
        } else {
            IndexSettings::default()
        };
        if self.exact {
            settings.distance = DistanceBackend::Exact;
            index.distance_grid_nodes = 0;
        }
        if let Some(side) = self.contact_side {
            settings.contact_side = side;
        }
        if let Some(frame) = self.smooth_frame {
            settings.smooth_frame = frame;
        }
        if let Some(f) = self.contact_fraction {
            settings.contact_fraction = f;
            settings.grip_ratio = 0.0;
        }
        if let Some(c) = self.contact_tolerance {
            settings.contact_tolerance = c;
        }
        if let Some(p) = self.contact_penetration {
            settings.contact_penetration = p;
        }
        if let Some(m) = self.mask_tolerance {
            settings.mask_tolerance_px = m;
        }
        if let Some(h) = self.grid_cell {
            if !(h.is_finite() && h >= 0.0) {
                return Err(PipelineError::Options(format!(
                    "--grid-cell is {h}; expected a length in metres ≥ 0 (0: no limit)"
                )));
            }
            index.distance_grid_max_cell = h;
        }
        if self.one_sided_masks {
            settings.two_sided_masks = false;
        }
        if self.nearest_points {
            settings.line_of_sight = false;
        }
        for (flag, weight, fitted) in [
            (
                "--scale-prior",
                self.scale_prior,
                &mut settings.observation_scale,
            ),
            (
                "--offset-prior",
                self.offset_prior,
                &mut settings.observation_offset,
            ),
        ] {
            match weight {
                Some(w) if !(w.is_finite() && w >= 0.0) => {
                    return Err(PipelineError::Options(format!(
                        "{flag} is {w}; expected a weight ≥ 0"
                    )));
                }
                Some(0.0) => *fitted = false,
                _ => {}
            }
        }
        settings
            .validate()
            .map_err(|e| PipelineError::Options(format!("objective: {e}")))?;
        let mut objective = Objective::standard(settings);
        for (term, weight) in [
            ("observation_scale", self.scale_prior),
            ("observation_offset", self.offset_prior),
        ] {
            if let Some(w) = weight.filter(|&w| w > 0.0) {
                objective.set_weight(term, optim::TermWeight { start: w, end: w });
            }
        }
        if let Some(a) = self.ablation {
            objective = objective.ablate(a);
        }
        for name in &self.without {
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
        if self.steps == 0 {
            return Err(PipelineError::Options("--steps must be at least 1".into()));
        }
        if self.paths == 0 || self.search_rotations == 0 {
            return Err(PipelineError::Options(
                "--paths and --search-rotations must be at least 1".into(),
            ));
        }
        let base = if self.reference {
            SolverSettings::reference()
        } else {
            SolverSettings::default()
        };
        let solver = SolverSettings {
            steps: self.steps,
            adam: AdamSettings {
                learning_rate: self.learning_rate,
                ..Default::default()
            },
            screening: if self.keep == 0 || self.reference {
                optim::Screening::NONE
            } else {
                optim::Screening {
                    steps: self.screen_steps.unwrap_or(self.steps / 12).max(1),
                    keep: self.keep,
                    margin: base.screening.margin,
                }
            },
            ..base
        };
        let mut solver = solver;
        if let Some(f) = self.coarse {
            solver.coarse.fraction = f;
        }
        if let Some(f) = self.corrections_from {
            solver.corrections_from = f;
        }
        solver
            .validate()
            .map_err(|e| PipelineError::Options(format!("solver: {e}")))?;
        Ok(FitSettings {
            objective,
            index,
            solver,
        })
    }

    /// The yaw list used when the bundle has no `init`.
    fn yaw_list(&self) -> Vec<f64> {
        self.yaw
            .clone()
            .unwrap_or_else(|| vec![0.0, 90.0, 180.0, 270.0])
    }

    /// The global pose search's settings these options ask for.
    pub fn search_settings(&self) -> optim::SearchSettings {
        optim::SearchSettings {
            rotations: self.search_rotations,
            paths: self.paths,
            contacts: self.ablation != Some(Ablation::NoPartContact),
            ..Default::default()
        }
    }
}

/// Fits the bundle at `bundle_path` (its folder or `scene.json`) and writes the result folder.
///
/// Options are checked first, then the output is claimed, before any work; `cancel` stops every
/// restart at its next step and the best so far is written (during loading, lifting, aligning
/// and the search it aborts with [`PipelineError::Interrupted`] and nothing is written).
pub fn optimize(
    bundle_path: &Path,
    opts: &OptimizeOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<OptimizeOutcome> {
    let start = Instant::now();
    let fit = opts.fit_settings()?;
    let (dir, manifest_path) = bundle::manifest_location(bundle_path);
    let manifest = bundle::read_manifest(&manifest_path)?;
    // A forbidden or unwritable output fails now, not after the optimisation.
    let out = opts.output.clone().unwrap_or_else(|| dir.join("result"));
    let out = open_output(
        &out,
        bundle::OutputKind::Result,
        opts.force,
        &[dir.clone(), manifest_path.clone()],
        progress,
    )?;
    let (bundle, lifted_in_memory) =
        load_for_fit(dir, manifest_path, manifest, opts, progress, cancel)?;
    let problem = optim::from_bundle::problem(&bundle, fit.index)?;
    let inits = optim::from_bundle::initial_rotations(&bundle, &opts.yaw_list())?;
    let load_s = start.elapsed().as_secs_f64();
    if cancel.load(Ordering::Relaxed) {
        return Err(PipelineError::Interrupted("while loading"));
    }

    let search_start = Instant::now();
    let starts = starting_poses(
        &problem,
        bundle.ground_truth.as_ref(),
        &fit,
        opts,
        &inits,
        progress,
        cancel,
    )?;
    let search_s = search_start.elapsed().as_secs_f64();

    progress.note(&format!(
        "optimizing {} restart(s) × {} steps ({} objects, {} people, {} frames)",
        starts.poses.len(),
        opts.steps,
        problem.objects.len(),
        problem.humans.len(),
        problem.frame_count
    ));
    progress.begin(&Task {
        label: "restart",
        bars: starts.poses.len(),
        length: opts.steps as u64,
        unit: "steps",
    });
    let opt_start = Instant::now();
    let results = optimize_starts(
        &problem,
        &fit.objective,
        starts.poses,
        &fit.solver,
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
    let optim::Combination {
        poses: combined,
        observation_corrections,
        choices: components,
    } = optim::choose_per_component(&problem, &fit.objective, &results, opts.steps).ok_or_else(
        || PipelineError::Failed("every restart diverged on some object (non-finite loss)".into()),
    )?;
    let name = |o: usize| bundle.objects[o].name.clone();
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
                &fit.objective,
                &[o],
                &combined,
                observation_corrections.as_ref(),
                opts.steps,
            );
            (name(o), terms_map(&terms))
        })
        .collect();
    let combines = components.iter().any(|c| c.restart != chosen);

    let mut timings = BTreeMap::new();
    timings.insert("load_s".to_string(), load_s);
    timings.insert("search_s".to_string(), search_s);
    timings.insert("optimize_s".to_string(), optimize_s);
    timings.insert("total_s".to_string(), start.elapsed().as_secs_f64());
    let info = ResultInfo {
        chosen,
        yaws: restart_yaws(&bundle, opts, inits.rotations.len(), starts.yaw_offset),
        settings: settings_json(opts, &fit, &bundle, lifted_in_memory),
        timings: timings.clone(),
        interrupted,
        starts: starts.labels,
        combined: combines.then(|| combined.clone()),
        components: component_entries,
        object_terms,
        observation_scales: fitted_corrections(
            observation_corrections.as_ref(),
            |o| {
                fit.solver
                    .fits_observation_scale(&problem, &fit.objective, o)
            },
            |c| c.log_scale,
        ),
        observation_offsets: fitted_corrections(
            observation_corrections.as_ref(),
            |o| {
                fit.solver
                    .fits_observation_offset(&problem, &fit.objective, o)
            },
            |c| c.offset,
        ),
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
            screened_out: r.screened_out,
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

/// Loads the bundle for a fit: raw-only observations are lifted in memory first (as
/// `hoipage lift` would, without writing), and with `opts.align` the point-map alignment is
/// fitted in memory (as `hoipage align` with its defaults). Also says whether it lifted.
fn load_for_fit(
    dir: PathBuf,
    manifest_path: PathBuf,
    mut manifest: bundle::Manifest,
    opts: &OptimizeOptions,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<(LoadedBundle, bool)> {
    let mut in_memory = bundle::InMemoryFiles::new();
    let lifted_in_memory =
        manifest.observations.has_raw() && manifest.observations.objects.is_empty();
    if lifted_in_memory {
        progress.note(
            "the bundle has raw observations only; lifting them in memory (`hoipage lift` writes them)",
        );
        let lifted =
            crate::lift::lift_in_memory(&dir, &manifest_path, &manifest, &opts.lift, progress)?;
        lifted.apply_to(&mut manifest);
        in_memory = lifted.in_memory();
    } else if opts.lift != lift::LiftSettings::default() {
        // Lifting settings given for a bundle that is lifted already would otherwise change
        // nothing without a word.
        progress.warn(
            "warning: the bundle's observations are lifted already (observations.objects): the lifting settings (--points, --pixels, --edge-rtol, --no-erode, --depth-window) apply to raw-only bundles and change nothing here; `hoipage lift` re-lifts raw observations with them",
        );
    }
    if manifest.alignment.is_none() && !manifest.observations.humans.is_empty() && !opts.align {
        progress.note(
            "note: the bundle has observed people but no alignment; --align (or `hoipage align`) fits one",
        );
    }
    let options = LoadOptions {
        seed: opts.seed,
        ..Default::default()
    };
    let mut bundle =
        LoadedBundle::from_manifest(dir.clone(), manifest_path, manifest, &options, &in_memory)?;
    for note in bundle.objects.iter().flat_map(|o| &o.label_notes) {
        progress.note(&format!("note: {note}"));
    }
    if opts.align {
        let defaults = crate::align::AlignOptions::default();
        let problem = crate::align::align_problem(&bundle, defaults.pixels, &in_memory)?;
        progress
            .note("aligning the point maps to the people in memory (`hoipage align` writes them)");
        let fit = crate::align::fit_alignment(&problem, &defaults.settings, progress, cancel)
            .ok_or(PipelineError::Interrupted("while aligning"))?;
        let declared = crate::align::in_bundle_axes(&fit.transforms, &bundle.axes);
        bundle.set_alignment(declared);
    }
    Ok((bundle, lifted_in_memory))
}

/// Where the restarts start, what each is called in result.json, and where the yaw restarts
/// begin among them.
struct Starts {
    poses: Vec<optim::Poses>,
    labels: Vec<String>,
    yaw_offset: usize,
}

/// The search's paths (docs/search.md), then the yaws, or the truth, as `opts.start()` asks.
fn starting_poses(
    problem: &optim::Problem,
    truth: Option<&geom::Poses>,
    fit: &FitSettings,
    opts: &OptimizeOptions,
    inits: &optim::InitialRotations,
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<Starts> {
    let init = opts.start();
    let mut starts = Starts {
        poses: Vec::new(),
        labels: Vec::new(),
        yaw_offset: 0,
    };
    if init == Start::Truth {
        let truth = truth.ok_or_else(|| {
            PipelineError::Options(
                "--init truth needs the bundle's ground truth (\"ground_truth\" in scene.json)"
                    .into(),
            )
        })?;
        starts.poses.push(truth.clone());
        starts.labels.push("truth".into());
        return Ok(starts);
    }
    if init != Start::Yaws {
        progress.note(&format!(
            "searching {} rotations per frame for every object (--init yaws skips this)",
            opts.search_rotations
        ));
        let found = optim::search_poses(
            problem,
            &fit.objective.settings,
            &opts.search_settings(),
            fit.solver.tie_static_motion,
            cancel,
        )
        .ok_or(PipelineError::Interrupted("during the pose search"))?;
        for k in 0..found.starts() {
            starts.poses.push(found.start(k));
            starts.labels.push(format!("search path {k}"));
        }
    }
    starts.yaw_offset = starts.poses.len();
    if init != Start::Search {
        for rotations in &inits.rotations {
            starts.poses.push(optim::initial_poses(problem, rotations));
            starts.labels.push("yaws".into());
        }
    }
    Ok(starts)
}

/// Each restart's yaw per object, as result.json records it (empty for search paths); `None`
/// when no restart started from yaws or the bundle gave whole rotations.
fn restart_yaws(
    bundle: &LoadedBundle,
    opts: &OptimizeOptions,
    candidates: usize,
    yaw_offset: usize,
) -> Option<Vec<Vec<f64>>> {
    let objects = bundle.objects.len();
    let per_restart: Option<Vec<Vec<f64>>> = match bundle
        .manifest
        .init
        .as_ref()
        .and_then(|i| i.yaw_deg.as_ref())
    {
        Some(bundle::manifest::YawSpec::PerObject(m)) => Some(
            (0..candidates)
                .map(|k| bundle.objects.iter().map(|o| m[&o.name][k]).collect())
                .collect(),
        ),
        Some(bundle::manifest::YawSpec::All(l)) => {
            Some(l.iter().map(|&y| vec![y; objects]).collect())
        }
        None if bundle.manifest.init.is_none() => {
            Some(opts.yaw_list().iter().map(|&y| vec![y; objects]).collect())
        }
        None => None,
    };
    per_restart
        .filter(|_| matches!(opts.start(), Start::Yaws | Start::Both))
        .map(|l| {
            let mut v = vec![Vec::new(); yaw_offset];
            v.extend(l);
            v
        })
}

/// One part of the fitted observation corrections, per object for which the solver fitted it
/// (`fitted(o)`; `None` elsewhere); empty when it was fitted for none.
fn fitted_corrections<T>(
    corrections: Option<&optim::ObservationCorrections>,
    fitted: impl Fn(usize) -> bool,
    part: impl Fn(&optim::ObservationCorrection) -> T,
) -> Vec<Option<Vec<T>>> {
    let Some(all) = corrections else {
        return Vec::new();
    };
    let parts: Vec<Option<Vec<T>>> = all
        .iter()
        .enumerate()
        .map(|(o, c)| fitted(o).then(|| c.iter().map(&part).collect()))
        .collect();
    match parts.iter().any(Option::is_some) {
        true => parts,
        false => Vec::new(),
    }
}

fn terms_map(terms: &[(&'static str, f64)]) -> BTreeMap<String, f64> {
    terms.iter().map(|(n, v)| (n.to_string(), *v)).collect()
}

/// Every setting the fit used, serialised from the typed settings (docs/bundle.md, result.json).
fn settings_json(
    opts: &OptimizeOptions,
    fit: &FitSettings,
    bundle: &LoadedBundle,
    lifted_in_memory: bool,
) -> serde_json::Value {
    let init = opts.start();
    let terms: serde_json::Map<String, serde_json::Value> = fit
        .objective
        .terms
        .iter()
        .map(|(t, w)| {
            (
                t.name().to_string(),
                serde_json::json!({"start": w.start, "end": w.end}),
            )
        })
        .collect();
    let sdf: serde_json::Map<String, serde_json::Value> = bundle
        .objects
        .iter()
        .map(|o| (o.name.clone(), o.sdf_source.clone().into()))
        .collect();
    serde_json::json!({
        "steps": opts.steps,
        "learning_rate": opts.learning_rate,
        "seed": opts.seed,
        "reference": opts.reference,
        "init": format!("{init:?}").to_lowercase(),
        "ablation": opts.ablation.map(ablation_name),
        "objective": fit.objective.settings,
        "solver": fit.solver,
        "index": fit.index,
        "search": matches!(init, Start::Search | Start::Both).then(|| opts.search_settings()),
        "terms": terms,
        "sdf": sdf,
        "lifted_in_memory": lifted_in_memory,
        "aligned_in_memory": opts.align,
    })
}
