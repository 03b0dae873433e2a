//! The pipeline's error: what went wrong, by kind, so that callers can branch (an interruption
//! is not a failure; a bad option is the caller's to fix; a bundle error names its file).

use std::path::PathBuf;

/// Why a stage did not finish.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A bundle, result or output folder file is missing, unreadable or invalid (names the file
    /// and the key).
    #[error(transparent)]
    Bundle(#[from] bundle::BundleError),
    /// A mesh could not be read or is unusable (names the file).
    #[error(transparent)]
    Mesh(#[from] geom::MeshError),
    /// Raw observations could not be lifted (names the file and the frame).
    #[error(transparent)]
    Lift(#[from] lift::LiftError),
    /// A scene could not be loaded for rendering, or rendering failed (no graphics adapter, an
    /// image that could not be written).
    #[error(transparent)]
    View(#[from] viewer::ViewError),
    /// An option is out of range; the message names it and what is expected.
    #[error("{0}")]
    Options(String),
    /// The bundle holds nothing this stage can work on (e.g. no observed people to align).
    #[error("{path}: {message}")]
    NothingToDo {
        /// The bundle's manifest.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// Stopped by the caller's cancel flag before anything worth keeping existed; nothing was
    /// written.
    #[error("interrupted {0}; nothing written")]
    Interrupted(&'static str),
    /// The computation itself failed (e.g. every restart diverged).
    #[error("{0}")]
    Failed(String),
    /// A file could not be written.
    #[error("{}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

impl PipelineError {
    /// True when the caller's cancel flag stopped the stage.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, PipelineError::Interrupted(_))
    }
}

/// The pipeline's result type.
pub type Result<T> = std::result::Result<T, PipelineError>;

impl From<viewer::RenderError> for PipelineError {
    fn from(e: viewer::RenderError) -> Self {
        PipelineError::View(e.into())
    }
}
