//! Five procedural motion clips for the synthetic scenes: walk, stand holding with two hands,
//! lift from the floor, push forward, sit down. Each has [`CLIP_FRAMES`] frames at
//! [`CLIP_FPS`] (the bundle's default rate), in SMPL-X parameters (so either body plays them)
//! in SMPL-X's canonical world: y up, the person starts at the origin facing +z, +x is their
//! left. [`grounded`] lifts every frame so the lowest vertex of a given body touches y = 0.
//!
//! Sign conventions used below (right-handed, y up, facing +z): a leg swings forward by a
//! negative rotation about x, a knee bends by a positive one; a T-pose arm comes down by −z
//! rotation on the left, +z on the right; an elbow bends forward by −y on the left, +y on the
//! right; the trunk leans forward by +x.

use crate::model::BodyModel;
use crate::motion::{SmplxMotion, pose_motion};
use crate::skeleton::Skeleton;
use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::{PI, TAU};

/// Frames per clip.
pub const CLIP_FRAMES: usize = 49;
/// Frame rate of the clips (frames per second), the bundle's default.
pub const CLIP_FPS: f64 = 8.0;

/// A shipped motion clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clip {
    /// Walking forward at 0.7 m/s, arms swinging.
    Walk,
    /// Standing, both hands holding something in front of the waist, swaying a little.
    StandHold,
    /// Squatting to the floor, grabbing with both hands, standing up holding.
    Lift,
    /// Arms forward at chest height, stepping forward slowly as if pushing.
    Push,
    /// Standing, then sitting down onto a seat behind, then sitting.
    Sit,
}

impl Clip {
    /// Every clip.
    pub const ALL: [Clip; 5] = [
        Clip::Walk,
        Clip::StandHold,
        Clip::Lift,
        Clip::Push,
        Clip::Sit,
    ];

    /// Its name on the command line and in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Clip::Walk => "walk",
            Clip::StandHold => "stand-hold",
            Clip::Lift => "lift",
            Clip::Push => "push",
            Clip::Sit => "sit",
        }
    }

    /// The clip called `name`.
    pub fn from_name(name: &str) -> Option<Clip> {
        Clip::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The clip's parameters; `transl.y` is 0 (see [`grounded`]).
    pub fn motion(self) -> SmplxMotion {
        self.motion_sampled(CLIP_FRAMES)
    }

    /// The clip's parameters at `frames` frames over the same duration (`CLIP_FRAMES` frames at
    /// `CLIP_FPS`), that is at [`sampled_fps`]`(frames)`: a longer, denser video of one motion.
    pub fn motion_sampled(self, frames: usize) -> SmplxMotion {
        self.motion_sampled_from(frames, 0.0)
    }

    /// [`Clip::motion_sampled`] with the clip's periodic movements (the walk's gait, a
    /// standing person's sway) `start_s` seconds ahead: two people playing one clip out of step.
    pub fn motion_sampled_from(self, frames: usize, start_s: f64) -> SmplxMotion {
        self.motion_at(frames, sampled_fps(frames.max(2)), start_s)
    }

    /// The clip as a video of `frames` frames at `fps` shows it: its periodic movements (the
    /// walk's gait and speed, a sway, a push) in real time from `start_s` seconds on, its one-off
    /// actions (a lift, sitting down) spread over the whole video.
    pub fn motion_at(self, frames: usize, fps: f64, start_s: f64) -> SmplxMotion {
        let frames = frames.max(2);
        let frames: Vec<Pose> = (0..frames)
            .map(|t| {
                let time = t as f64 / fps + start_s;
                let u = t as f64 / (frames - 1) as f64;
                match self {
                    Clip::Walk => walk(time, 0.7, 25.0, 1.5),
                    Clip::StandHold => stand_hold(time),
                    Clip::Lift => lift(u),
                    Clip::Push => push(time),
                    Clip::Sit => sit(u),
                }
            })
            .collect();
        SmplxMotion {
            global_orient: frames.iter().map(|p| axis_angle(p.root)).collect(),
            body_pose: frames
                .iter()
                .map(|p| {
                    let mut b = [DVec3::ZERO; 21];
                    for (o, r) in b.iter_mut().zip(&p.joints[1..]) {
                        *o = axis_angle(*r);
                    }
                    b
                })
                .collect(),
            betas: Vec::new(),
            transl: frames.iter().map(|p| p.transl).collect(),
            hand_pose: Vec::new(),
        }
    }
}

