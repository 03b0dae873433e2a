//! The PAG's 12 body parts (plus torso) for every vertex of an SMPL-X model, from its skin
//! weights: each vertex takes the part whose joints carry the largest summed weight
//! (body-models.md §4.2; joint j's weight moves the bone below j, so joint 16 "left_shoulder"
//! labels the upper arm).
//!
//! Torso vertices (spine joints 3, 6, 9) get the code 12: they are in no PAG part, yet they
//! count for penetration. The shoulder part is the collar joint's region.

use super::BodyModel;

/// Label codes as in `docs/bundle.md` §1: 0..11 the PAG parts in `pag::BodyPart::ALL` order,
/// 12 torso.
const SMPLX_PART_JOINTS: [(u8, &[u16]); 13] = [
    (
        0,
        &[
            20, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39,
        ],
    ), // left hand
    (
        1,
        &[
            21, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54,
        ],
    ), // right hand
    (2, &[16, 18]),              // left arm
    (3, &[17, 19]),              // right arm
    (4, &[13]),                  // left shoulder
    (5, &[14]),                  // right shoulder
    (6, &[1, 4]),                // left leg
    (7, &[2, 5]),                // right leg
    (8, &[7, 10]),               // left foot
    (9, &[8, 11]),               // right foot
    (10, &[12, 15, 22, 23, 24]), // head
    (11, &[0]),                  // hips
    (12, &[3, 6, 9]),            // torso
];

/// Why part labels could not be derived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the model has {0} joints; SMPL-X part labels need the 55 SMPL-X joints")]
pub struct PartLabelError(pub usize);

/// The body-part code of every vertex of an SMPL-X model.
pub fn smplx_part_labels(model: &BodyModel) -> Result<Vec<u8>, PartLabelError> {
    if model.joint_count() != 55 {
        return Err(PartLabelError(model.joint_count()));
    }
    let mut part_of = [12u8; 55];
    for (code, joints) in SMPLX_PART_JOINTS {
        for &j in joints {
            part_of[j as usize] = code;
        }
    }
    Ok((0..model.template.len())
        .map(|v| {
            let mut sums = [0.0f32; 13];
            for &(j, w) in model.vertex_weights(v) {
                sums[part_of[j as usize] as usize] += w;
            }
            (0..13)
                .max_by(|&a, &b| sums[a].total_cmp(&sums[b]).then(b.cmp(&a)))
                .unwrap_or(12) as u8
        })
        .collect())
}
