//! The PAG's 12 body parts (plus torso) for every vertex, from skin weights: each vertex takes
//! the part whose joints carry the largest summed weight (docs/bodies.md §4). A joint's
//! weight moves the bone *below* it, so SMPL-X joint 16 "left_shoulder" labels the upper arm.
//!
//! Two choices, the same for every skeleton:
//! - **torso** (the spine joints) gets code 12: in no PAG part, yet it counts for penetration;
//! - **shoulder**: the collar joint's own region is tiny on the shipped body (34 vertices a side
//!   at full resolution), so the shoulder part also takes every arm or torso vertex within
//!   [`SHOULDER_RADIUS`] of the shoulder joint (the head of the upper arm) at rest.

use crate::model::BodyModel;
use crate::skeleton::Skeleton;

pub use crate::code;

/// Display colours (linear RGB) of the part codes 0..=12 (the 12 PAG body parts and torso);
/// object parts cycle through the same colours. Shared by the viewer and the glTF exporter.
pub const PART_PALETTE: [[f32; 3]; 13] = [
    [0.90, 0.30, 0.25],
    [0.25, 0.55, 0.90],
    [0.95, 0.65, 0.20],
    [0.35, 0.75, 0.40],
    [0.65, 0.40, 0.80],
    [0.20, 0.75, 0.75],
    [0.85, 0.45, 0.65],
    [0.55, 0.55, 0.30],
    [0.40, 0.40, 0.85],
    [0.80, 0.80, 0.35],
    [0.95, 0.80, 0.70],
    [0.50, 0.30, 0.20],
    [0.70, 0.70, 0.70],
];

/// Rest-pose distance (metres) from the shoulder joint within which arm and torso vertices join
/// the shoulder part.
pub const SHOULDER_RADIUS: f32 = 0.085;

/// Why part labels could not be derived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the model has {found} joints; {skeleton} part labels need {expected}")]
pub struct PartLabelError {
    /// The skeleton asked for.
    pub skeleton: &'static str,
    /// Its joint count.
    pub expected: usize,
    /// The model's joint count.
    pub found: usize,
}

/// The body-part code of every vertex of `model`, whose joints follow `skeleton`.
pub fn part_labels(model: &BodyModel, skeleton: Skeleton) -> Result<Vec<u8>, PartLabelError> {
    let names = skeleton.joint_names();
    if model.joint_count() != names.len() {
        return Err(PartLabelError {
            skeleton: skeleton.name(),
            expected: names.len(),
            found: model.joint_count(),
        });
    }
    let part_of: Vec<u8> = (0..names.len()).map(|j| skeleton.joint_part(j)).collect();
    let mut labels: Vec<u8> = (0..model.template.len())
        .map(|v| {
            let mut sums = [0.0f32; 13];
            for &(j, w) in model.vertex_weights(v) {
                sums[part_of[j as usize] as usize] += w;
            }
            (0..13)
                .max_by(|&a, &b| sums[a].total_cmp(&sums[b]).then(b.cmp(&a)))
                .unwrap_or(12) as u8
        })
        .collect();
    let rest = model.shape(&[]);
    for (shoulder_joint, arm, shoulder) in [
        (
            skeleton.left_shoulder_joint(),
            code::LEFT_ARM,
            code::LEFT_SHOULDER,
        ),
        (
            skeleton.right_shoulder_joint(),
            code::RIGHT_ARM,
            code::RIGHT_SHOULDER,
        ),
    ] {
        let c = rest.joints[shoulder_joint].as_vec3();
        for (l, p) in labels.iter_mut().zip(&rest.vertices) {
            if (*l == arm || *l == code::TORSO) && p.distance(c) < SHOULDER_RADIUS {
                *l = shoulder;
            }
        }
    }
    Ok(labels)
}

/// The body-part code of every vertex of an SMPL-X model (55 joints).
pub fn smplx_part_labels(model: &BodyModel) -> Result<Vec<u8>, PartLabelError> {
    part_labels(model, Skeleton::Smplx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RestJoints;
    use glam::Vec3;

    #[test]
    fn smplx_labels_follow_the_largest_summed_weight() {
        // 55 joints far from the shoulders; vertex i is weighted 0.6 to joint i % 55 and 0.4
        // to the root.
        let v = 110;
        let j = 55;
        let mut weights = vec![0.0f32; v * j];
        for i in 0..v {
            weights[i * j + i % j] += 0.6;
            weights[i * j] += 0.4;
        }
        let parents: Vec<i64> = (0..j as i64).map(|i| i - 1).collect();
        let mut joints = vec![0.0f32; j * 3];
        joints[16 * 3] = 10.0;
        joints[17 * 3] = -10.0;
        let m = BodyModel::new(
            vec![Vec3::ZERO; v],
            vec![],
            None,
            None,
            RestJoints::Positions(&joints),
            &weights,
            &parents,
        )
        .unwrap();
        let labels = smplx_part_labels(&m).unwrap();
        assert_eq!(labels[20], code::LEFT_HAND, "left wrist → left hand");
        assert_eq!(
            labels[40 + 55],
            code::RIGHT_HAND,
            "right index → right hand"
        );
        assert_eq!(
            labels[16],
            code::LEFT_ARM,
            "left_shoulder joint → upper arm"
        );
        assert_eq!(
            labels[13],
            code::LEFT_SHOULDER,
            "left collar → left shoulder"
        );
        assert_eq!(labels[15], code::HEAD);
        assert_eq!(labels[6], code::TORSO, "spine → torso");
        assert_eq!(labels[0], code::HIPS, "pelvis → hips");
        assert!(labels.iter().all(|&l| l <= 12));
        let e = part_labels(&m, Skeleton::HoipageBody).unwrap_err();
        assert_eq!((e.expected, e.found), (53, 55));
    }

    #[test]
    fn arm_vertices_near_the_shoulder_joint_join_the_shoulder() {
        // Two joints: root and left_shoulder-like joint 16 of SMPL-X at x = 0.2.
        let j = 55;
        let parents: Vec<i64> = (0..j as i64).map(|i| i - 1).collect();
        let mut joints = vec![0.0f32; j * 3];
        joints[16 * 3] = 0.2;
        joints[17 * 3] = -5.0;
        let template = vec![
            Vec3::new(0.25, 0.0, 0.0), // arm, 5 cm from the joint → shoulder
            Vec3::new(0.40, 0.0, 0.0), // arm, 20 cm → stays arm
            Vec3::new(0.15, 0.0, 0.0), // torso, 5 cm → shoulder
            Vec3::new(0.21, 0.0, 0.0), // head, 1 cm → stays head
        ];
        let mut weights = vec![0.0f32; 4 * j];
        weights[16] = 1.0;
        weights[j + 16] = 1.0;
        weights[2 * j + 9] = 1.0;
        weights[3 * j + 15] = 1.0;
        let m = BodyModel::new(
            template,
            vec![],
            None,
            None,
            RestJoints::Positions(&joints),
            &weights,
            &parents,
        )
        .unwrap();
        assert_eq!(
            smplx_part_labels(&m).unwrap(),
            vec![
                code::LEFT_SHOULDER,
                code::LEFT_ARM,
                code::LEFT_SHOULDER,
                code::HEAD
            ]
        );
    }
}
