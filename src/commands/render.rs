//! `hoipage render`: PNG frames and GIFs of a result from fixed views, without a display.

use anyhow::{Result, anyhow, bail};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

/// Flags of `hoipage render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A result folder, or a bundle with ground truth.
    pub path: PathBuf,
    /// Output folder: new or empty, or an earlier render with --force (docs/outputs.md).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an earlier render folder at the output (only one hoipage wrote, holding nothing
    /// else).
    #[arg(long)]
    pub force: bool,
    /// Fixed views (view 0 from the video camera's side, the others evenly around).
    #[arg(long, default_value_t = 1)]
    pub views: usize,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Also write an animated GIF per view.
    #[arg(long)]
    pub gif: bool,
    /// Only these frames (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',')]
    pub frames: Vec<usize>,
    /// Show the bundle's ground truth instead of the result.
    #[arg(long)]
    pub ground_truth: bool,
    /// Plain colours instead of part colours.
    #[arg(long)]
    pub no_part_colours: bool,
    /// Draw the objects and people semi-transparent over the bundle's video frames (its
    /// "video" key), through the video camera, into overlay/frame_TTTTT.png at the video's
    /// size; --size and --views do not apply.
    #[arg(long)]
    pub overlay: bool,
}

/// Parses "640x480".
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow!("--size {s:?}: expected WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (w.trim().parse()?, h.trim().parse()?);
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        bail!("--size {s}: each side must be 1..8192");
    }
    Ok((w, h))
}

/// Runs the command.
pub fn run(args: RenderArgs) -> Result<u8> {
    let start = Instant::now();
    let options = pipeline::RenderOptions {
        size: parse_size(&args.size)?,
        views: args.views,
        frames: (!args.frames.is_empty()).then(|| args.frames.clone()),
        gif: args.gif,
        ground_truth: args.ground_truth,
        part_colours: !args.no_part_colours,
        force: args.force,
        overlay: args.overlay,
    };
    let o = pipeline::render(
        &args.path,
        &args.output,
        &options,
        &crate::progress::Bars::new(false, false),
    )?;
    eprintln!(
        "rendered {} files to {} in {:.1} s on {}",
        o.files.len(),
        args.output.display(),
        start.elapsed().as_secs_f64(),
        o.adapter
    );
    Ok(crate::exit::OK)
}
