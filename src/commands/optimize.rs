//! `hoipage optimize`: fit every object's pose per frame to a bundle.

use crate::exit;
use anyhow::Result;
use clap::{Args, ValueEnum};
use optim::objective::Ablation;
use optim::settings::{ContactSide, SmoothFrame};
use pipeline::{OptimizeOptions, Start};
use std::path::PathBuf;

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
    #[arg(long, default_value_t = 8)]
    pub paths: usize,
    /// Restarts kept per interaction component after the screening's first steps
    /// (--screen-steps), at most: the best, and others only within 3 % of its loss and not in its
    /// basin (successive halving, docs/search.md); the others stop there. 0 runs every restart
    /// to the end.
    #[arg(long, default_value_t = 2)]
    pub keep: usize,
    /// Steps every restart takes before the screening keeps the promising ones [default: a
    /// twelfth of --steps, 50].
    #[arg(long, value_name = "STEPS")]
    pub screen_steps: Option<usize>,
    /// Share of the steps fitted on coarse budgets, at most 200 observed points and 100 mask
    /// pixels per frame and part; the rest see every point (coarse to fine, docs/search.md; 0:
    /// every step on the full budgets) [default: 2/3].
    #[arg(long, value_name = "FRACTION")]
    pub coarse: Option<f64>,
    /// Share of the steps during which the observation corrections (each frame's scale and
    /// offset of an object's observed points) stay at zero, so that the poses first settle on
    /// the points as observed (docs/objective.md, "When the corrections are fitted"; 0: fitted
    /// from the first step) [default: 1/2].
    #[arg(long, value_name = "FRACTION")]
    pub corrections_from: Option<f64>,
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
    /// vertices closest to the object part (1: all, the reference). Without it the reduction is
    /// chosen per edge from the part's shape: the centroid for parts a hand closes around, the
    /// closest 2 % for surfaces (docs/objective.md).
    #[arg(long)]
    pub contact_fraction: Option<f64>,
    /// Surface and closest-vertex body contacts closer than this many metres cost nothing
    /// (default 0.015; 0, the reference, pulls every contact to zero distance): tracked people
    /// and planned contacts are only this accurate (docs/objective.md).
    #[arg(long, value_name = "METRES")]
    pub contact_tolerance: Option<f64>,
    /// A contact edge's body part (the hips on a seat, a palm on a box) may be this many metres
    /// inside the edge's object before `intersect` pushes the object out (default 0.03; 0, the
    /// reference, pushes at any depth): a tracked body sits into seats, and the push moves the
    /// object off its observations. A gripping hand never pushes (docs/objective.md).
    #[arg(long, value_name = "METRES")]
    pub contact_penetration: Option<f64>,
    /// Mask pixels closer than this many pixels to the projected object cost nothing in the 2D
    /// terms (default 1; 0, the reference, pulls every pixel onto the projection): masks are only
    /// about a pixel accurate at their boundary (docs/objective.md).
    #[arg(long, value_name = "PIXELS")]
    pub mask_tolerance: Option<f64>,
    /// Distance grids with cells of at most this many metres (e.g. 0.01) where the default 96
    /// nodes along an object's longest axis give coarser ones: a large object with thin parts
    /// (a bicycle's tubes) is otherwise fitted up to their radius off (docs/objective.md,
    /// "Distance backends"). Costs memory and time: on a 2 m bicycle at 0.01, about 2× the
    /// peak memory and 16 s more to build the grids and search.
    #[arg(long, value_name = "METRES", allow_hyphen_values = true)]
    pub grid_cell: Option<f64>,
    /// The object's 2D term measures only its mask's pixels against the projected object (the
    /// reference), not also the projected object's visible points against the mask: a
    /// projection may then grow past its mask unpenalized (docs/objective.md).
    #[arg(long)]
    pub one_sided_masks: bool,
    /// The object-level 3D term measures each observed point to the nearest model point (the
    /// reference), not along its line of sight to the model's surface facing the camera where
    /// the nearest one faces away: a model slid by its own thickness then fits as well as the
    /// true one (docs/objective.md).
    #[arg(long)]
    pub nearest_points: bool,
    /// Weight of the prior that holds each object's per-frame observation scale (the scale
    /// about the camera at which its observed 3D points are fitted) at 1: lower lets contacts
    /// and masks correct more of a point map's per-frame scale drift, higher trusts the point
    /// map's depth more; 0 fits the points at their observed scale (the reference)
    /// (docs/objective.md, "Observation scale") [default: 100]
    #[arg(long, value_name = "WEIGHT")]
    pub scale_prior: Option<f64>,
    /// Weight of the prior that holds each such object's per-frame observation offset (a shift,
    /// in metres, of its observed 3D points after the scale) at 0: lower lets contacts and
    /// masks correct more of a point map's per-frame misalignment; 0 fits the points without an
    /// offset (the reference) (docs/objective.md, "Observation offset")
    /// [default: 100]
    #[arg(long, value_name = "WEIGHT")]
    pub offset_prior: Option<f64>,
    /// What a held object's translation smoothness is measured against: the hands that hold it
    /// (default), so that a carried object may swing with them, or the world (the reference)
    /// (docs/objective.md).
    #[arg(long, value_enum)]
    pub smooth_frame: Option<SmoothFrameArg>,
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
    /// How raw-only bundles are lifted (as `hoipage lift`); a lifted bundle is fitted as it is.
    #[command(
        flatten,
        next_help_heading = "Lifting raw-only bundles (as `hoipage lift`)"
    )]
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
    /// The bundle's ground truth (a diagnostic of the objective: how far it moves the truth).
    Truth,
}

