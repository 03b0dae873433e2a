//! The hoipage bundle (what upstream models write) and result (what hoipage writes), as
//! specified in `docs/bundle.md`: file formats here, geometry in `geom`, the objective in `optim`.

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod axes;
pub mod body;
pub mod check;
pub mod load;
pub mod manifest;
pub mod npy;
pub mod output;
pub mod refscene;
pub mod result;
pub mod write;

pub use load::{
    BundleError, HumanObservation, InMemoryFiles, LoadOptions, LoadedBundle, LoadedHuman,
    LoadedObject, manifest_location, read_lifted_human, read_manifest, read_similarities,
};
pub use manifest::Manifest;
pub use output::{OutputKind, OutputRules};
pub use result::{ComponentEntry, ResultInfo, ResultManifest, read_result, write_result};
pub use write::AtomicDir;
