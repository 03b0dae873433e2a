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
        let aspect = s.size.0 as f32 / s.size.1 as f32;
        let mut cam = OrbitCamera::fixed_view(&base, v, s.views.max(1));
        cam.fit_distance(scene.bounds.0, scene.bounds.1, aspect);
        let vp = cam.view_proj(aspect);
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

/// The video camera's view-projection in the display frame: the camera at the origin looking
/// along display −z (OpenCV +z), pinhole `k` on a `w × h` image, pixel centres at integer pixel
/// coordinates (as the bundle's masks and the synthetic video use), depth 0..1 from 5 cm to
/// 200 m as the renderer wants.
pub fn video_camera_view_proj(k: &geom::PinholeCamera, w: u32, h: u32) -> glam::Mat4 {
    let (w, h) = (w as f64, h as f64);
    let (near, far) = (0.05f64, 200.0f64);
    // Window x of a point is u + 0.5 (a pixel's centre is half a pixel into it).
    let (cx, cy) = (k.cx + 0.5, k.cy + 0.5);
    let rows = [
        [2.0 * k.fx / w, 0.0, 1.0 - 2.0 * cx / w, 0.0],
        [0.0, 2.0 * k.fy / h, 2.0 * cy / h - 1.0, 0.0],
        [0.0, 0.0, far / (near - far), near * far / (near - far)],
        [0.0, 0.0, -1.0, 0.0],
    ];
    glam::Mat4::from_cols_array_2d(&rows.map(|r| r.map(|v| v as f32))).transpose()
}

/// The key colour overlays clear to: what the renderer never shades.
pub const OVERLAY_KEY: [u8; 3] = [255, 0, 255];

/// `drawn` (rendered on [`OVERLAY_KEY`]) over `video` at `opacity`: the video where nothing
/// was drawn. Both images have the same size.
pub fn composite_over(
    video: &image::RgbImage,
    drawn: &image::RgbaImage,
    opacity: f32,
) -> image::RgbImage {
    let mut out = image::RgbImage::new(video.width(), video.height());
    for (x, y, p) in out.enumerate_pixels_mut() {
        let v = video.get_pixel(x, y).0;
        let d = drawn.get_pixel(x, y).0;
        *p = if [d[0], d[1], d[2]] == OVERLAY_KEY {
            image::Rgb(v)
        } else {
            image::Rgb(std::array::from_fn(|c| {
                (v[c] as f32 * (1.0 - opacity) + d[c] as f32 * opacity).round() as u8
            }))
        };
    }
    out
}

/// Frame `t` of sequence `sequence` drawn through camera `k` over `video` at `opacity`: the one
/// overlay step of `render --overlay` and the viewer's video view.
pub fn draw_over_video(
    scene: &ViewScene,
    renderer: &mut Renderer,
    (sequence, t): (usize, usize),
    k: &geom::PinholeCamera,
    video: &image::RgbImage,
    part_colours: bool,
    opacity: f32,
) -> Result<image::RgbImage, RenderError> {
    let (w, h) = video.dimensions();
    let (g, _) = scene.geometry(sequence, t, &ViewOptions::overlay(part_colours));
    let background = renderer.background;
    renderer.background = OVERLAY_KEY.map(|c| c as f64 / 255.0);
    renderer.draw(&g, video_camera_view_proj(k, w, h), (w, h));
    renderer.background = background;
    Ok(composite_over(video, &renderer.read_image()?, opacity))
}

/// Draws sequence `sequence` of `scene` through the video camera over each video frame
/// (`frames`: frame index and image file), objects and people at `opacity`, into
/// `dir/overlay/frame_TTTTT.png`; returns the files. A frame of another size than the bundle's
/// `image_size` is an error naming it.
pub fn render_overlays(
    scene: &ViewScene,
    renderer: &mut Renderer,
    dir: &Path,
    frames: &[(usize, PathBuf)],
    sequence: usize,
    part_colours: bool,
    opacity: f32,
) -> Result<Vec<PathBuf>, RenderError> {
    let failed = |path: &Path, e: &dyn std::fmt::Display| RenderError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let [w, h] = scene.bundle.manifest.image_size;
    let odir = dir.join("overlay");
    std::fs::create_dir_all(&odir).map_err(|e| failed(&odir, &e))?;
    let mut written = Vec::new();
    for (t, path) in frames {
        let video = image::open(path)
            .map_err(|e| failed(path, &format!("cannot read the video frame: {e}")))?
            .to_rgb8();
        if video.dimensions() != (w, h) {
            return Err(failed(
                path,
                &format!(
                    "is {}×{}; the bundle's image_size is {w}×{h}",
                    video.width(),
                    video.height()
                ),
            ));
        }
        let k = scene
            .bundle
            .cameras
            .get(*t)
            .or(scene.bundle.cameras.first())
            .ok_or(RenderError::NothingDrawn)?;
        let out = draw_over_video(
            scene,
            renderer,
            (sequence, *t),
            k,
            &video,
            part_colours,
            opacity,
        )?;
        let file = odir.join(format!("frame_{t:05}.png"));
        out.save(&file).map_err(|e| failed(&file, &e))?;
        written.push(file);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_video_camera_projects_as_the_pinhole_does() {
        let k = geom::PinholeCamera {
            fx: 600.0,
            fy: 590.0,
            cx: 330.0,
            cy: 236.0,
        };
        let (w, h) = (640u32, 480u32);
        let vp = video_camera_view_proj(&k, w, h);
        for p in [
            glam::DVec3::new(0.3, -0.2, 2.5),
            glam::DVec3::new(-1.0, 0.7, 6.0),
            glam::DVec3::new(0.0, 0.0, 0.5),
        ] {
            let c = vp * crate::scene::to_display(p).extend(1.0);
            let ndc = c / c.w;
            // Window coordinates (y down), minus the half-pixel of the pixel centre.
            let u = (ndc.x + 1.0) * 0.5 * w as f32 - 0.5;
            let v = (1.0 - ndc.y) * 0.5 * h as f32 - 0.5;
            let want = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
            assert!((u as f64 - want.0).abs() < 1e-3 && (v as f64 - want.1).abs() < 1e-3);
            assert!(ndc.z > 0.0 && ndc.z < 1.0);
        }
    }
}
