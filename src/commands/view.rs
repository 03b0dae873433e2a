//! `hoipage view`: the interactive viewer (docs/viewer.md).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use viewer::app::WindowOptions;
use viewer::scene::ViewScene;

/// Flags of `hoipage view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Result folders (restarts, ablations…) of one bundle, and/or the bundle itself (its ground
    /// truth); a switcher picks between them.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Start playing.
    #[arg(long)]
    pub play: bool,
    /// Window size, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Close by itself after this many frames (scripts, tests).
    #[arg(long)]
    pub exit_after_frames: Option<u64>,
    /// With --exit-after-frames: save a screenshot of the window here before closing.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Start looking through the video camera over the bundle's video frames (key V toggles;
    /// needs the bundle's "video" key).
    #[arg(long)]
    pub video: bool,
}

/// Runs the command.
pub fn run_view(args: ViewArgs) -> Result<u8> {
    let (w, h) = super::render::parse_size(&args.size)?;
    let scene = ViewScene::load(&args.paths)?;
    viewer::app::run(
        scene,
        WindowOptions {
            exit_after_frames: args.exit_after_frames,
            screenshot: args.screenshot,
            play: args.play,
            size: (w as f32, h as f32),
            video_view: args.video,
        },
    )?;
    Ok(crate::exit::OK)
}

/// Runs the command.
pub fn run(args: ViewArgs) -> Result<u8> {
    run_view(args)
}