/// Body side choice of contact edges.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ContactSideArg {
    /// The side the PAG names.
    Named,
    /// The closer side, as the reference.
    Closer,
}

/// What translation smoothness is measured against.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SmoothFrameArg {
    /// The world.
    World,
    /// The body parts holding the object (continuous, relatively static contacts).
    Holder,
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

impl AblationArg {
    /// The ablation the flag names.
    pub fn ablation(self) -> Ablation {
        match self {
            AblationArg::Pf => Ablation::NoPartFitting,
            AblationArg::Pc => Ablation::NoPartContact,
            AblationArg::Oms => Ablation::NoMotionStates,
        }
    }
}

impl OptimizeArgs {
    /// The options the flags ask for.
    pub fn options(&self) -> Result<OptimizeOptions> {
        Ok(OptimizeOptions {
            output: self.output.clone(),
            force: self.force,
            steps: self.steps,
            learning_rate: self.learning_rate,
            init: self.init.map(|i| match i {
                InitArg::Search => Start::Search,
                InitArg::Yaws => Start::Yaws,
                InitArg::Both => Start::Both,
                InitArg::Truth => Start::Truth,
            }),
            paths: self.paths,
            keep: self.keep,
            screen_steps: self.screen_steps,
            coarse: self.coarse,
            corrections_from: self.corrections_from,
            search_rotations: self.search_rotations,
            yaw: self.yaw.clone(),
            seed: self.seed,
            reference: self.reference,
            exact: self.exact,
            contact_side: self.contact_side.map(|s| match s {
                ContactSideArg::Named => ContactSide::Named,
                ContactSideArg::Closer => ContactSide::Closer,
            }),
            contact_fraction: self.contact_fraction,
            contact_tolerance: self.contact_tolerance,
            contact_penetration: self.contact_penetration,
            mask_tolerance: self.mask_tolerance,
            grid_cell: self.grid_cell,
            one_sided_masks: self.one_sided_masks,
            nearest_points: self.nearest_points,
            scale_prior: self.scale_prior,
            offset_prior: self.offset_prior,
            smooth_frame: self.smooth_frame.map(|f| match f {
                SmoothFrameArg::World => SmoothFrame::World,
                SmoothFrameArg::Holder => SmoothFrame::Holder,
            }),
            ablation: self.ablation.map(AblationArg::ablation),
            without: self.without.clone(),
            align: self.align,
            lift: self.lift.settings()?,
        })
    }
}

/// Runs the command.
pub fn run(args: OptimizeArgs) -> Result<u8> {
    let progress = crate::progress::Bars::new(args.quiet, args.json);
    let o = pipeline::optimize(
        &args.bundle,
        &args.options()?,
        &progress,
        crate::progress::cancel_flag(),
    )?;
    print_outcome(&o, args.steps, args.json, true)?;
    Ok(exit::OK)
}

/// The summary of a fit on stdout: JSON, or a few lines for people (with the result folder
/// when `show_written`; the demo names its folders once they are in place).
pub fn print_outcome(
    o: &pipeline::OptimizeOutcome,
    steps: usize,
    json: bool,
    show_written: bool,
) -> Result<()> {
    let best = o.best();
    let search_s = o.timings.get("search_s").copied().unwrap_or(0.0);
    let optimize_s = o.timings.get("optimize_s").copied().unwrap_or(0.0);
    if json {
        let summary = serde_json::json!({
            "result": o.written.display().to_string(),
            "chosen_restart": o.chosen,
            "search_s": search_s,
            "components": o.components.iter().map(|(objects, restart)| serde_json::json!({"objects": objects, "restart": restart})).collect::<Vec<_>>(),
            "final_loss": best.final_evaluation.total,
            "restart_losses": o.restarts.iter().map(|r| r.final_evaluation.total).collect::<Vec<_>>(),
            "final_terms": best.final_evaluation.terms.iter().map(|(n, v, _)| (n.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "interrupted": o.interrupted,
            "timings": o.timings,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let dropped: Vec<&optim::RestartResult> =
            o.restarts.iter().filter(|r| r.screened_out).collect();
        let screened = match dropped.first() {
            Some(r) => format!(
                " ({} stopped after {} steps by the screening)",
                dropped.len(),
                r.steps_done
            ),
            None => String::new(),
        };
        println!(
            "{} restart{} × {} steps{screened} in {optimize_s:.1} s; chose restart {} (final loss {:.6}){}",
            o.restarts.len(),
            if o.restarts.len() == 1 { "" } else { "s" },
            steps,
            o.chosen,
            best.final_evaluation.total,
            if o.interrupted {
                "; interrupted, best so far kept"
            } else {
                ""
            }
        );
        if o.combines {
            for (objects, restart) in &o.components {
                println!("  {}: restart {restart}", objects.join(" + "));
            }
        }
        if show_written {
            println!("wrote {}", o.written.display());
        }
    }
    Ok(())
}
