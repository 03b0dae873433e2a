//! The hoipage bundle (what upstream models write) and result (what hoipage writes), as
//! specified in `docs/bundle.md`: file formats only: geometry in `geom`; the solver (`optim`) builds its problem from a
//! [`LoadedBundle`] one level up and never the other way.

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod audit;
pub mod axes;
pub mod body;
pub mod check;
pub mod error;
pub mod load;
pub mod manifest;
pub use npy;
pub mod output;
pub mod result;
pub mod write;

pub use load::{
    BundleError, BundleFiles, HumanObservation, InMemoryFiles, InitialCandidates, LoadOptions,
    LoadedBundle, LoadedHuman, LoadedObject, ObjectObservation, manifest_location,
    read_lifted_human, read_manifest, read_pag, read_similarities,
};
pub use manifest::Manifest;
pub use output::{OutputKind, OutputRules};
pub use result::{
    ComponentEntry, OpenedResult, RestartRecord, ResultInfo, ResultManifest, open_result,
    read_result, write_result,
};
pub use write::{AtomicDir, OutputFile};
