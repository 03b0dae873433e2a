//! The window: the renderer's image in the middle (orbit with the left button, pan with the
//! right or with Shift, zoom with the wheel), the timeline at the bottom, the PAG, toggles,
//! contact distances and loss curves on the right. Keyboard shortcuts are listed under "Help".

use crate::camera::OrbitCamera;
use crate::render::Renderer;
use crate::scene::{ViewOptions, ViewScene};
use crate::timeline::Playback;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// How the window runs.
#[derive(Debug, Clone, Default)]
pub struct WindowOptions {
    /// Close by itself after this many frames (for tests and scripts).
    pub exit_after_frames: Option<u64>,
    /// Save a screenshot of the last frame here before closing.
    pub screenshot: Option<PathBuf>,
    /// Start playing.
    pub play: bool,
    /// Window size.
    pub size: (f32, f32),
    /// Start looking through the video camera, over the bundle's video frames.
    pub video_view: bool,
}

/// Keyboard shortcuts, shown in the help.
pub const SHORTCUTS: [(&str, &str); 12] = [
    ("Space", "play / pause"),
    ("← / →", "previous / next frame"),
    ("Home / End", "first / last frame"),
    ("L", "loop on / off"),
    ("+ / −", "faster / slower"),
    ("C", "part colours"),
    ("O", "observed points"),
    ("P", "penetration highlight"),
    ("E", "contact edges"),
    ("Tab", "next result"),
    ("R", "reset the camera"),
    ("V", "through the video camera, over the video"),
];

/// The viewer application.
pub struct ViewerApp {
    scene: ViewScene,
    playback: Playback,
    camera: OrbitCamera,
    options: ViewOptions,
    sequence: usize,
    renderer: Option<Renderer>,
    texture: Option<(egui::TextureId, (u32, u32))>,
    window: WindowOptions,
    frames_drawn: u64,
    /// Looking through the video camera over the video frames.
    video_view: bool,
    /// The last video frame read (frame index, image), and the composite's texture.
    video_frame: Option<(usize, image::RgbImage)>,
    video_texture: Option<egui::TextureHandle>,
    last: Instant,
    fps: f64,
    screenshot_state: Arc<Mutex<Option<bool>>>,
}

