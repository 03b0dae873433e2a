//! `hoipage export`: a result into glTF, an OBJ sequence or npz (docs/export.md).

use anyhow::Result;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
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

/// Runs the command.
pub fn run(args: ExportArgs) -> Result<u8> {
    let start = Instant::now();
    let options = pipeline::ExportOptions {
        format: match args.format {
            Format::Glb => pipeline::ExportFormat::Glb,
            Format::Obj => pipeline::ExportFormat::Obj,
            Format::Npz => pipeline::ExportFormat::Npz,
        },
        part_colours: args.part_colours,
        force: args.force,
    };
    let o = pipeline::export(
        &args.result,
        &args.output,
        &options,
        &crate::progress::Bars::new(false, false),
    )?;
    eprintln!(
        "wrote {} ({:.1} MB) in {:.2} s",
        args.output.display(),
        o.bytes as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
    Ok(crate::exit::OK)
}
