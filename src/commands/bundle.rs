//! `hoipage bundle …`: write a bundle from a user's pieces, and check one without fitting
//! (docs/bundle.md §11).

use anyhow::{Result, bail};
use bundle::audit::{Finding, Severity};
use bundle::manifest::ClipSpec;
use clap::{Args, Subcommand};
use pipeline::bundle_new::{BundleNewOptions, NewObject, PersonMotion};
use std::path::PathBuf;

/// Bundle subcommands.
#[derive(Subcommand)]
pub enum BundleCommand {
    /// Write a valid bundle from a PAG, the objects' meshes (and part labels), the people's
    /// motions or built-in clips, and the camera; then check it as `bundle check` does.
    ///
    /// Observations (point maps, masks) are added afterwards (docs/bundle.md §6). Files are
    /// copied into the bundle; an SMPL-X model given with --smplx is referenced, never copied.
    ///
    /// Example:
    ///   hoipage bundle new -o chair_sit --pag pag.json \
    ///     --mesh "chair=chair.obj" --labels "chair=chair_labels.json" \
    ///     --clip "person 1=sit" --start "person 1=0,1.0,3.5" --heading "person 1=180" \
    ///     --frames 49 --fps 8
    #[command(verbatim_doc_comment)]
    New(Box<NewArgs>),
    /// Report everything the loader would refuse and what would hurt a fit (missing materials,
    /// empty groups, unlabeled faces, PAG parts without geometry, implausible sizes, objects
    /// without observations, people behind the camera), without fitting.
    ///
    /// Exit status: 0 when there is no error, 1 otherwise.
    ///
    /// Example:
    ///   hoipage bundle check chair_sit
    #[command(verbatim_doc_comment)]
    Check(CheckArgs),
}

/// Flags of `hoipage bundle new`.
#[derive(Args)]
pub struct NewArgs {
    /// The new bundle folder (new or empty; --force replaces one hoipage wrote).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Replace an earlier bundle that hoipage wrote at -o.
    #[arg(long)]
    pub force: bool,
    /// The part affordance graph (checked first; docs/pag.md).
    #[arg(long)]
    pub pag: PathBuf,
    /// An object's mesh, "NAME=PATH" (.obj, .ply, .glb), one per PAG object. Parts come from the
    /// mesh's group names unless --labels gives them.
    #[arg(long, value_name = "NAME=PATH")]
    pub mesh: Vec<String>,
    /// An object's per-vertex part labels, "NAME=PATH": PHOSA's JSON {"part": [vertex indices]}
    /// or a (V,) int .npy indexing the PAG's parts of the object in PAG order.
    #[arg(long, value_name = "NAME=PATH")]
    pub labels: Vec<String>,
    /// An object's up axis, "NAME=AXIS" (+x −x +y −y +z −z; default +y).
    #[arg(long, value_name = "NAME=AXIS", allow_hyphen_values = true)]
    pub up: Vec<String>,
    /// An object's file units to metres, "NAME=FACTOR" (0.01 for centimetres; default 1).
    #[arg(long, value_name = "NAME=FACTOR")]
    pub scale: Vec<String>,
    /// A person's built-in clip, "NAME=CLIP" (walk, stand-hold, lift, push, sit).
    #[arg(long, value_name = "NAME=CLIP")]
    pub clip: Vec<String>,
    /// Where a clip person starts, "NAME=X,Y,Z": the floor point under the pelvis at frame 0,
    /// metres, camera frame (OpenCV: x right, y down, z forward).
    #[arg(long, value_name = "NAME=X,Y,Z", allow_hyphen_values = true)]
    pub start: Vec<String>,
    /// A clip person's heading, "NAME=DEGREES": 0 faces the camera, 90 faces image right.
    #[arg(long, value_name = "NAME=DEG", allow_hyphen_values = true)]
    pub heading: Vec<String>,
    /// A person's GVHMR-style motion parameters, "NAME=FILE.npz" (copied).
    #[arg(long, value_name = "NAME=PATH")]
    pub motion: Vec<String>,
    /// Pose the people with your SMPL-X model (.npz) instead of the shipped CC0 body.
    #[arg(long, value_name = "SMPLX_NPZ")]
    pub smplx: Option<PathBuf>,
    /// Frames of the video.
    #[arg(long)]
    pub frames: usize,
    /// Frame rate of the video.
    #[arg(long)]
    pub fps: f64,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "720x480")]
    pub size: String,
    /// Focal length in pixels (principal point at the image centre); default 1.2 × the width.
    #[arg(long)]
    pub focal: Option<f64>,
}

