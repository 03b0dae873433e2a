//! Human bodies for hoipage: every contact and penetration term needs each person's vertices in
//! every frame, split into the PAG's 12 body parts.
//!
//! - [`model`]: skinned body models in SMPL-X's layout and their forward pass, batched;
//! - [`skeleton`]: the joint layouts hoipage knows (SMPL-X, the shipped CC0 body) and how they map;
//! - [`parts`]: the 12 PAG body parts for every vertex, from skin weights ([`code`]: their codes);
//! - [`mod@file`]: body model files and the shipped CC0 body;
//! - [`motion`]: GVHMR-style per-frame parameters and how one motion drives either body;
//! - [`clips`]: five procedural motions for synthetic scenes.
//!
//! Conventions (`docs/bodies.md`): models live in SMPL-X's canonical frame (metres, y up,
//! facing +z, +x = the body's left); motion parameters map them into the world.

pub mod clips;
pub mod code;
pub mod file;
pub mod model;
pub mod motion;
pub mod parts;
pub mod skeleton;

pub use file::Body;
pub use model::{BodyModel, BodyModelError, RestJoints, ShapedBody, rodrigues};
pub use motion::{Retarget, SmplxMotion, pose_motion};
pub use parts::{PartLabelError, part_labels, smplx_part_labels};
pub use skeleton::Skeleton;