impl ViewerApp {
    /// The app for `scene`, on the window's wgpu device.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        scene: ViewScene,
        window: WindowOptions,
    ) -> ViewerApp {
        let renderer = cc.wgpu_render_state.as_ref().map(|rs| {
            let info = rs.adapter.get_info();
            Renderer::with_device(
                rs.device.clone(),
                rs.queue.clone(),
                format!("{:?} {:?} '{}'", info.backend, info.device_type, info.name),
            )
        });
        if let Some(r) = &renderer {
            eprintln!("viewer: rendering on {}", r.adapter);
        }
        let mut playback = Playback::new(scene.frame_count(), scene.fps());
        playback.playing = window.play;
        let camera = OrbitCamera::framing(scene.bounds.0, scene.bounds.1);
        let video_view = window.video_view && scene.bundle.manifest.video.is_some();
        ViewerApp {
            scene,
            playback,
            camera,
            options: ViewOptions::default(),
            sequence: 0,
            renderer,
            texture: None,
            window,
            frames_drawn: 0,
            video_view,
            video_frame: None,
            video_texture: None,
            last: Instant::now(),
            fps: 0.0,
            screenshot_state: Arc::new(Mutex::new(None)),
        }
    }

    fn keys(&mut self, ctx: &egui::Context) {
        use egui::Key;
        ctx.input(|i| {
            if i.key_pressed(Key::Space) {
                self.playback.toggle();
            }
            if i.key_pressed(Key::ArrowRight) {
                self.playback.step(1);
            }
            if i.key_pressed(Key::ArrowLeft) {
                self.playback.step(-1);
            }
            if i.key_pressed(Key::Home) {
                self.playback.seek(0);
            }
            if i.key_pressed(Key::End) {
                self.playback.seek(self.playback.frame_count() - 1);
            }
            if i.key_pressed(Key::L) {
                self.playback.looping = !self.playback.looping;
            }
            if i.key_pressed(Key::Plus) || i.key_pressed(Key::Equals) {
                self.playback.speed = (self.playback.speed * 2.0).min(8.0);
            }
            if i.key_pressed(Key::Minus) {
                self.playback.speed = (self.playback.speed / 2.0).max(0.125);
            }
            if i.key_pressed(Key::C) {
                self.options.part_colours = !self.options.part_colours;
            }
            if i.key_pressed(Key::O) {
                self.options.observed = !self.options.observed;
            }
            if i.key_pressed(Key::P) {
                self.options.penetration = !self.options.penetration;
            }
            if i.key_pressed(Key::E) {
                self.options.contacts = !self.options.contacts;
            }
            if i.key_pressed(Key::Tab) {
                self.sequence = (self.sequence + 1) % self.scene.sequences.len();
            }
            if i.key_pressed(Key::R) {
                self.camera = OrbitCamera::framing(self.scene.bounds.0, self.scene.bounds.1);
            }
            if i.key_pressed(Key::V) && self.scene.bundle.manifest.video.is_some() {
                self.video_view = !self.video_view;
            }
        });
    }

    fn side_panel(&mut self, ui: &mut egui::Ui, readings: &[crate::scene::ContactReading]) {
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.heading("Show");
            if self.scene.sequences.len() > 1 {
                egui::ComboBox::from_label("result")
                    .selected_text(self.scene.sequences[self.sequence].label.clone())
                    .show_ui(ui, |ui| {
                        for (k, s) in self.scene.sequences.iter().enumerate() {
                            ui.selectable_value(&mut self.sequence, k, s.label.clone());
                        }
                    });
            } else {
                ui.label(format!("result: {}", self.scene.sequences[0].label));
            }
            ui.checkbox(&mut self.options.part_colours, "part colours (C)");
            ui.checkbox(&mut self.options.observed, "observed points (O)");
            ui.checkbox(&mut self.options.frustum, "camera frustum");
            ui.checkbox(
                &mut self.options.penetration,
                "penetrating vertices in red (P)",
            );
            ui.checkbox(&mut self.options.contacts, "contact edges (E)");
            ui.checkbox(&mut self.options.grid, "ground grid");
            ui.add_enabled(
                self.scene.bundle.manifest.video.is_some(),
                egui::Checkbox::new(&mut self.video_view, "through the video camera (V)"),
            )
            .on_disabled_hover_text("the bundle names no video frames (its \"video\" key)");
            ui.separator();
            ui.heading("Contacts (this frame)");
            for r in readings {
                let colour = if r.distance < 0.03 {
                    egui::Color32::from_rgb(240, 210, 40)
                } else {
                    egui::Color32::from_rgb(240, 80, 200)
                };
                ui.colored_label(colour, format!("{:.1} cm  {}", r.distance * 100.0, r.name));
            }
            ui.separator();
            ui.heading("Part affordance graph");
            for l in &self.scene.pag_lines {
                ui.label(l);
            }
            let curves = &self.scene.sequences[self.sequence].curves;
            if !curves.is_empty() {
                ui.separator();
                ui.heading("Loss (log scale)");
                for (name, values) in curves {
                    ui.label(name);
                    loss_curve(ui, values);
                }
            }
            ui.separator();
            ui.collapsing("Help", |ui| {
                ui.label("Left drag: orbit · right drag or Shift+drag: pan · wheel: zoom");
                for (k, what) in SHORTCUTS {
                    ui.label(format!("{k}: {what}"));
                }
            });
        });
    }
}

