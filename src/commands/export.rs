//! `hoipage export`: a result into glTF, an OBJ sequence or npz (docs/export.md).

use anyhow::Result;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::time::Instant;

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, ValueEnum)]
pub enum Format {
    /// One glTF 2.0 binary: animated object nodes, people as skinned rigs (the shipped body)
    /// or morph-target meshes (other people), part colours, the camera.
    Glb,
    /// A Python script for Blender that imports the glb of the same name and sets its frame
    /// rate, frame range, active camera and image size.
    BlendScript,
    /// A folder with one OBJ per frame (objects and people) in y-up axes.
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
    /// One neutral colour per object and person instead of colours by object part and body
    /// part (glb).
    #[arg(long)]
    pub no_part_colours: bool,
    /// Colour by parts (the default; kept so that older command lines still run).
    #[arg(long, hide = true, conflicts_with = "no_part_colours")]
    pub part_colours: bool,
    /// Faces of an object meeting at more than this angle (degrees) get a hard edge; smaller
    /// angles are shaded smooth (glb, obj).
    #[arg(long, default_value_t = export::shading::DEFAULT_CREASE_DEG, value_name = "DEG")]
    pub crease_angle: f32,
    /// Text put before every bone name of a skinned person (glb); by default none, since each
    /// person's bones sit in a rig named after the person.
    #[arg(long, default_value = "", value_name = "TEXT")]
    pub bone_prefix: String,
    /// The glb a blend script imports, when not the script's own name with `.glb`
    /// (blend-script).
    #[arg(long, value_name = "FILE NAME")]
    pub glb: Option<String>,
}

/// Runs the command.
pub fn run(args: ExportArgs) -> Result<u8> {
    let start = Instant::now();
    if !(0.0..=180.0).contains(&args.crease_angle) {
        anyhow::bail!(
            "--crease-angle: expected degrees from 0 to 180, got {}",
            args.crease_angle
        );
    }
    let options = pipeline::ExportOptions {
        format: match args.format {
            Format::Glb => pipeline::ExportFormat::Glb,
            Format::BlendScript => pipeline::ExportFormat::BlendScript,
            Format::Obj => pipeline::ExportFormat::Obj,
            Format::Npz => pipeline::ExportFormat::Npz,
        },
        part_colours: !args.no_part_colours,
        crease_deg: args.crease_angle,
        bone_prefix: args.bone_prefix,
        glb_name: args.glb,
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
