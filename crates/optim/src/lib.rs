//! Optimisation of object poses for HOI-PAGE: the problem ([`problem`]), the objective's terms
//! with analytic gradients ([`terms`]), their weights and ramps ([`objective`]), rotations and
//! their tangent spaces ([`so3`]), and a hand-written Adam ([`adam`]) that steps per-frame SE(3)
//! poses through local so(3) updates ([`solver`]). A loaded bundle becomes a problem in
//! [`from_bundle`]; the authors' conformance scene in [`refscene`].
//!
//! Everything is f64: gradients are checked against finite differences at 1e-4 relative error.

pub mod adam;
pub mod components;
pub mod from_bundle;
pub mod objective;
pub mod problem;
pub mod refscene;
pub mod rotation6d;
pub mod search;
pub mod settings;
pub mod so3;
pub mod solver;
pub mod state;
pub mod terms;

pub use adam::{Adam, AdamSettings};
pub use components::{ComponentChoice, choose_per_component, interaction_components};
pub use objective::{Objective, TermWeight};
pub use problem::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Problem,
    ProblemError, Similarity,
};
pub use search::{SearchOutcome, SearchSettings, search_poses};
pub use settings::{ObjectiveSettings, SettingsError};
pub use so3::{Pose, exp, hat, log};
pub use solver::{
    InitialRotations, LossHistory, RestartResult, SolverSettings, best_restart, initial_poses,
    optimize, optimize_restarts, optimize_starts,
};
pub use state::{PoseGradient, Poses};
