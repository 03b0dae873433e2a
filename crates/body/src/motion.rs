//! Human motion as GVHMR writes it: per-frame SMPL-X body parameters (root orientation, 21 body
//! joint rotations, shape, translation), and how one motion drives either SMPL-X or the shipped
//! body.
//!
//! Driving the shipped body from SMPL-X parameters (`docs/bodies.md`): each SMPL-X joint drives
//! the shipped joint of the same meaning ([`Skeleton::from_smplx`]); the shipped body's extra
//! `Root` stays at rest, SMPL-X's jaw and eyes have nothing to drive. SMPL-X's zero pose is a
//! T-pose and the shipped body's rest an A-pose, so every arm joint carries a fixed rest
//! correction `C_j` (the shortest rotation from SMPL-X's T-pose bone direction, ±x, to the
//! shipped body's rest bone direction): the shipped local rotation is `C_parent · R_j · C_jᵀ`,
//! which makes every bone's world orientation equal SMPL-X's.

use crate::model::{BodyModel, rodrigues};
use crate::skeleton::Skeleton;
use glam::{DMat3, DQuat, DVec3, Vec3};

/// Per-frame SMPL-X-style body parameters, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SmplxMotion {
    /// Root orientation per frame (axis-angle, radians).
    pub global_orient: Vec<DVec3>,
    /// SMPL-X joints 1..=21 per frame (axis-angle, radians, each in its parent's frame).
    pub body_pose: Vec<[DVec3; 21]>,
    /// Shape coefficients: one set per frame, or a single set for all frames.
    pub betas: Vec<Vec<f64>>,
    /// Translation per frame (metres), added after skinning.
    pub transl: Vec<DVec3>,
    /// SMPL-X's finger joints 25..=54 per frame (left hand's 15 first, axis-angle, radians);
    /// empty: the model's rest hands (plus its mean hand pose, where it has one).
    pub hand_pose: Vec<[DVec3; 30]>,
}

impl SmplxMotion {
    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.global_orient.len()
    }

    /// This motion turned by `turn_deg · t/(T − 1)` about +y in frame t, about its first frame's
    /// root (`root_rest` is the body's rest root joint): the person walks a curve and faces along
    /// it.
    pub fn turned_about_start(&self, turn_deg: f64, root_rest: DVec3) -> SmplxMotion {
        let n = self.frame_count();
        if turn_deg == 0.0 || n < 2 {
            return self.clone();
        }
        let centre = root_rest + self.transl[0];
        let mut out = self.clone();
        for t in 0..n {
            let r = DMat3::from_rotation_y((turn_deg * t as f64 / (n - 1) as f64).to_radians());
            let (axis, angle) = DQuat::from_mat3(&(r * rodrigues(self.global_orient[t])))
                .normalize()
                .to_axis_angle();
            out.global_orient[t] = axis * angle;
            let world = root_rest + self.transl[t];
            out.transl[t] = centre + r * (world - centre) - root_rest;
        }
        out
    }

    /// The same motion seen in another world frame, `x' = rotation · x + translation`. The root
    /// turns about its rest joint `root_rest` (the model's joint SMPL-X's pelvis drives), so
    /// the translation changes as well as the orientation.
    pub fn transformed(
        &self,
        rotation: DMat3,
        translation: DVec3,
        root_rest: DVec3,
    ) -> SmplxMotion {
        SmplxMotion {
            global_orient: self
                .global_orient
                .iter()
                .map(|&a| {
                    let (axis, angle) = DQuat::from_mat3(&(rotation * rodrigues(a)))
                        .normalize()
                        .to_axis_angle();
                    axis * angle
                })
                .collect(),
            body_pose: self.body_pose.clone(),
            betas: self.betas.clone(),
            transl: self
                .transl
                .iter()
                .map(|&t| rotation * (root_rest + t) + translation - root_rest)
                .collect(),
            hand_pose: self.hand_pose.clone(),
        }
    }

    /// All 55 SMPL-X joint rotations of frame `t` (jaw, eyes and fingers at rest).
    pub fn smplx_pose(&self, t: usize) -> [DVec3; 55] {
        let mut p = [DVec3::ZERO; 55];
        p[0] = self.global_orient[t];
        p[1..22].copy_from_slice(&self.body_pose[t]);
        if let Some(h) = self.hand_pose.get(t) {
            p[25..55].copy_from_slice(h);
        }
        p
    }
}

/// Turns SMPL-X joint rotations into rotations of a model's own joints.
#[derive(Debug, Clone)]
pub struct Retarget {
    /// For each SMPL-X joint, the model joint it drives.
    map: [Option<usize>; 55],
    /// Rest correction of each model joint.
    rest_fix: Vec<DMat3>,
    parents: Vec<i32>,
    /// Added to SMPL-X's finger joints 25..=54 (SMPL-X's `hands_meanl/r` when the model is
    /// used with `flat_hand_mean=False`, as GVHMR does).
    hand_offset: [DVec3; 30],
}

