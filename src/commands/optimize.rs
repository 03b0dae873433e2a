//! `hoipage optimize`: fit every object's pose per frame to a bundle.

use crate::exit;
use anyhow::{Context, Result, bail};
use bundle::{LoadOptions, LoadedBundle, ResultInfo, write_result};
use clap::{Args, ValueEnum};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use optim::objective::Ablation;
use optim::settings::DistanceBackend;
use optim::{
    AdamSettings, IndexSettings, Objective, ObjectiveSettings, SolverSettings, best_restart,
    optimize_starts,
};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Flags of `hoipage optimize`.
#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// The bundle folder (or its scene.json).
    pub bundle: PathBuf,
    /// Where to write the result folder [default: BUNDLE/result]. It must be new or empty, or an
    /// earlier result with --force; never the bundle or a folder holding it (docs/outputs.md).
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Replace an earlier result folder at the output (only one hoipage wrote, holding nothing
    /// else).
    #[arg(long)]
    pub force: bool,
    /// Adam steps per restart.
    #[arg(long, default_value_t = 600)]
    pub steps: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-2)]
    pub learning_rate: f64,
    /// Where the restarts start: the global pose search's paths (per-frame hypotheses chosen
    /// over the clip, docs/search.md), the yaws (the bundle's `init`, else --yaw: the
    /// reference's four), or both [default: search; yaws when --yaw is given or with
    /// --reference].
    #[arg(long, value_enum)]
    pub init: Option<InitArg>,
    /// Paths the global search returns per object, one restart each.
    #[arg(long, default_value_t = 2)]
    pub paths: usize,
    /// Rotations the global search scores per frame.
    #[arg(long, default_value_t = 2048)]
    pub search_rotations: usize,
    /// Initial yaws in degrees, one restart each, used with --init yaws (or both) when the
    /// bundle has no `init` (comma-separated) [default: 0,90,180,270, the reference's].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub yaw: Option<Vec<f64>>,
    /// Seed of anything sampled (surface points when the bundle gives none).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Reproduce the reference code in every switch (exact distances, its side choice, its
    /// projection, its ramp, its SDF clamping, no budgets); see docs/objective.md.
    #[arg(long)]
    pub reference: bool,
    /// Exact nearest-neighbour distances instead of distance grids (slower).
    #[arg(long)]
    pub exact: bool,
    /// Which body side a contact edge uses: the one the PAG names, or the closer one (the
    /// reference's rule, robust to left/right swaps in the video or the motion capture).
    #[arg(long, value_enum)]
    pub contact_side: Option<ContactSideArg>,
    /// Every hand and foot contact uses the mean distance of this fraction of the part's
    /// vertices closest to the object part (1: all, the reference). Without it the fraction is
    /// chosen per edge from the part's shape: 1 for parts a hand closes around, 0.2 for surfaces
    /// (docs/objective.md).
    #[arg(long)]
    pub contact_fraction: Option<f64>,
    /// Leave out one of the paper's constraints (its ablations).
    #[arg(long, value_enum)]
    pub ablation: Option<AblationArg>,
    /// Leave out a term by name (repeatable), e.g. --without intersect.
    #[arg(long, value_name = "TERM")]
    pub without: Vec<String>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bars.
    #[arg(long, short)]
    pub quiet: bool,
    /// Fit the point-map alignment to the observed people first, in memory (as `hoipage align`
    /// with its defaults), replacing the bundle's alignment for this run.
    #[arg(long)]
    pub align: bool,
    /// How raw-only bundles are lifted (as `hoipage lift`).
    #[command(flatten)]
    pub lift: crate::commands::lift::LiftFlags,
}

/// Where restarts start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitArg {
    /// The global pose search's paths.
    Search,
    /// The yaws (the bundle's `init`, else --yaw).
    Yaws,
    /// The search's paths, then the yaws.
    Both,
}

/// Body side choice of contact edges.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ContactSideArg {
    /// The side the PAG names.
    Named,
    /// The closer side, as the reference.
    Closer,
}

