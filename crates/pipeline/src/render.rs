//! PNG frames (and GIFs) of a result from fixed views, without a display: the viewer's
//! renderer on the software Vulkan adapter when there is no GPU.

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::Progress;
use std::path::{Path, PathBuf};
use viewer::headless::{RenderSettings, render_to_dir};
use viewer::render::Renderer;
use viewer::scene::{ViewOptions, ViewScene};

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Image size in pixels.
    pub size: (u32, u32),
    /// Fixed views (view 0 from the video camera's side, the others evenly around).
    pub views: usize,
    /// Only these frames [default: all].
    pub frames: Option<Vec<usize>>,
    /// Also write an animated GIF per view.
    pub gif: bool,
    /// Show the bundle's ground truth instead of the result.
    pub ground_truth: bool,
    /// Colour objects and people by part.
    pub part_colours: bool,
    /// Replace an earlier render folder at the output.
    pub force: bool,
    /// Draw over the bundle's video frames through the video camera instead of from fixed
    /// views.
    pub overlay: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            size: (640, 480),
            views: 1,
            frames: None,
            gif: false,
            ground_truth: false,
            part_colours: true,
            force: false,
            overlay: false,
        }
    }
}

/// What [`render`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOutcome {
    /// The render folder, in place.
    pub dir: PathBuf,
    /// The files in it.
    pub files: Vec<PathBuf>,
    /// The adapter that drew them (e.g. lavapipe).
    pub adapter: String,
}

/// Renders the result (or bundle with ground truth) at `path` into the new folder `output`.
pub fn render(
    path: &Path,
    output: &Path,
    options: &RenderOptions,
    progress: &dyn Progress,
) -> Result<RenderOutcome> {
    let (w, h) = options.size;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(PipelineError::Options(format!(
            "--size {w}x{h}: each side must be 1..8192"
        )));
    }
    let out = open_output(
        output,
        bundle::OutputKind::Render,
        options.force,
        &[path.to_path_buf()],
        progress,
    )?;
    let scene = ViewScene::load(&[path.to_path_buf()])?;
    let sequence = if options.ground_truth {
        scene
            .sequences
            .iter()
            .position(|s| s.label == "ground truth")
            .ok_or_else(|| PipelineError::NothingToDo {
                path: path.to_path_buf(),
                message: "no ground truth to show".into(),
            })?
    } else {
        0
    };
    if let Some(bad) = options
        .frames
        .iter()
        .flatten()
        .find(|&&f| f >= scene.frame_count())
    {
        return Err(PipelineError::Options(format!(
            "--frames {bad}: the sequence has {} frames",
            scene.frame_count()
        )));
    }
    let video_frames = if options.overlay {
        let Some(video) = &scene.bundle.manifest.video else {
            return Err(PipelineError::NothingToDo {
                path: path.to_path_buf(),
                message: "the bundle names no video frames to draw over (\"video\": {\"frames\": \"video/frame_{frame:05}.png\"}, docs/bundle.md §2)".into(),
            });
        };
        let frames: Vec<usize> = options
            .frames
            .clone()
            .filter(|f| !f.is_empty())
            .unwrap_or_else(|| (0..scene.frame_count()).collect());
        Some(
            frames
                .into_iter()
                .map(|t| {
                    (
                        t,
                        lift::images::frame_path(&scene.bundle.dir, &video.frames, t),
                    )
                })
                .collect::<Vec<_>>(),
        )
    } else {
        None
    };
    let mut renderer = Renderer::headless()?;
    if let Some(frames) = video_frames {
        let files = viewer::headless::render_overlays(
            &scene,
            &mut renderer,
            out.root(),
            &frames,
            sequence,
            options.part_colours,
            0.6,
        )?;
        let dir = out.commit()?;
        return Ok(RenderOutcome {
            dir,
            files,
            adapter: renderer.adapter.to_string(),
        });
    }
    let settings = RenderSettings {
        size: options.size,
        views: options.views,
        frames: options.frames.clone().filter(|f| !f.is_empty()),
        gif: options.gif,
        sequence,
        options: ViewOptions {
            part_colours: options.part_colours,
            ..Default::default()
        },
    };
    let files = render_to_dir(&scene, &mut renderer, out.root(), &settings)?;
    let dir = out.commit()?;
    Ok(RenderOutcome {
        dir,
        files,
        adapter: renderer.adapter.to_string(),
    })
}