/// A small line plot of `values` (log10).
fn loss_curve(ui: &mut egui::Ui, values: &[f64]) {
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(ui.available_width().min(260.0), 48.0),
        egui::Sense::hover(),
    );
    let logs: Vec<f64> = values.iter().map(|v| v.max(1e-12).log10()).collect();
    let (lo, hi) = logs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = (hi - lo).max(1e-9);
    let n = logs.len().max(2) as f32 - 1.0;
    let pts: Vec<egui::Pos2> = logs
        .iter()
        .enumerate()
        .map(|(i, v)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / n,
                rect.bottom() - rect.height() * ((v - lo) / span) as f32,
            )
        })
        .collect();
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_gray(28));
    painter.add(egui::Shape::line(
        pts,
        egui::Stroke::new(1.5, egui::Color32::from_rgb(120, 180, 255)),
    ));
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let now = Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        if dt > 0.0 {
            self.fps = 0.9 * self.fps + 0.1 / dt;
        }
        self.keys(&ctx);
        self.playback.advance(dt.min(0.25));
        let t = self.playback.frame();
        let (geometry, readings) = self.scene.geometry(self.sequence, t, &self.options);

        egui::Panel::bottom("timeline").show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui
                    .button(if self.playback.playing {
                        "Pause"
                    } else {
                        "Play"
                    })
                    .clicked()
                {
                    self.playback.toggle();
                }
                if ui.button("<").on_hover_text("previous frame (←)").clicked() {
                    self.playback.step(-1);
                }
                if ui.button(">").on_hover_text("next frame (→)").clicked() {
                    self.playback.step(1);
                }
                let mut f = t;
                let n = self.playback.frame_count() - 1;
                if ui
                    .add(egui::Slider::new(&mut f, 0..=n).text("frame"))
                    .changed()
                {
                    self.playback.seek(f);
                }
                ui.add(
                    egui::Slider::new(&mut self.playback.speed, 0.125..=8.0)
                        .logarithmic(true)
                        .text("speed"),
                );
                ui.checkbox(&mut self.playback.looping, "loop");
                ui.label(format!(
                    "{:.1} s · {:.0} fps",
                    self.playback.time(),
                    self.fps
                ));
            });
        });
        egui::Panel::right("side")
            .default_size(300.0)
            .show(ui, |ui| {
                self.side_panel(ui, &readings);
            });
        egui::CentralPanel::default().show(ui, |ui| {
            let avail = ui.available_size();
            let size = (avail.x.max(16.0) as u32, avail.y.max(16.0) as u32);
            let (rect, response) = ui.allocate_exact_size(avail, egui::Sense::click_and_drag());
            // camera input
            let shift = ui.input(|i| i.modifiers.shift);
            if response.dragged_by(egui::PointerButton::Primary) && !shift {
                let d = response.drag_delta();
                self.camera.orbit(-d.x * 0.008, d.y * 0.008);
            }
            if response.dragged_by(egui::PointerButton::Secondary) || (shift && response.dragged())
            {
                let d = response.drag_delta();
                self.camera
                    .pan(d.x / rect.width().max(1.0), d.y / rect.height().max(1.0));
            }
            if response.hovered() {
                let scroll = ui.input(|i| i.smooth_scroll_delta.y);
                if scroll != 0.0 {
                    self.camera.zoom((-scroll * 0.002).exp());
                }
            }
            if self.video_view
                && let Some(r) = &mut self.renderer
            {
                match video_composite(
                    &self.scene,
                    r,
                    (self.sequence, t),
                    self.options.part_colours,
                    &mut self.video_frame,
                ) {
                    Ok(img) => {
                        let size = [img.width() as usize, img.height() as usize];
                        let colour = egui::ColorImage::from_rgb(size, img.as_raw());
                        let tex = match &mut self.video_texture {
                            Some(tex) => {
                                tex.set(colour, egui::TextureOptions::LINEAR);
                                tex.clone()
                            }
                            None => {
                                let tex = ui.ctx().load_texture(
                                    "video",
                                    colour,
                                    egui::TextureOptions::LINEAR,
                                );
                                self.video_texture = Some(tex.clone());
                                tex
                            }
                        };
                        // Letterboxed at the video's aspect.
                        let aspect = size[0] as f32 / size[1] as f32;
                        let (w, h) = if rect.width() / rect.height().max(1.0) > aspect {
                            (rect.height() * aspect, rect.height())
                        } else {
                            (rect.width(), rect.width() / aspect)
                        };
                        let shown = egui::Rect::from_center_size(rect.center(), egui::vec2(w, h));
                        ui.painter().image(
                            tex.id(),
                            shown,
                            egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                            egui::Color32::WHITE,
                        );
                    }
                    Err(e) => {
                        ui.painter().text(
                            rect.center(),
                            egui::Align2::CENTER_CENTER,
                            e,
                            egui::FontId::proportional(14.0),
                            egui::Color32::WHITE,
                        );
                    }
                }
                return;
            }
            match (&mut self.renderer, frame.wgpu_render_state()) {
                (Some(r), Some(rs)) => {
                    let vp = self.camera.view_proj(size.0 as f32 / size.1 as f32);
                    r.draw(&geometry, vp, size);
                    if let Some(tex) = r.texture() {
                        let view = tex.create_view(&Default::default());
                        let mut egui_renderer = rs.renderer.write();
                        let id = match self.texture {
                            Some((id, s)) if s == size => {
                                egui_renderer.update_egui_texture_from_wgpu_texture(
                                    &rs.device,
                                    &view,
                                    wgpu::FilterMode::Linear,
                                    id,
                                );
                                id
                            }
                            Some((id, _)) => {
                                egui_renderer.update_egui_texture_from_wgpu_texture(
                                    &rs.device,
                                    &view,
                                    wgpu::FilterMode::Linear,
                                    id,
                                );
                                id
                            }
                            None => egui_renderer.register_native_texture(
                                &rs.device,
                                &view,
                                wgpu::FilterMode::Linear,
                            ),
                        };
                        self.texture = Some((id, size));
                        ui.painter().image(
                            id,
                            rect,
                            egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                            egui::Color32::WHITE,
                        );
                    }
                }
                _ => {
                    ui.painter().text(
                        rect.center(),
                        egui::Align2::CENTER_CENTER,
                        "no wgpu renderer",
                        egui::FontId::proportional(16.0),
                        egui::Color32::WHITE,
                    );
                }
            }
        });

        self.frames_drawn += 1;
        ctx.request_repaint();
        if let Some(n) = self.window.exit_after_frames
            && self.frames_drawn >= n
        {
            let mut state = self.screenshot_state.lock().expect("not poisoned");
            match (&self.window.screenshot, *state) {
                (Some(path), None) => {
                    *state = Some(false);
                    let path = path.clone();
                    let done = self.screenshot_state.clone();
                    ctx.request_screenshot(move |img| {
                        let [w, h] = img.size;
                        let bytes: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
                        if let Some(buf) = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
                            && let Err(e) = buf.save(&path)
                        {
                            eprintln!("viewer: cannot save {}: {e}", path.display());
                        }
                        *done.lock().expect("not poisoned") = Some(true);
                    });
                }
                (Some(_), Some(false)) => {} // waiting for the screenshot
                _ => {
                    eprintln!("viewer: {} frames drawn, closing", self.frames_drawn);
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
        }
    }
}

