//! hoipage's stages as library calls: [`optimize()`], [`lift_bundle`], [`align_bundle`],
//! [`segment()`], [`evaluate_results`] (and [`evaluate_motions`] for other systems' output), [`synthesize`], [`demo()`], [`export()`] and
//! [`render()`]. Each takes its inputs, an options struct with defaults, a [`Progress`] to report
//! to and (for long work) a cancel flag, and returns an outcome or a [`PipelineError`]; the
//! command line only turns flags into options and outcomes into text.
//!
//! Data flows one way: files → [`bundle`] (formats) → [`optim::from_bundle`] (the problem) →
//! the solver → the result folder → [`eval`](mod@eval), export and the viewer.
//!
//! ```no_run
//! use pipeline::{OptimizeOptions, Silent, optimize};
//! use std::sync::atomic::AtomicBool;
//!
//! let options = OptimizeOptions {
//!     steps: 300,
//!     ..OptimizeOptions::default()
//! };
//! let outcome = optimize("my_bundle".as_ref(), &options, &Silent, &AtomicBool::new(false))?;
//! println!("chose restart {} of {}", outcome.chosen, outcome.restarts.len());
//! # Ok::<(), pipeline::PipelineError>(())
//! ```

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod align;
pub mod bundle_new;
pub mod demo;
pub mod error;
pub mod eval;
pub mod eval_inputs;
pub mod export;
pub mod fs;
pub mod lift;
pub mod optimize;
pub mod progress;
pub mod render;
pub mod segment;
pub mod synth;

pub use align::{AlignOptions, AlignOutcome, align_bundle};
pub use demo::{DemoOptions, DemoOutcome, demo};
pub use error::{PipelineError, Result};
pub use eval::{EvalOutcome, Evaluated, evaluate_motions, evaluate_result, evaluate_results};
pub use eval_inputs::write_eval_inputs;
pub use export::{ExportFormat, ExportOptions, ExportOutcome, export};
pub use lift::{LiftOutcome, lift_bundle, lift_in_memory};
pub use optimize::{OptimizeOptions, OptimizeOutcome, Start, optimize};
pub use progress::{Progress, Silent, Task};
pub use render::{RenderOptions, RenderOutcome, render};
pub use segment::{SegmentOptions, SegmentOutcome, segment};
pub use synth::{SynthOptions, synthesize};
