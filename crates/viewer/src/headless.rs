//! Headless rendering: PNG frames from fixed views and an animated GIF, through the same
//! renderer as the window, without a display.

use crate::camera::OrbitCamera;
use crate::render::{RenderError, Renderer};
use crate::scene::{ViewOptions, ViewScene};
use std::path::{Path, PathBuf};

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    /// Image size in pixels.
    pub size: (u32, u32),
    /// Views (view 0 from the video camera's side, the others turned evenly around).
    pub views: usize,
    /// Frames to render (all when `None`).
    pub frames: Option<Vec<usize>>,
    /// Also write `view_K.gif` per view.
    pub gif: bool,
    /// The sequence shown (index into the scene's sequences).
    pub sequence: usize,
    /// What is drawn.
    pub options: ViewOptions,
}

/// The orbit camera that frames the scene.
pub fn framing_camera(scene: &ViewScene) -> OrbitCamera {
    OrbitCamera::framing(scene.bounds.0, scene.bounds.1)
}

/// Renders `scene` into `dir` (`view_K/frame_TTTTT.png`, `view_K.gif`); returns the files.
pub fn render_to_dir(
    scene: &ViewScene,
    renderer: &mut Renderer,
    dir: &Path,
    s: &RenderSettings,
) -> Result<Vec<PathBuf>, RenderError> {
    let failed = |path: &Path, e: &dyn std::fmt::Display| RenderError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let frames: Vec<usize> = s
        .frames
        .clone()
        .unwrap_or_else(|| (0..scene.frame_count()).collect());
    let base = framing_camera(scene);
    let mut written = Vec::new();
    for v in 0..s.views.max(1) {
        let cam = OrbitCamera::fixed_view(&base, v, s.views.max(1));
        let vp = cam.view_proj(s.size.0 as f32 / s.size.1 as f32);
        let vdir = dir.join(format!("view_{v}"));
        std::fs::create_dir_all(&vdir).map_err(|e| failed(&vdir, &e))?;
        let mut gif_frames = Vec::new();
        for &t in &frames {
            let (g, _) = scene.geometry(s.sequence, t, &s.options);
            renderer.draw(&g, vp, s.size);
            let img = renderer.read_image()?;
            let path = vdir.join(format!("frame_{t:05}.png"));
            img.save(&path).map_err(|e| failed(&path, &e))?;
            written.push(path);
            if s.gif {
                gif_frames.push(img);
            }
        }
        if s.gif && !gif_frames.is_empty() {
            let path = dir.join(format!("view_{v}.gif"));
            let file = std::fs::File::create(&path).map_err(|e| failed(&path, &e))?;
            let mut enc = image::codecs::gif::GifEncoder::new_with_speed(file, 10);
            enc.set_repeat(image::codecs::gif::Repeat::Infinite)
                .map_err(|e| failed(&path, &e))?;
            let delay =
                image::Delay::from_numer_denom_ms(1000, scene.fps().max(1e-3).round() as u32);
            for img in gif_frames {
                enc.encode_frame(image::Frame::from_parts(img, 0, 0, delay))
                    .map_err(|e| failed(&path, &e))?;
            }
            written.push(path);
        }
    }
    Ok(written)
}
