//! The joint layouts hoipage knows: SMPL-X's 55 joints and the shipped body's 53 (MakeHuman's
//! `game_engine` rig), their names, which PAG part each joint's weight belongs to, and how an
//! SMPL-X joint maps to the shipped body's.

use crate::code;

/// A known joint layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skeleton {
    /// SMPL-X: 55 joints in `smplx`'s `JOINT_NAMES` order (docs/bodies.md §2).
    Smplx,
    /// The shipped CC0 body: 53 joints of MakeHuman's `game_engine` rig, `Root` first.
    HoipageBody,
}

/// SMPL-X's joint names, index = joint.
pub const SMPLX_JOINT_NAMES: [&str; 55] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "jaw",
    "left_eye_smplhf",
    "right_eye_smplhf",
    "left_index1",
    "left_index2",
    "left_index3",
    "left_middle1",
    "left_middle2",
    "left_middle3",
    "left_pinky1",
    "left_pinky2",
    "left_pinky3",
    "left_ring1",
    "left_ring2",
    "left_ring3",
    "left_thumb1",
    "left_thumb2",
    "left_thumb3",
    "right_index1",
    "right_index2",
    "right_index3",
    "right_middle1",
    "right_middle2",
    "right_middle3",
    "right_pinky1",
    "right_pinky2",
    "right_pinky3",
    "right_ring1",
    "right_ring2",
    "right_ring3",
    "right_thumb1",
    "right_thumb2",
    "right_thumb3",
];

/// The shipped body's joint names, index = joint (the order `tools/export_body.py` writes).
pub const HOIPAGE_BODY_JOINT_NAMES: [&str; 53] = [
    "Root",
    "pelvis",
    "spine_01",
    "spine_02",
    "spine_03",
    "clavicle_l",
    "upperarm_l",
    "lowerarm_l",
    "hand_l",
    "index_01_l",
    "index_02_l",
    "index_03_l",
    "middle_01_l",
    "middle_02_l",
    "middle_03_l",
    "pinky_01_l",
    "pinky_02_l",
    "pinky_03_l",
    "ring_01_l",
    "ring_02_l",
    "ring_03_l",
    "thumb_01_l",
    "thumb_02_l",
    "thumb_03_l",
    "clavicle_r",
    "upperarm_r",
    "lowerarm_r",
    "hand_r",
    "index_01_r",
    "index_02_r",
    "index_03_r",
    "middle_01_r",
    "middle_02_r",
    "middle_03_r",
    "pinky_01_r",
    "pinky_02_r",
    "pinky_03_r",
    "ring_01_r",
    "ring_02_r",
    "ring_03_r",
    "thumb_01_r",
    "thumb_02_r",
    "thumb_03_r",
    "neck_01",
    "head",
    "thigh_l",
    "calf_l",
    "foot_l",
    "ball_l",
    "thigh_r",
    "calf_r",
    "foot_r",
    "ball_r",
];

/// The shipped body's parents, index = joint.
pub const HOIPAGE_BODY_PARENTS: [i64; 53] = [
    -1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 8, 12, 13, 8, 15, 16, 8, 18, 19, 8, 21, 22, 4, 24, 25,
    26, 27, 28, 29, 27, 31, 32, 27, 34, 35, 27, 37, 38, 27, 40, 41, 4, 43, 1, 45, 46, 47, 1, 49,
    50, 51,
];

/// SMPL-X's parents, index = joint.
pub const SMPLX_PARENTS: [i64; 55] = [
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25,
    26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49,
    50, 21, 52, 53,
];

