//! Optimisation of object poses for HOI-PAGE: the problem ([`problem`]), the objective's terms
//! with analytic gradients ([`terms`]), their weights and ramps ([`objective`]), rotations and
//! their tangent spaces ([`so3`]), and a hand-written Adam ([`adam`]) that steps per-frame SE(3)
//! poses through local so(3) updates ([`solver`]). A loaded bundle becomes a problem in
//! [`from_bundle`]; the authors' conformance scene in [`refscene`].
//!
//! Everything is f64: gradients are checked against finite differences at 1e-4 relative error.
//!
//! ```no_run
//! use optim::{IndexSettings, Objective, ObjectiveSettings, SolverSettings};
//! use std::sync::atomic::AtomicBool;
//!
//! // Files → bundle → problem → solver: fit a loaded bundle from its own initial rotations.
//! let bundle = bundle::LoadedBundle::load("my_bundle".as_ref(), &Default::default())?;
//! let problem = optim::from_bundle::problem(&bundle, IndexSettings::default())?;
//! let inits = optim::from_bundle::initial_rotations(&bundle, &[0.0, 90.0, 180.0, 270.0])?;
//! let starts = inits
//!     .rotations
//!     .iter()
//!     .map(|r| optim::initial_poses(&problem, r))
//!     .collect();
//! let objective = Objective::standard(ObjectiveSettings::default());
//! let results = optim::optimize_starts(
//!     &problem,
//!     &objective,
//!     starts,
//!     &SolverSettings::default(),
//!     &AtomicBool::new(false),
//!     &|_, _, _| {},
//! );
//! let best = optim::best_restart(&results).expect("a finite restart");
//! println!("restart {best}: loss {}", results[best].final_evaluation.total);
//! # Ok::<(), bundle::BundleError>(())
//! ```

pub mod adam;
pub mod components;
pub mod from_bundle;
pub mod objective;
pub mod problem;
pub mod refscene;
pub mod rotation6d;
pub mod search;
pub mod settings;
pub mod silhouette;
pub mod so3;
pub mod solver;
pub mod state;
pub mod terms;

pub use adam::{Adam, AdamSettings};
pub use components::{Combination, ComponentChoice, choose_per_component, interaction_components};
pub use objective::{ContactReuse, Objective, TermWeight};
pub use problem::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Problem,
    ProblemError, Similarity,
};
pub use search::{SearchOutcome, SearchSettings, search_poses};
pub use settings::{ObjectiveSettings, SettingsError};
pub use so3::{Pose, exp, hat, log};
pub use solver::{
    CoarseBudgets, InitialRotations, LossHistory, MAX_OBSERVATION_OFFSET, RestartResult, Screening,
    SolverSettings, UprightFrame, best_restart, initial_poses, optimize, optimize_restarts,
    optimize_starts, upright,
};
pub use state::{
    ObservationCorrection, ObservationCorrections, PoseGradient, Poses, zero_corrections,
};
