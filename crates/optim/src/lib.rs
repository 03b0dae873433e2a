//! Optimisation of object poses for HOI-PAGE: rotations and their tangent spaces ([`so3`]) and a
//! hand-written Adam ([`adam`]) that steps per-frame SE(3) poses through local so(3) updates.
//!
//! Everything is f64: gradients are checked against finite differences at 1e-4 relative error,
//! and the objective sums many small squared distances.

pub mod adam;
pub mod so3;

pub use adam::{Adam, AdamSettings};
pub use so3::{Pose, exp, hat, log};