/// Frame `t` of the fit drawn through the video camera over the video frame (read once per
/// frame change), as `hoipage render --overlay` draws it; a message when it cannot be shown.
fn video_composite(
    scene: &ViewScene,
    r: &mut Renderer,
    (sequence, t): (usize, usize),
    part_colours: bool,
    cached: &mut Option<(usize, image::RgbImage)>,
) -> Result<image::RgbImage, String> {
    let video = scene
        .bundle
        .manifest
        .video
        .as_ref()
        .ok_or("the bundle names no video frames")?;
    if cached.as_ref().is_none_or(|(f, _)| *f != t) {
        let path = bundle::check::frame_path(&scene.bundle.dir, &video.frames, t);
        let img = image::open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .to_rgb8();
        *cached = Some((t, img));
    }
    let (_, frame) = cached.as_ref().expect("just read");
    let [w, h] = scene.bundle.manifest.image_size;
    if frame.dimensions() != (w, h) {
        return Err(format!(
            "the video frame is {}×{}; the bundle's image_size is {w}×{h}",
            frame.width(),
            frame.height()
        ));
    }
    let k = scene
        .bundle
        .cameras
        .get(t)
        .or(scene.bundle.cameras.first())
        .ok_or("the bundle has no camera")?;
    crate::headless::draw_over_video(scene, r, (sequence, t), k, frame, part_colours, 0.6)
        .map_err(|e| e.to_string())
}

/// Opens the window and runs until it is closed.
pub fn run(scene: ViewScene, window: WindowOptions) -> Result<(), crate::ViewError> {
    let size = if window.size.0 > 0.0 {
        window.size
    } else {
        (1280.0, 720.0)
    };
    let title = format!(
        "hoipage · {}",
        scene.bundle.manifest.name.clone().unwrap_or_else(|| scene
            .bundle
            .dir
            .display()
            .to_string())
    );
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([size.0, size.1])
            .with_title(title.clone()),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        &title,
        options,
        Box::new(move |cc| Ok(Box::new(ViewerApp::new(cc, scene, window)))),
    )
    .map_err(|e| crate::ViewError::Window(e.to_string()))
}
