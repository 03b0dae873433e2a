//! One module per subcommand; each turns flags into library calls and results into text.

pub mod align;
pub mod batch;
pub mod bench;
pub mod bundle;
pub mod demo;
pub mod eval;
pub mod export;
pub mod lift;
pub mod optimize;
pub mod pag;
pub mod plan;
pub mod render;
pub mod segment;
pub mod synth;
pub mod view;