/// The paper's ablations.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum AblationArg {
    /// w/o PF: no part-level fitting.
    Pf,
    /// w/o PC: no part-level contact.
    Pc,
    /// w/o OMS: motion states ignored.
    Oms,
}

/// Runs the command.
pub fn run(args: OptimizeArgs) -> Result<u8> {
    let start = Instant::now();
    // Ctrl-C stops every restart at its next step; the best so far is written. During loading
    // it aborts (nothing has been computed that is worth keeping).
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::Relaxed));
    }
    let options = LoadOptions {
        seed: args.seed,
        ..Default::default()
    };
    let (dir, manifest_path) = bundle::manifest_location(&args.bundle);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    // The output is checked and claimed before any work: a forbidden or unwritable location
    // fails now, not after the optimisation.
    let out = args.output.clone().unwrap_or_else(|| dir.join("result"));
    let out = crate::fsutil::open_output(
        &out,
        bundle::OutputKind::Result,
        args.force,
        &[dir.clone(), manifest_path.clone()],
    )?;
    let mut in_memory = bundle::InMemoryFiles::new();
    let lifted_in_memory =
        manifest.observations.has_raw() && manifest.observations.objects.is_empty();
    if lifted_in_memory {
        // Raw observations only: lift them here, as `hoipage lift` would, without writing.
        if !args.quiet {
            eprintln!(
                "the bundle has raw observations only; lifting them in memory (`hoipage lift` writes them)"
            );
        }
        let lifted = crate::commands::lift::lift_bundle(
            &dir,
            &manifest_path,
            &manifest,
            &args.lift.settings()?,
            args.quiet || args.json,
        )?;
        lifted.apply_to(&mut manifest);
        in_memory = lifted.in_memory();
    }
    if manifest.alignment.is_none()
        && !manifest.observations.humans.is_empty()
        && !args.align
        && !args.quiet
    {
        eprintln!(
            "note: the bundle has observed people but no alignment; --align (or `hoipage align`) fits one"
        );
    }
    let mut bundle =
        LoadedBundle::from_manifest(dir.clone(), manifest_path, manifest, &options, &in_memory)?;
    if args.align {
        // Point-map alignment in memory, with `hoipage align`'s defaults.
        let problem = crate::commands::align::align_problem(&bundle, &dir, 2000, &in_memory)?;
        if !args.quiet {
            eprintln!(
                "aligning the point maps to the people in memory (`hoipage align` writes them)"
            );
        }
        let fit = align::align(&problem, &align::AlignSettings::default(), &|_, _| {
            !cancel.load(Ordering::Relaxed)
        });
        if fit.interrupted {
            bail!("interrupted while aligning; nothing written");
        }
        let declared = crate::commands::align::in_bundle_axes(&fit.transforms, &bundle.axes);
        bundle.set_alignment(declared);
    }
    let mut settings = if args.reference {
        ObjectiveSettings::reference()
    } else {
        ObjectiveSettings::default()
    };
    let mut index = if args.reference {
        IndexSettings::exact()
    } else {
        IndexSettings::default()
    };
    if args.exact {
        settings.distance = DistanceBackend::Exact;
        index.distance_grid_nodes = 0;
    }
    if let Some(side) = args.contact_side {
        settings.contact_side = match side {
            ContactSideArg::Named => optim::settings::ContactSide::Named,
            ContactSideArg::Closer => optim::settings::ContactSide::Closer,
        };
    }
    if let Some(f) = args.contact_fraction {
        if !(f > 0.0 && f <= 1.0) {
            bail!("--contact-fraction {f}: expected a fraction in (0, 1]");
        }
        settings.contact_fraction = f;
        settings.grip_ratio = 0.0;
    }
    let problem = bundle.problem(index)?;
    let load_s = start.elapsed().as_secs_f64();
    let mut objective = Objective::standard(settings);
    if let Some(a) = args.ablation {
        objective = objective.ablate(match a {
            AblationArg::Pf => Ablation::NoPartFitting,
            AblationArg::Pc => Ablation::NoPartContact,
            AblationArg::Oms => Ablation::NoMotionStates,
        });
    }
    for name in &args.without {
        if !objective.remove(name) {
            let known: Vec<&str> = Objective::standard(settings)
                .terms
                .iter()
                .map(|(t, _)| t.name())
                .collect();
            bail!(
                "--without {name}: no such term; terms are {}",
                known.join(", ")
            );
        }
    }
    if args.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let init = match (args.init, args.reference, &args.yaw) {
        (Some(i), _, _) => i,
        (None, true, _) | (None, _, Some(_)) => InitArg::Yaws,
        (None, false, None) => InitArg::Search,
    };
    let yaw_list = args
        .yaw
        .clone()
        .unwrap_or_else(|| vec![0.0, 90.0, 180.0, 270.0]);
    if args.paths == 0 || args.search_rotations == 0 {
        bail!("--paths and --search-rotations must be at least 1");
    }
    let inits = bundle.initial_rotations(&yaw_list)?;
    let base = if args.reference {
        SolverSettings::reference()
    } else {
        SolverSettings::default()
    };
    let solver = SolverSettings {
        steps: args.steps,
        adam: AdamSettings {
            learning_rate: args.learning_rate,
            ..Default::default()
        },
        ..base
    };

    if cancel.load(Ordering::Relaxed) {
        bail!("interrupted while loading; nothing written");
    }
    let search_start = Instant::now();
    let mut starts: Vec<optim::Poses> = Vec::new();
    let mut start_labels: Vec<String> = Vec::new();
    if init != InitArg::Yaws {
        if !args.quiet {
            eprintln!(
                "searching {} rotations per frame for every object (--init yaws skips this)",
                args.search_rotations
            );
        }
        let search = optim::SearchSettings {
            rotations: args.search_rotations,
            paths: args.paths,
            ..Default::default()
        };
        let found = optim::search_poses(
            &problem,
            &objective.settings,
            &search,
            solver.tie_static_motion,
            &cancel,
        )
        .context("interrupted during the pose search; nothing written")?;
        for k in 0..found.starts() {
            starts.push(found.start(k));
            start_labels.push(format!("search path {k}"));
        }
    }
    let search_s = search_start.elapsed().as_secs_f64();
    let yaw_offset = starts.len();
    if init != InitArg::Search {
        for rotations in &inits.rotations {
            starts.push(optim::initial_poses(&problem, rotations));
            start_labels.push("yaws".into());
        }
    }
    let multi = MultiProgress::with_draw_target(if args.quiet || args.json {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    let style = ProgressStyle::with_template(
        "restart {prefix} [{bar:30}] {pos}/{len} steps  loss {msg}  {elapsed}",
    )
    .expect("valid template")
    .progress_chars("=> ");
    let bars: Vec<ProgressBar> = (0..starts.len())
        .map(|k| {
            let b = multi.add(ProgressBar::new(args.steps as u64));
            b.set_style(style.clone());
            b.set_prefix(k.to_string());
            b
        })
        .collect();
    if !args.quiet {
        eprintln!(
            "optimizing {} restart(s) × {} steps ({} objects, {} people, {} frames)",
            starts.len(),
            args.steps,
            problem.objects.len(),
            problem.humans.len(),
            problem.frame_count
        );
    }
    let opt_start = Instant::now();
    let results = optimize_starts(
        &problem,
        &objective,
        starts,
        &solver,
        &cancel,
        &|k, step, total| {
            if step % 5 == 0 || step + 1 == args.steps {
                bars[k].set_position(step as u64 + 1);
                bars[k].set_message(format!("{total:.6}"));
            }
        },
    );
    for b in &bars {
        b.finish();
    }
    let optimize_s = opt_start.elapsed().as_secs_f64();
    let interrupted = cancel.load(Ordering::Relaxed);
    let chosen = best_restart(&results).context("every restart diverged (non-finite loss)")?;
    // Objects the objective does not couple choose their restart apart (docs/search.md).
    let (combined, components) =
        optim::choose_per_component(&problem, &objective, &results, args.steps)
            .context("every restart diverged on some object (non-finite loss)")?;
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
                args.steps,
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
    let yaws = restart_yaws.filter(|_| init != InitArg::Search).map(|l| {
        let mut v = vec![Vec::new(); yaw_offset];
        v.extend(l);
        v
    });
    let mut timings = BTreeMap::new();
    timings.insert("load_s".to_string(), load_s);
    timings.insert("search_s".to_string(), search_s);
    timings.insert("optimize_s".to_string(), optimize_s);
    timings.insert("total_s".to_string(), start.elapsed().as_secs_f64());
    let settings_json = serde_json::json!({
        "steps": args.steps,
        "learning_rate": args.learning_rate,
        "learning_rate_schedule": format!("{:?}", solver.schedule),
        "tie_static_motion": solver.tie_static_motion,
        "fit_kernel": format!("{:?}", objective.settings.fit_kernel),
        "adam": {"beta1": solver.adam.beta1, "beta2": solver.adam.beta2, "epsilon": solver.adam.epsilon},
        "seed": args.seed,
        "reference": args.reference,
        "distance": format!("{:?}", objective.settings.distance),
        "contact_side": format!("{:?}", objective.settings.contact_side),
        "projection": format!("{:?}", objective.settings.projection),
        "ramp": format!("{:?}", objective.settings.ramp),
        "rotation_velocity": format!("{:?}", objective.settings.rotation_velocity),
        "sdf_outside": format!("{:?}", objective.settings.sdf_outside),
        "ignore_motion_flags": objective.settings.ignore_motion_flags,
        "max_2d_pixels": objective.settings.max_2d_pixels,
        "robust_rho": objective.settings.robust_rho,
        "contact_fraction": objective.settings.contact_fraction,
        "grip_ratio": objective.settings.grip_ratio,
        "init": format!("{init:?}").to_lowercase(),
        "search": (init != InitArg::Yaws).then(|| optim::SearchSettings { rotations: args.search_rotations, paths: args.paths, ..Default::default() }),
        "index": {"distance_grid_nodes": index.distance_grid_nodes, "distance_grid_margin": index.distance_grid_margin, "max_projected_points": index.max_projected_points},
        "terms": objective.terms.iter().map(|(t, w)| (t.name().to_string(), serde_json::json!({"start": w.start, "end": w.end}))).collect::<serde_json::Map<_, _>>(),
        "ablation": args.ablation.map(|a| format!("{a:?}").to_lowercase()),
        "sdf": bundle.objects.iter().map(|o| (o.name.clone(), serde_json::Value::String(o.sdf_source.clone()))).collect::<serde_json::Map<_, _>>(),
        "lifted_in_memory": lifted_in_memory,
        "aligned_in_memory": args.align,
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
    let written = write_result(out, &bundle, &results, &info)?;
    let best = &results[chosen];
    if args.json {
        let summary = serde_json::json!({
            "result": written.display().to_string(),
            "chosen_restart": chosen,
            "search_s": search_s,
            "components": components.iter().map(|c| serde_json::json!({"objects": c.objects.iter().map(|&o| name(o)).collect::<Vec<_>>(), "restart": c.restart})).collect::<Vec<_>>(),
            "final_loss": best.final_evaluation.total,
            "restart_losses": results.iter().map(|r| r.final_evaluation.total).collect::<Vec<_>>(),
            "final_terms": best.final_evaluation.terms.iter().map(|(n, v, _)| (n.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "interrupted": interrupted,
            "timings": timings,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("serialisable")
        );
    } else {
        println!(
            "{} restart{} × {} steps in {optimize_s:.1} s; chose restart {chosen} (final loss {:.6}){}",
            results.len(),
            if results.len() == 1 { "" } else { "s" },
            args.steps,
            best.final_evaluation.total,
            if interrupted {
                "; interrupted, best so far kept"
            } else {
                ""
            }
        );
        if combines {
            for c in &components {
                let names: Vec<String> = c.objects.iter().map(|&o| name(o)).collect();
                println!("  {}: restart {}", names.join(" + "), c.restart);
            }
        }
        println!("wrote {}", written.display());
    }
    Ok(exit::OK)
}
