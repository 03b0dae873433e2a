//! Label codes as in `docs/bundle.md` §1: 0..11 the PAG parts in `pag::BodyPart::ALL` order.

/// Left hand.
pub const LEFT_HAND: u8 = 0;
/// Right hand.
pub const RIGHT_HAND: u8 = 1;
/// Left arm (upper arm and forearm).
pub const LEFT_ARM: u8 = 2;
/// Right arm.
pub const RIGHT_ARM: u8 = 3;
/// Left shoulder.
pub const LEFT_SHOULDER: u8 = 4;
/// Right shoulder.
pub const RIGHT_SHOULDER: u8 = 5;
/// Left leg (thigh and shin).
pub const LEFT_LEG: u8 = 6;
/// Right leg.
pub const RIGHT_LEG: u8 = 7;
/// Left foot.
pub const LEFT_FOOT: u8 = 8;
/// Right foot.
pub const RIGHT_FOOT: u8 = 9;
/// Head (with the neck).
pub const HEAD: u8 = 10;
/// Hips (the pelvis).
pub const HIPS: u8 = 11;
/// Torso: the spine, in no PAG part.
pub const TORSO: u8 = 12;