impl Skeleton {
    /// Its name in messages and in the bundle (`"smplx"`, `"hoipage-body"`).
    pub fn name(self) -> &'static str {
        match self {
            Skeleton::Smplx => "smplx",
            Skeleton::HoipageBody => "hoipage-body",
        }
    }

    /// Joint names, index = joint.
    pub fn joint_names(self) -> &'static [&'static str] {
        match self {
            Skeleton::Smplx => &SMPLX_JOINT_NAMES,
            Skeleton::HoipageBody => &HOIPAGE_BODY_JOINT_NAMES,
        }
    }

    /// Parents, index = joint (−1 at the root).
    pub fn parents(self) -> &'static [i64] {
        match self {
            Skeleton::Smplx => &SMPLX_PARENTS,
            Skeleton::HoipageBody => &HOIPAGE_BODY_PARENTS,
        }
    }

    /// The part code (`parts::code`) that joint `j`'s skin weight counts for.
    pub fn joint_part(self, j: usize) -> u8 {
        let name = self.joint_names()[j];
        let left = match self {
            Skeleton::Smplx => name.starts_with("left_"),
            Skeleton::HoipageBody => name.ends_with("_l"),
        };
        let side = |l: u8, r: u8| if left { l } else { r };
        let finger = ["index", "middle", "pinky", "ring", "thumb"]
            .iter()
            .any(|f| name.contains(f));
        let bare = name
            .trim_start_matches("left_")
            .trim_start_matches("right_")
            .trim_end_matches("_l")
            .trim_end_matches("_r");
        match bare {
            _ if finger => side(code::LEFT_HAND, code::RIGHT_HAND),
            "wrist" | "hand" => side(code::LEFT_HAND, code::RIGHT_HAND),
            "shoulder" | "elbow" | "upperarm" | "lowerarm" => side(code::LEFT_ARM, code::RIGHT_ARM),
            "collar" | "clavicle" => side(code::LEFT_SHOULDER, code::RIGHT_SHOULDER),
            "hip" | "knee" | "thigh" | "calf" => side(code::LEFT_LEG, code::RIGHT_LEG),
            "ankle" | "foot" | "ball" => side(code::LEFT_FOOT, code::RIGHT_FOOT),
            "neck" | "neck_01" | "head" | "jaw" | "eye_smplhf" => code::HEAD,
            "pelvis" | "Root" => code::HIPS,
            _ => code::TORSO,
        }
    }

    /// The joint at the head of the left upper arm (SMPL-X "left_shoulder").
    pub fn left_shoulder_joint(self) -> usize {
        match self {
            Skeleton::Smplx => 16,
            Skeleton::HoipageBody => 6,
        }
    }

    /// The joint at the head of the right upper arm.
    pub fn right_shoulder_joint(self) -> usize {
        match self {
            Skeleton::Smplx => 17,
            Skeleton::HoipageBody => 25,
        }
    }

    /// The joint SMPL-X's root (the pelvis, joint 0) drives: `global_orient` turns the body
    /// about its rest position.
    pub fn smplx_root(self) -> usize {
        match self {
            Skeleton::Smplx => 0,
            Skeleton::HoipageBody => 1,
        }
    }

    /// For each SMPL-X joint, the joint of this skeleton it drives (`None`: this skeleton has no
    /// such joint; SMPL-X's jaw and eyes on the shipped body).
    pub fn from_smplx(self) -> [Option<usize>; 55] {
        let mut out = [None; 55];
        match self {
            Skeleton::Smplx => {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = Some(j);
                }
            }
            Skeleton::HoipageBody => {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = smplx_to_game_engine(SMPLX_JOINT_NAMES[j])
                        .and_then(|n| HOIPAGE_BODY_JOINT_NAMES.iter().position(|&m| m == n));
                }
            }
        }
        out
    }
}