/// The frame rate at which `frames` frames span a clip's duration.
pub fn sampled_fps(frames: usize) -> f64 {
    CLIP_FPS * (frames.max(2) - 1) as f64 / (CLIP_FRAMES - 1) as f64
}

/// `motion` with every frame lifted (or lowered) so that `model`'s lowest vertex is at y = 0.
pub fn grounded(model: &BodyModel, skeleton: Skeleton, motion: &SmplxMotion) -> SmplxMotion {
    let frames = pose_motion(model, skeleton, motion);
    let mut out = motion.clone();
    for (tr, verts) in out.transl.iter_mut().zip(&frames) {
        let low = verts.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        if low.is_finite() {
            tr.y -= low as f64;
        }
    }
    out
}

/// One frame: root rotation, SMPL-X joints 0..=21 (index 0 unused), translation.
struct Pose {
    root: DMat3,
    joints: [DMat3; 22],
    transl: DVec3,
}

impl Pose {
    fn new() -> Pose {
        Pose {
            root: DMat3::IDENTITY,
            joints: [DMat3::IDENTITY; 22],
            transl: DVec3::ZERO,
        }
    }

    /// Arms hanging at the sides, slightly bent; `swing` degrees forward for the left arm
    /// (the right swings the opposite way).
    fn arms_down(&mut self, swing: f64, elbow: f64) {
        self.joints[16] = rx(-swing) * rz(-75.0);
        self.joints[17] = rx(swing) * rz(75.0);
        self.joints[18] = ry(-elbow);
        self.joints[19] = ry(elbow);
    }

    /// Both hands in front of the waist, forearms forward (holding a box about 50 cm wide).
    fn arms_hold(&mut self) {
        self.joints[16] = rx(-25.0) * ry(-10.0) * rz(-68.0);
        self.joints[17] = rx(-25.0) * ry(10.0) * rz(68.0);
        self.joints[18] = ry(-80.0);
        self.joints[19] = ry(80.0);
    }

    /// Legs in a gait at `phase` (radians) with `amp` degrees of hip swing.
    fn gait(&mut self, phase: f64, amp: f64) {
        for (hip, knee, ankle, ph) in [(1, 4, 7, phase), (2, 5, 8, phase + PI)] {
            let flex = amp * ph.sin();
            let knee_bend = 5.0 + 45.0 * ph.cos().max(0.0).powi(2);
            self.joints[hip] = rx(-flex);
            self.joints[knee] = rx(knee_bend);
            self.joints[ankle] = rx(-0.3 * (knee_bend - flex).min(20.0));
        }
    }

    /// Legs folded: thighs `hip` degrees forward of vertical and shins `knee` degrees bent, in
    /// the world (so the root's lean `lean` is taken out), feet kept flat.
    fn fold_legs(&mut self, hip: f64, knee: f64, lean: f64) {
        for (h, k, a) in [(1, 4, 7), (2, 5, 8)] {
            self.joints[h] = rx(-hip - lean);
            self.joints[k] = rx(knee);
            self.joints[a] = rx(-(knee - hip));
        }
    }

    /// The trunk leaning `deg` forward, shared by the root and the three spine joints.
    fn lean(&mut self, deg: f64) {
        self.root = rx(deg * 0.5) * self.root;
        for s in [3, 6, 9] {
            self.joints[s] = rx(deg * 0.5 / 3.0) * self.joints[s];
        }
    }
}

