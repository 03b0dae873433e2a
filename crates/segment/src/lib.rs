//! Grounding PAG part names on a 3D object (HOI-PAGE §3.2; docs/reference.md §4): the object is seen from 8
//! views ([`mod@views`]); a detector + SAM2 give one mask per part and view; the masks vote onto the
//! object's sampled surface points ([`mod@vote`]). Meshes that already carry named parts skip the
//! detector ([`mod@names`]).

pub mod names;
pub mod views;
pub mod vote;

pub use names::{NameMatch, labels_from_names};
pub use views::{ObjectView, reference_views, visible_points};
pub use vote::{VoteReport, nn_threshold, vote};

/// Label of points that belong to no part.
pub const UNLABELED: i32 = -1;