/// SMPL-X joint name → `game_engine` (Unreal-style) bone name.
fn smplx_to_game_engine(name: &str) -> Option<String> {
    let (side, bare) = if let Some(b) = name.strip_prefix("left_") {
        ("l", b)
    } else if let Some(b) = name.strip_prefix("right_") {
        ("r", b)
    } else {
        ("", name)
    };
    let plain = |s: &str| Some(s.to_string());
    let sided = |s: &str| Some(format!("{s}_{side}"));
    match bare {
        "pelvis" => plain("pelvis"),
        "spine1" => plain("spine_01"),
        "spine2" => plain("spine_02"),
        "spine3" => plain("spine_03"),
        "neck" => plain("neck_01"),
        "head" => plain("head"),
        "hip" => sided("thigh"),
        "knee" => sided("calf"),
        "ankle" => sided("foot"),
        "foot" => sided("ball"),
        "collar" => sided("clavicle"),
        "shoulder" => sided("upperarm"),
        "elbow" => sided("lowerarm"),
        "wrist" => sided("hand"),
        "jaw" | "eye_smplhf" => None,
        finger => {
            let (f, k) = finger.split_at(finger.len() - 1);
            Some(format!("{f}_0{k}_{side}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_joint_tables_of_the_docs_match_the_skeletons() {
        let doc = include_str!("../../../docs/bodies.md");
        let section = &doc[doc
            .find("## 7. Joints by index")
            .expect("docs/bodies.md §7")..];
        // Rows "| index | `name` | parent or — | other index `other name` or — |".
        let rows: Vec<Vec<String>> = section
            .lines()
            .filter(|l| l.starts_with("| ") && l.as_bytes().get(2).is_some_and(u8::is_ascii_digit))
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().replace('`', ""))
                    .collect()
            })
            .collect();
        assert_eq!(rows.len(), 53 + 55, "rows of the two tables");
        let (shipped, smplx) = rows.split_at(53);
        let to_shipped = Skeleton::HoipageBody.from_smplx();
        for (skeleton, table) in [(Skeleton::HoipageBody, shipped), (Skeleton::Smplx, smplx)] {
            for (i, row) in table.iter().enumerate() {
                assert_eq!(row[0], i.to_string());
                assert_eq!(row[1], skeleton.joint_names()[i], "{skeleton:?} joint {i}");
                let parent = skeleton.parents()[i];
                let want = if parent < 0 {
                    "—".to_string()
                } else {
                    parent.to_string()
                };
                assert_eq!(row[2], want, "{skeleton:?} joint {i}'s parent");
                let other = match skeleton {
                    Skeleton::HoipageBody => to_shipped
                        .iter()
                        .position(|m| *m == Some(i))
                        .map(|j| format!("{j} {}", SMPLX_JOINT_NAMES[j])),
                    Skeleton::Smplx => {
                        to_shipped[i].map(|j| format!("{j} {}", HOIPAGE_BODY_JOINT_NAMES[j]))
                    }
                };
                assert_eq!(
                    row[3],
                    other.unwrap_or_else(|| "—".into()),
                    "{skeleton:?} joint {i}"
                );
            }
        }
    }

    #[test]
    fn fifty_two_smplx_joints_map_to_the_shipped_body_and_keep_their_parents() {
        let map = Skeleton::HoipageBody.from_smplx();
        let mapped: Vec<usize> = (0..55).filter(|&j| map[j].is_some()).collect();
        assert_eq!(mapped.len(), 52);
        assert!(map[22].is_none() && map[23].is_none() && map[24].is_none());
        // Every mapped joint's SMPL-X parent maps to its parent on the shipped body (the
        // pelvis's parent there is the extra Root).
        for &j in &mapped[1..] {
            let p = SMPLX_PARENTS[j] as usize;
            let target = map[j].unwrap();
            assert_eq!(
                map[p],
                Some(HOIPAGE_BODY_PARENTS[target] as usize),
                "{} → {}",
                SMPLX_JOINT_NAMES[j],
                HOIPAGE_BODY_JOINT_NAMES[target]
            );
        }
        assert_eq!(map[0], Some(1));
        let targets: std::collections::BTreeSet<_> = mapped.iter().map(|&j| map[j]).collect();
        assert_eq!(targets.len(), 52, "no two SMPL-X joints drive one joint");
    }

    #[test]
    fn joint_parts_are_mirrored_and_complete() {
        for s in [Skeleton::Smplx, Skeleton::HoipageBody] {
            let parts: Vec<u8> = (0..s.joint_names().len())
                .map(|j| s.joint_part(j))
                .collect();
            let count = |c: u8| parts.iter().filter(|&&p| p == c).count();
            for (l, r) in [(0, 1), (2, 3), (4, 5), (6, 7), (8, 9)] {
                assert!(count(l) > 0 && count(l) == count(r), "{s:?} {l}/{r}");
            }
            assert!(count(code::HEAD) > 0 && count(code::HIPS) > 0 && count(code::TORSO) == 3);
        }
        assert_eq!(Skeleton::HoipageBody.joint_part(6), code::LEFT_ARM);
        assert_eq!(Skeleton::HoipageBody.joint_part(5), code::LEFT_SHOULDER);
        assert_eq!(Skeleton::Smplx.joint_part(16), code::LEFT_ARM);
    }
}