fn walk(time: f64, speed: f64, amp: f64, period: f64) -> Pose {
    let phase = TAU * time / period;
    let mut p = Pose::new();
    p.gait(phase, amp);
    p.arms_down(0.8 * amp * phase.sin(), 15.0);
    p.root = ry(5.0 * phase.sin());
    for s in [3, 6, 9] {
        p.joints[s] = ry(-2.0 * phase.sin());
    }
    p.transl = DVec3::new(0.0, 0.0, speed * time);
    p
}

fn stand_hold(time: f64) -> Pose {
    let mut p = Pose::new();
    p.arms_hold();
    let sway = (TAU * time / 4.0).sin();
    p.root = rz(2.0 * sway);
    p.joints[1] = rz(-2.0 * sway);
    p.joints[2] = rz(-2.0 * sway);
    p.joints[12] = rx(8.0);
    p.transl = DVec3::new(0.02 * sway, 0.0, 0.0);
    p
}

fn lift(u: f64) -> Pose {
    // 0–0.17 stand, 0.17–0.42 squat and reach, 0.42–0.54 grab, 0.54–0.83 rise holding, hold.
    let down = smooth(0.17, 0.42, u) - smooth(0.54, 0.83, u);
    let holding = smooth(0.46, 0.6, u);
    let mut p = Pose::new();
    p.fold_legs(100.0 * down, 125.0 * down, 27.5 * down);
    p.lean(55.0 * down);
    // arms reach down and forward while squatting, then hold the object in front
    // (nearly straight down, so that the hands take the handles as far apart as they hold them)
    let reach_l = rx(-60.0 * down) * rz(-88.0);
    let reach_r = rx(-60.0 * down) * rz(88.0);
    let mut hold = Pose::new();
    hold.arms_hold();
    // rising, the arms hold the box further forward, clear of the knees
    let clear = rx(-30.0 * down);
    p.joints[16] = slerp(reach_l, clear * hold.joints[16], holding);
    p.joints[17] = slerp(reach_r, clear * hold.joints[17], holding);
    p.joints[18] = slerp(ry(-10.0), hold.joints[18], holding);
    p.joints[19] = slerp(ry(10.0), hold.joints[19], holding);
    p.joints[15] = rx(-25.0 * down);
    p
}

fn push(time: f64) -> Pose {
    let mut p = walk(time, 0.35, 14.0, 1.5);
    p.joints[16] = rx(30.0) * ry(-80.0);
    p.joints[17] = rx(30.0) * ry(80.0);
    p.joints[18] = ry(-25.0);
    p.joints[19] = ry(25.0);
    p.lean(12.0);
    p
}

fn sit(u: f64) -> Pose {
    // 0–0.25 stand, 0.25–0.62 sit down, then seated.
    let s = smooth(0.25, 0.62, u);
    let bend = (PI * s).sin(); // leaning forward most in the middle of sitting down
    let mut p = Pose::new();
    let lean = 30.0 * bend + 5.0 * s;
    p.fold_legs(90.0 * s, 90.0 * s, lean * 0.5);
    p.lean(lean);
    p.arms_down(-30.0 * s, 10.0 + 40.0 * s);
    p.transl = DVec3::new(0.0, 0.0, -0.28 * s);
    p
}

fn smooth(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn slerp(a: DMat3, b: DMat3, t: f64) -> DMat3 {
    DMat3::from_quat(DQuat::from_mat3(&a).slerp(DQuat::from_mat3(&b), t))
}

fn axis_angle(m: DMat3) -> DVec3 {
    let (axis, angle) = DQuat::from_mat3(&m).normalize().to_axis_angle();
    axis * angle
}

fn rx(deg: f64) -> DMat3 {
    DMat3::from_rotation_x(deg.to_radians())
}

fn ry(deg: f64) -> DMat3 {
    DMat3::from_rotation_y(deg.to_radians())
}

fn rz(deg: f64) -> DMat3 {
    DMat3::from_rotation_z(deg.to_radians())
}
