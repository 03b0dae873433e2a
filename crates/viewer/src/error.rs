//! The viewer's errors: what could not be loaded, drawn or written, with the file when there is
//! one, so callers can tell a bad input from a machine without a graphics adapter.

use std::path::PathBuf;

/// Why a scene could not be loaded or shown.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A bundle or result that does not load.
    #[error(transparent)]
    Bundle(#[from] bundle::BundleError),
    /// A bundle whose objects, people and edges do not make a problem.
    #[error(transparent)]
    Problem(#[from] optim::ProblemError),
    /// Results of different bundles given together.
    #[error(
        "{}: its bundle is {}, the first one's is {}; show results of one bundle together",
        path.display(), bundle.display(), first.display()
    )]
    MixedBundles {
        /// The path given.
        path: PathBuf,
        /// Its bundle's manifest.
        bundle: PathBuf,
        /// The first path's bundle manifest.
        first: PathBuf,
    },
    /// No path given.
    #[error("nothing to show: give a result folder or a bundle")]
    NothingToShow,
    /// A bundle without ground truth and no result.
    #[error(
        "{}: a bundle without \"ground_truth\" has no poses to show; give a result folder",
        .0.display()
    )]
    NoPoses(PathBuf),
    /// Drawing failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The window could not be opened or failed while running.
    #[error("the window failed: {0}")]
    Window(String),
}

/// Why rendering could not start or an image could not be read back or written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RenderError {
    /// No adapter at all (no GPU and no software Vulkan).
    #[error("no graphics adapter (install mesa-vulkan-drivers for a CPU one): {0}")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("cannot open the adapter: {0}")]
    Device(String),
    /// An image was asked for before anything was drawn.
    #[error("nothing drawn yet")]
    NothingDrawn,
    /// Waiting for or reading back from the device failed.
    #[error("{0}")]
    ReadBack(String),
    /// An image or folder could not be written.
    #[error("{}: {message}", path.display())]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}
