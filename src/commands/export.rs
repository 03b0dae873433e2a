//! `hoipage export`: a result into glTF, an OBJ sequence or npz (docs/export.md).

use crate::fsutil::write_atomic;
use anyhow::{Context, Result};
use bundle::npy::NpzWriter;
use bundle::{LoadOptions, LoadedBundle};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, ValueEnum)]
pub enum Format {
    /// One glTF 2.0 binary: animated object nodes, people as morph-target meshes, the camera.
    Glb,
    /// A folder with one OBJ per frame (objects and people), for Blender's stop-motion import.
    Obj,
    /// Object poses, and for people with motion parameters AMASS-like files.
    Npz,
}

/// Flags of `hoipage export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The result folder (or its result.json).
    pub result: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "glb")]
    pub format: Format,
    /// Output file (glb, npz) or folder (obj). An existing file is replaced; an existing folder
    /// only with --force when hoipage wrote it (docs/outputs.md).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an earlier OBJ sequence folder that hoipage wrote at the output (holding nothing
    /// else).
    #[arg(long)]
    pub force: bool,
    /// Colour vertices by object part and body part (glb).
    #[arg(long)]
    pub part_colours: bool,
}

fn load(result: &Path) -> Result<(LoadedBundle, optim::Poses)> {
    let r = bundle::open_result(result, &LoadOptions::default())?;
    Ok((r.bundle, r.poses))
}

/// Runs the command.
pub fn run(args: ExportArgs) -> Result<u8> {
    let start = Instant::now();
    let inputs = [args.result.clone()];
    // The output is checked before the work; the folder of an OBJ sequence is claimed too.
    let obj_out = if args.format == Format::Obj {
        Some(crate::fsutil::open_output(
            &args.output,
            bundle::OutputKind::ObjSequence,
            args.force,
            &inputs,
        )?)
    } else {
        crate::fsutil::check_output_file(&args.output, &inputs)?;
        None
    };
    let (bundle, poses) = load(&args.result)?;
    let size = match args.format {
        Format::Glb => {
            let bytes = export::glb(
                &bundle,
                &poses,
                export::GlbOptions {
                    part_colours: args.part_colours,
                },
            );
            write_atomic(&args.output, &bytes)?;
            bytes.len()
        }
        Format::Obj => {
            let out = obj_out.context("the OBJ folder was opened above")?;
            let mut total = 0;
            for (name, text) in export::obj_sequence(&bundle, &poses) {
                total += text.len();
                out.write(&name, text.as_bytes())?;
            }
            out.commit()?;
            total
        }
        Format::Npz => {
            let t = bundle.manifest.frame_count;
            let mut w = NpzWriter::new();
            let (shape, flat) = bundle::result::pose_array(&bundle, &poses);
            w.add("object_poses", &shape, &flat);
            w.add("mocap_framerate", &[], &[bundle.manifest.fps]);
            let mut bytes = w.finish();
            write_atomic(&args.output, &bytes)?;
            // People with motion parameters: one AMASS-like file each, next to it.
            for h in &bundle.manifest.humans {
                let Some(rel) = &h.motion else { continue };
                let m = bundle::body::read_motion(&bundle.dir.join(rel))?;
                let mut poses165 = vec![0.0f64; t * 165];
                for f in 0..t {
                    let a = m.global_orient[f];
                    poses165[f * 165..f * 165 + 3].copy_from_slice(&a.to_array());
                    for (j, b) in m.body_pose[f].iter().enumerate() {
                        poses165[f * 165 + 3 + 3 * j..f * 165 + 6 + 3 * j]
                            .copy_from_slice(&b.to_array());
                    }
                }
                let trans: Vec<f64> = m.transl.iter().flat_map(|v| v.to_array()).collect();
                let root: Vec<f64> = m.global_orient.iter().flat_map(|v| v.to_array()).collect();
                let betas: Vec<f64> = m.betas.first().cloned().unwrap_or_else(|| vec![0.0; 10]);
                let mut pw = NpzWriter::new();
                pw.add("trans", &[t, 3], &trans)
                    .add("root_orient", &[t, 3], &root)
                    .add("poses", &[t, 165], &poses165)
                    .add("betas", &[betas.len()], &betas)
                    .add("mocap_framerate", &[], &[bundle.manifest.fps]);
                let stem = args.output.with_extension("");
                let name = format!(
                    "{}_{}.npz",
                    stem.display(),
                    h.name.replace(|c: char| !c.is_ascii_alphanumeric(), "_")
                );
                let pb = pw.finish();
                crate::fsutil::check_output_file(Path::new(&name), &inputs)?;
                write_atomic(Path::new(&name), &pb)?;
                bytes.extend_from_slice(&pb);
            }
            bytes.len()
        }
    };
    eprintln!(
        "wrote {} ({:.1} MB) in {:.2} s",
        args.output.display(),
        size as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
    Ok(crate::exit::OK)
}
