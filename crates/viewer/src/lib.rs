//! Playback of 4D interactions. Today: the timeline ([`timeline::Playback`]) that the window and
//! the headless renderer share; the renderer and the egui window build on it.

pub mod timeline;

pub use timeline::Playback;