/// Flags of `hoipage bundle check`.
#[derive(Args)]
pub struct CheckArgs {
    /// The bundle folder or its scene.json.
    pub bundle: PathBuf,
    /// Print the findings as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs a `bundle` subcommand and returns its exit code.
pub fn run(cmd: BundleCommand) -> Result<u8> {
    match cmd {
        BundleCommand::New(args) => new(*args),
        BundleCommand::Check(args) => {
            let findings = pipeline::bundle_new::bundle_check(&args.bundle);
            report(&args.bundle.display().to_string(), &findings, args.json)
        }
    }
}

/// Splits "NAME=VALUE" (the name may hold spaces; the value is after the last `=`).
fn named(flag: &str, s: &str) -> Result<(String, String)> {
    match s.rsplit_once('=') {
        Some((n, v)) if !n.trim().is_empty() && !v.trim().is_empty() => {
            Ok((n.trim().to_string(), v.trim().to_string()))
        }
        _ => bail!("--{flag} {s:?}: expected NAME=VALUE, e.g. --{flag} \"person 1=…\""),
    }
}

fn value_for<'a>(list: &'a [(String, String)], name: &str) -> Option<&'a str> {
    list.iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.as_str())
}

fn new(a: NewArgs) -> Result<u8> {
    let parse = |flag: &str, v: &[String]| -> Result<Vec<(String, String)>> {
        let out: Vec<(String, String)> = v.iter().map(|s| named(flag, s)).collect::<Result<_>>()?;
        for (i, (n, _)) in out.iter().enumerate() {
            if out[..i].iter().any(|(m, _)| m == n) {
                bail!("--{flag} names {n:?} twice");
            }
        }
        Ok(out)
    };
    let meshes = parse("mesh", &a.mesh)?;
    let labels = parse("labels", &a.labels)?;
    let ups = parse("up", &a.up)?;
    let scales = parse("scale", &a.scale)?;
    let clips = parse("clip", &a.clip)?;
    let starts = parse("start", &a.start)?;
    let headings = parse("heading", &a.heading)?;
    let motions = parse("motion", &a.motion)?;
    for (flag, list) in [("labels", &labels), ("up", &ups), ("scale", &scales)] {
        if let Some((n, _)) = list.iter().find(|(n, _)| value_for(&meshes, n).is_none()) {
            bail!("--{flag} {n:?}: no --mesh names that object");
        }
    }
    let objects = meshes
        .iter()
        .map(|(name, mesh)| {
            let scale = match value_for(&scales, name) {
                None => 1.0,
                Some(s) => match s.parse::<f64>() {
                    Ok(v) if v.is_finite() && v > 0.0 => v,
                    _ => bail!("--scale \"{name}={s}\": expected a positive number"),
                },
            };
            Ok(NewObject {
                name: name.clone(),
                mesh: PathBuf::from(mesh),
                labels: value_for(&labels, name).map(PathBuf::from),
                up: value_for(&ups, name).map(String::from),
                scale,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    for (flag, list) in [("start", &starts), ("heading", &headings)] {
        if let Some((n, _)) = list.iter().find(|(n, _)| value_for(&clips, n).is_none()) {
            bail!("--{flag} {n:?}: no --clip names that person");
        }
    }
    let mut people = Vec::new();
    for (name, clip) in &clips {
        if value_for(&motions, name).is_some() {
            bail!("{name:?} has both --clip and --motion; give one");
        }
        let Some(start) = value_for(&starts, name) else {
            bail!("--clip \"{name}={clip}\" needs --start \"{name}=X,Y,Z\" (metres, camera frame)");
        };
        let xyz: Vec<f64> = start
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("--start \"{name}={start}\": expected X,Y,Z in metres"))?;
        let [x, y, z] = xyz[..] else {
            bail!("--start \"{name}={start}\": expected three numbers X,Y,Z");
        };
        let heading_deg = match value_for(&headings, name) {
            None => 0.0,
            Some(h) => h
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("--heading \"{name}={h}\": expected degrees"))?,
        };
        people.push((
            name.clone(),
            PersonMotion::Clip(ClipSpec {
                clip: clip.clone(),
                start: [x, y, z],
                heading_deg,
                turn_deg: 0.0,
                start_s: 0.0,
            }),
        ));
    }
    for (name, file) in &motions {
        people.push((name.clone(), PersonMotion::File(PathBuf::from(file))));
    }
    let (w, h) = super::render::parse_size(&a.size)?;
    let options = BundleNewOptions {
        output: a.output.clone(),
        force: a.force,
        pag: a.pag.clone(),
        objects,
        people,
        smplx: a.smplx.clone(),
        frames: a.frames,
        fps: a.fps,
        image_size: (w, h),
        focal_px: a.focal.unwrap_or(1.2 * w as f64),
    };
    let (manifest, findings) =
        pipeline::bundle_new::bundle_new(&options, &crate::progress::Bars::new(false, false))?;
    println!("wrote {}", manifest.display());
    report(&manifest.display().to_string(), &findings, false)
}

fn report(what: &str, findings: &[Finding], json: bool) -> Result<u8> {
    let errors = findings
        .iter()
        .filter(|f| f.severity == Severity::Error)
        .count();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "bundle": what, "errors": errors, "findings": findings,
            }))?
        );
    } else {
        for f in findings {
            let s = match f.severity {
                Severity::Error => "error",
                Severity::Warning => "warning",
                Severity::Note => "note",
            };
            println!("{s} at {}: {}", f.at, f.message);
        }
        let warnings = findings
            .iter()
            .filter(|f| f.severity == Severity::Warning)
            .count();
        println!("{what}: {errors} errors, {warnings} warnings");
    }
    Ok(u8::from(errors > 0))
}
