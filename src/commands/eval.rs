//! `hoipage eval`: the paper's metrics of one or more results (docs/metrics.md).

use anyhow::Result;
use clap::Args;
use eval::Metrics;
use std::fmt::Write as _;
use std::path::PathBuf;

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
    /// Pose files written by another system (`.npz` with `objects/NAME` (T, 4, 4) and optional
    /// `people/NAME` (T, V, 3) arrays, or the same as `.json`; docs/metrics.md): evaluates each
    /// on the scene of the one bundle given instead of results. Repeat for several.
    #[arg(long, value_name = "FILE")]
    pub poses: Vec<PathBuf>,
    /// Also write everything the metrics read (meshes, part labels, the points the pose errors
    /// use, symmetry elements, people, poses, cameras, edges) as arrays into this new folder, for
    /// recomputing them outside hoipage (docs/metrics.md). Needs exactly one result, bundle or
    /// pose file.
    #[arg(long, value_name = "DIR")]
    pub inputs: Option<PathBuf>,
    /// Replace an earlier --inputs folder.
    #[arg(long)]
    pub force: bool,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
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
    row(
        &mut s,
        "human / object acceleration (m/s²)",
        format!("{:.3} / {:.3}", m.human_acceleration, m.object_acceleration),
    );
    row(&mut s, "non-collision", format!("{:.4}", m.non_collision));
    row(
        &mut s,
        "penetration max / mean depth (cm)",
        format!(
            "{:.2} / {:.2} ({:.2} % of vertices)",
            m.penetration.max_depth_cm,
            m.penetration.mean_depth_cm,
            100.0 * m.penetration.vertex_fraction
        ),
    );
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
        let deepest = e
            .per_frame_signed
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let _ = writeln!(
            s,
            "    edge {} ({}{}): median {:.4} m, closest {:.4} m, signed min {:.4} m",
            e.name,
            if e.continuous {
                "continuous"
            } else {
                "not continuous"
            },
            if e.part_surface == "triangles" {
                ""
            } else {
                "; part known by points only"
            },
            med,
            min,
            deepest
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
        let _ = writeln!(
            s,
            "  {:<20} {:>9} {:>9} {:>10} {:>10} {:>9} {:>17}",
            "modulo symmetry",
            "rot med°",
            "rot max°",
            "ADD-S med",
            "MSSD max",
            "MSPD med",
            "pass 2/5/10 °,cm"
        );
        for e in errs {
            let pass: Vec<String> = e
                .pass_rates
                .iter()
                .map(|p| format!("{:.2}", p.fraction))
                .collect();
            let _ = writeln!(
                s,
                "  {:<20} {:>9.2} {:>9.2} {:>7.2} cm {:>7.2} cm {:>6.1} px {:>17}",
                e.object,
                e.rotation_sym_median_deg,
                e.rotation_sym_max_deg,
                e.add_s_median_cm,
                e.mssd_max_cm,
                e.mspd_median_px,
                pass.join(" / ")
            );
        }
    }
    s
}

/// Runs the command.
pub fn run(args: EvalArgs) -> Result<u8> {
    // The inputs folder first: a refused output costs nothing.
    if let Some(dir) = &args.inputs {
        let (result, poses) = match (args.results.as_slice(), args.poses.as_slice()) {
            ([r], []) => (r, None),
            ([r], [p]) => (r, Some(p.as_path())),
            _ => anyhow::bail!(
                "--inputs: give exactly one result, bundle or pose file (got {} paths and {} pose files)",
                args.results.len(),
                args.poses.len()
            ),
        };
        let progress = crate::progress::Bars::new(true, args.json);
        let written = pipeline::write_eval_inputs(
            result,
            poses,
            args.gt.as_deref(),
            dir,
            args.force,
            &progress,
        )?;
        if !args.json {
            eprintln!("wrote {}", written.display());
        }
    }
    let outcome = if args.poses.is_empty() {
        pipeline::evaluate_results(&args.results, args.gt.as_deref())?
    } else {
        let [bundle] = args.results.as_slice() else {
            anyhow::bail!(
                "--poses: give exactly one bundle to evaluate the pose files on (got {} paths)",
                args.results.len()
            );
        };
        pipeline::evaluate_motions(bundle, &args.poses, args.gt.as_deref())?
    };
    let (all, diversity) = (&outcome.results, outcome.diversity);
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
        for e in all {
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
