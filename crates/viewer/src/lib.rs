//! Playback of 4D interactions: the timeline ([`timeline::Playback`]), what is shown
//! ([`scene::ViewScene`]), the camera ([`camera::OrbitCamera`]), a wgpu renderer that works
//! without a window ([`render::Renderer`], lavapipe on CPU-only machines), headless rendering to
//! PNG and GIF ([`headless`]), the eframe window ([`app`]) and their errors ([`error`]).

pub mod app;
pub mod camera;
pub mod error;
pub mod headless;
pub mod render;
pub mod scene;
pub mod timeline;

pub use error::{RenderError, ViewError};
pub use timeline::Playback;
