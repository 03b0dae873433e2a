//! The fixed vocabulary of 12 body parts that a PAG may name.

use std::fmt;

/// Which side of the body a part is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The person's own left.
    Left,
    /// The person's own right.
    Right,
}

/// The body-part kind without its side, as the reference code reduces names ("left hand" → hand).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BodyPartKind {
    /// Hand, including fingers and palm.
    Hand,
    /// Arm between shoulder and wrist.
    Arm,
    /// Shoulder.
    Shoulder,
    /// Leg between hip and ankle.
    Leg,
    /// Foot.
    Foot,
    /// Head and neck.
    Head,
    /// Pelvis and buttocks.
    Hips,
}

/// One of the 12 body parts of the paper's vocabulary (HOI-PAGE §3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BodyPart {
    /// "left hand"
    LeftHand,
    /// "right hand"
    RightHand,
    /// "left arm"
    LeftArm,
    /// "right arm"
    RightArm,
    /// "left shoulder"
    LeftShoulder,
    /// "right shoulder"
    RightShoulder,
    /// "left leg"
    LeftLeg,
    /// "right leg"
    RightLeg,
    /// "left foot"
    LeftFoot,
    /// "right foot"
    RightFoot,
    /// "head"
    Head,
    /// "hips"
    Hips,
}

impl BodyPart {
    /// All 12 parts in the canonical order; a part's index here is its label code in bundles.
    pub const ALL: [BodyPart; 12] = [
        BodyPart::LeftHand,
        BodyPart::RightHand,
        BodyPart::LeftArm,
        BodyPart::RightArm,
        BodyPart::LeftShoulder,
        BodyPart::RightShoulder,
        BodyPart::LeftLeg,
        BodyPart::RightLeg,
        BodyPart::LeftFoot,
        BodyPart::RightFoot,
        BodyPart::Head,
        BodyPart::Hips,
    ];

    /// The exact name used in PAG files ("left hand").
    pub fn name(self) -> &'static str {
        match self {
            BodyPart::LeftHand => "left hand",
            BodyPart::RightHand => "right hand",
            BodyPart::LeftArm => "left arm",
            BodyPart::RightArm => "right arm",
            BodyPart::LeftShoulder => "left shoulder",
            BodyPart::RightShoulder => "right shoulder",
            BodyPart::LeftLeg => "left leg",
            BodyPart::RightLeg => "right leg",
            BodyPart::LeftFoot => "left foot",
            BodyPart::RightFoot => "right foot",
            BodyPart::Head => "head",
            BodyPart::Hips => "hips",
        }
    }

    /// Label code of this part in bundle files: its index in [`BodyPart::ALL`].
    pub fn code(self) -> u8 {
        BodyPart::ALL
            .iter()
            .position(|&p| p == self)
            .expect("every part is in ALL") as u8
    }

    /// The part with a label code, if the code is one of the 12.
    pub fn from_code(code: u8) -> Option<BodyPart> {
        BodyPart::ALL.get(code as usize).copied()
    }

    /// Parses an exact vocabulary name ("left hand"); see [`crate::repair`] for synonyms.
    pub fn from_name(name: &str) -> Option<BodyPart> {
        BodyPart::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The side, or `None` for head and hips.
    pub fn side(self) -> Option<Side> {
        use BodyPart::*;
        match self {
            LeftHand | LeftArm | LeftShoulder | LeftLeg | LeftFoot => Some(Side::Left),
            RightHand | RightArm | RightShoulder | RightLeg | RightFoot => Some(Side::Right),
            Head | Hips => None,
        }
    }

    /// The kind without the side.
    pub fn kind(self) -> BodyPartKind {
        use BodyPart::*;
        match self {
            LeftHand | RightHand => BodyPartKind::Hand,
            LeftArm | RightArm => BodyPartKind::Arm,
            LeftShoulder | RightShoulder => BodyPartKind::Shoulder,
            LeftLeg | RightLeg => BodyPartKind::Leg,
            LeftFoot | RightFoot => BodyPartKind::Foot,
            Head => BodyPartKind::Head,
            Hips => BodyPartKind::Hips,
        }
    }

    /// The same kind on the other side (head and hips map to themselves).
    pub fn mirrored(self) -> BodyPart {
        BodyPart::from_kind(self.kind(), self.side().map(Side::other))
    }

    /// Builds a part from kind and side; a side given for head or hips is ignored, and a missing
    /// side for a sided kind gives the left one (callers check [`BodyPartKind::is_sided`] first).
    pub fn from_kind(kind: BodyPartKind, side: Option<Side>) -> BodyPart {
        use BodyPart::*;
        let left = side != Some(Side::Right);
        match kind {
            BodyPartKind::Hand => {
                if left {
                    LeftHand
                } else {
                    RightHand
                }
            }
            BodyPartKind::Arm => {
                if left {
                    LeftArm
                } else {
                    RightArm
                }
            }
            BodyPartKind::Shoulder => {
                if left {
                    LeftShoulder
                } else {
                    RightShoulder
                }
            }
            BodyPartKind::Leg => {
                if left {
                    LeftLeg
                } else {
                    RightLeg
                }
            }
            BodyPartKind::Foot => {
                if left {
                    LeftFoot
                } else {
                    RightFoot
                }
            }
            BodyPartKind::Head => Head,
            BodyPartKind::Hips => Hips,
        }
    }

    /// The vocabulary as one comma-separated list, for messages.
    pub fn vocabulary() -> String {
        BodyPart::ALL.map(BodyPart::name).join(", ")
    }
}

impl BodyPartKind {
    /// Whether the kind exists on both sides (all but head and hips).
    pub fn is_sided(self) -> bool {
        !matches!(self, BodyPartKind::Head | BodyPartKind::Hips)
    }

    /// Whether contact distances for this kind are averaged over the part's vertices (hands and
    /// feet wrap around what they hold) rather than taken at the closest vertex.
    pub fn contact_uses_mean(self) -> bool {
        matches!(self, BodyPartKind::Hand | BodyPartKind::Foot)
    }
}

impl Side {
    /// The opposite side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

impl fmt::Display for BodyPart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_codes_and_mirrors_round_trip() {
        for (i, p) in BodyPart::ALL.into_iter().enumerate() {
            assert_eq!(p.code() as usize, i);
            assert_eq!(BodyPart::from_code(i as u8), Some(p));
            assert_eq!(BodyPart::from_name(p.name()), Some(p));
            assert_eq!(p.mirrored().mirrored(), p);
            assert_eq!(BodyPart::from_kind(p.kind(), p.side()), p);
        }
        assert_eq!(BodyPart::from_code(12), None);
        assert_eq!(BodyPart::LeftHand.mirrored(), BodyPart::RightHand);
        assert_eq!(BodyPart::Hips.mirrored(), BodyPart::Hips);
        assert_eq!(BodyPart::from_name("Left Hand"), None);
    }
}