impl Retarget {
    /// The retargeting for `model`, whose joints follow `skeleton`.
    pub fn new(model: &BodyModel, skeleton: Skeleton) -> Retarget {
        let j = model.joint_count();
        let mut rest_fix = vec![DMat3::IDENTITY; j];
        if skeleton == Skeleton::HoipageBody {
            let rest = model.shape(&[]).joints;
            let names = skeleton.joint_names();
            let find = |n: &str| names.iter().position(|&m| m == n);
            for (side, t_dir) in [("l", DVec3::X), ("r", -DVec3::X)] {
                let chain = [
                    ("upperarm", "lowerarm"),
                    ("lowerarm", "hand"),
                    ("hand", "middle_01"),
                ];
                let mut hand_fix = DMat3::IDENTITY;
                for (bone, child) in chain {
                    if let (Some(a), Some(b)) = (
                        find(&format!("{bone}_{side}")),
                        find(&format!("{child}_{side}")),
                    ) {
                        let d = (rest[b] - rest[a]).normalize_or_zero();
                        if d != DVec3::ZERO {
                            rest_fix[a] = DMat3::from_quat(DQuat::from_rotation_arc(t_dir, d));
                        }
                        hand_fix = rest_fix[a];
                    }
                }
                for (i, n) in names.iter().enumerate() {
                    let finger = ["index", "middle", "pinky", "ring", "thumb"]
                        .iter()
                        .any(|f| n.starts_with(f));
                    if finger && n.ends_with(&format!("_{side}")) {
                        rest_fix[i] = hand_fix;
                    }
                }
            }
        }
        Retarget {
            map: skeleton.from_smplx(),
            rest_fix,
            parents: model.parents.clone(),
            hand_offset: [DVec3::ZERO; 30],
        }
    }

    /// The same retargeting with SMPL-X's mean hand pose (30 axis-angles, left hand's 15
    /// joints first) added to every frame's finger rotations.
    pub fn with_hand_mean(mut self, mean: &[DVec3; 30]) -> Retarget {
        self.hand_offset = *mean;
        self
    }

    /// The model's joint rotations (axis-angle, one per model joint) for SMPL-X joint
    /// rotations `smplx`.
    pub fn joint_rotations(&self, smplx: &[DVec3; 55]) -> Vec<DVec3> {
        let mut local = vec![DMat3::IDENTITY; self.rest_fix.len()];
        for (s, target) in self.map.iter().enumerate() {
            if let Some(t) = *target {
                let offset = if s >= 25 {
                    self.hand_offset[s - 25]
                } else {
                    DVec3::ZERO
                };
                local[t] = rodrigues(smplx[s] + offset);
            }
        }
        local
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let p = self.parents[i];
                let c_parent = if p < 0 {
                    DMat3::IDENTITY
                } else {
                    self.rest_fix[p as usize]
                };
                let m = c_parent * *r * self.rest_fix[i].transpose();
                let (axis, angle) = DQuat::from_mat3(&m).normalize().to_axis_angle();
                axis * angle
            })
            .collect()
    }
}

/// The model's vertices in every frame of `motion`.
pub fn pose_motion(model: &BodyModel, skeleton: Skeleton, motion: &SmplxMotion) -> Vec<Vec<Vec3>> {
    pose_motion_with(model, &Retarget::new(model, skeleton), motion)
}

/// [`pose_motion`] with a given retargeting (for example one carrying a mean hand pose).
pub fn pose_motion_with(model: &BodyModel, rt: &Retarget, motion: &SmplxMotion) -> Vec<Vec<Vec3>> {
    let poses: Vec<Vec<DVec3>> = (0..motion.frame_count())
        .map(|t| rt.joint_rotations(&motion.smplx_pose(t)))
        .collect();
    model.pose_frames(&motion.betas, &poses, &motion.transl)
}

/// The model's joints in frame `t` of `motion`.
pub fn posed_joints(
    model: &BodyModel,
    skeleton: Skeleton,
    motion: &SmplxMotion,
    t: usize,
) -> Vec<DVec3> {
    let rt = Retarget::new(model, skeleton);
    let betas = motion
        .betas
        .get(t.min(motion.betas.len().saturating_sub(1)))
        .map_or(&[][..], |b| b.as_slice());
    model.posed_joints(
        &model.shape(betas),
        &rt.joint_rotations(&motion.smplx_pose(t)),
        motion.transl[t],
    )
}
