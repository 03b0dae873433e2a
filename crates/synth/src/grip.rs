//! Closed hands for the synthetic grips (`docs/synth.md`, "Grips"): a hand holding a handle, a
//! bar or a shaft curls its fingers into a fist, its wrist turns so that the fist's hole runs
//! along the handle, and the handle's axis goes through the hole's centre. The truth then keeps
//! the hand around the handle instead of passing the handle through an open palm.

use body::model::rodrigues;
use body::{Skeleton, SmplxMotion};
use glam::{DMat3, DQuat, DVec3};

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

impl Side {
    /// SMPL-X's wrist joint of this side.
    fn smplx_wrist(self) -> usize {
        match self {
            Side::Left => 20,
            Side::Right => 21,
        }
    }

    /// The shipped body's joint names end in this.
    fn suffix(self) -> &'static str {
        match self {
            Side::Left => "_l",
            Side::Right => "_r",
        }
    }
}

/// Flexion of the four fingers' three joints (knuckle, middle, end), degrees, at closure 1: a
/// power grip around a bar about 4.5 cm thick; [`fist_pose`] scales it to the handle.
const FINGER_CURL_DEG: [f64; 3] = [60.0, 85.0, 45.0];

/// The thumb's three joints: folded across the fingers' backs, radians about SMPL-X's axes
/// (x along the hand's width, z across the palm) in the left hand's terms.
const THUMB_CURL_DEG: [f64; 3] = [30.0, 20.0, 20.0];

/// SMPL-X's 15 finger rotations of one hand (index, middle, pinky, ring, thumb; three joints
/// each) for a fist, its flexion scaled by `closure` (1: 60°, 85° and 45° at the three joints;
/// more closes the hole). SMPL-X's rest hand points along +x (left) or −x (right) with the palm down (−y);
/// fingers flex about −z (left) or +z (right).
pub fn fist_pose(side: Side, closure: f64) -> [DVec3; 15] {
    let s = match side {
        Side::Left => -1.0,
        Side::Right => 1.0,
    };
    let mut out = [DVec3::ZERO; 15];
    for finger in 0..4 {
        for (k, deg) in FINGER_CURL_DEG.iter().enumerate() {
            out[finger * 3 + k] = DVec3::Z * s * (closure * deg).to_radians();
        }
    }
    for (k, deg) in THUMB_CURL_DEG.iter().enumerate() {
        // the thumb turns under the palm (about the hand's length, x) and bends towards the
        // fingers (about y)
        let a = (closure * deg).to_radians();
        out[12 + k] = DVec3::new(s * a, -a * 0.5, 0.0);
    }
    out
}

/// Where a fist holds a handle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FistHole {
    /// Where the handle's axis passes.
    pub centre: DVec3,
    /// The hand's vertices' centroid.
    pub hand_centroid: DVec3,
    /// The hole's direction (unit), from the index finger's knuckle towards the little
    /// finger's.
    pub axis: DVec3,
    /// The largest radius of a cylinder along `axis` that no hand vertex enters, metres (the
    /// hole's size, whatever the handle).
    pub radius: f64,
    /// From the hole's centre towards the middle finger's knuckle, across `axis` (unit): with
    /// `axis`, how the fist is turned about its hole.
    pub knuckle: DVec3,
}

impl FistHole {
    /// The fist's orientation: `axis`, `knuckle` and their cross product as columns.
    pub fn frame(&self) -> DMat3 {
        DMat3::from_cols(self.axis, self.knuckle, self.axis.cross(self.knuckle))
    }
}

/// The hole of a closed hand from the posed shipped body's `joints` and the hand's vertices, and
/// where in it a handle that must clear the hand by `clear` (metres) sits. The hole's centre
/// starts at the circle through the middle finger's three joints and moves, in the plane across
/// the hole, to the point farthest from every hand vertex; a thinner handle then moves from there
/// as near to the hand's centroid as it can while it clears the hand by `clear`, pressed into
/// the palm rather than floating.
pub fn fist_hole(joints: &[DVec3], hand: &[DVec3], side: Side, clear: f64) -> Option<FistHole> {
    let names = Skeleton::HoipageBody.joint_names();
    let joint = |n: &str| {
        let name = format!("{n}{}", side.suffix());
        names
            .iter()
            .position(|&m| m == name)
            .and_then(|j| joints.get(j).copied())
    };
    let (index, pinky) = (joint("index_01")?, joint("pinky_01")?);
    let (m1, m2, m3) = (
        joint("middle_01")?,
        joint("middle_02")?,
        joint("middle_03")?,
    );
    let axis = (pinky - index).normalize_or_zero();
    if axis == DVec3::ZERO || hand.is_empty() {
        return None;
    }
    let flat = |p: DVec3| p - axis * p.dot(axis);
    let start = circumcentre(flat(m1), flat(m2), flat(m3)).unwrap_or((m1 + m3) / 2.0);
    let start = start + axis * ((index + pinky) / 2.0).dot(axis);
    // Every hand vertex counts, the thumb's and the palm's beyond the knuckles too: a handle
    // runs past both sides of the fist.
    let near: Vec<DVec3> = hand.iter().map(|&v| flat(v)).collect();
    if near.is_empty() {
        return None;
    }
    let u = axis.any_orthonormal_vector();
    let w = axis.cross(u);
    let clearance = |c: DVec3| {
        let c = flat(c);
        near.iter()
            .map(|v| (*v - c).length())
            .fold(f64::INFINITY, f64::min)
    };
    // How many of 12 directions across the hole meet the hand within 5 cm: a centre that
    // moves out through the fist's open side (between fingertips and thumb) loses them.
    let enclosure = |c: DVec3| {
        let c = flat(c);
        (0..12)
            .filter(|&k| {
                let a = k as f64 * std::f64::consts::PI / 6.0;
                let d = u * a.cos() + w * a.sin();
                near.iter().any(|v| {
                    let q = *v - c;
                    let t = q.dot(d);
                    t > 0.0 && t < 0.05 && (q - d * t).length() < 0.006
                })
            })
            .count()
    };
    let enclosed = enclosure(start).min(9);
    let best = pattern_search(start, 0.01, u, w, |c, cur| {
        clearance(c) > clearance(cur) && (c - start).length() < 0.04 && enclosure(c) >= enclosed
    });
    let best_r = clearance(best);
    // Seat the handle: from the hole's centre as near to the hand's centroid as it goes (the
    // optimiser's grip contact measures the handle from there) while it still clears the hand
    // by `clear`: fingers press a handle into the palm.
    let hand_centroid = hand.iter().sum::<DVec3>() / hand.len() as f64;
    let fits = |c: DVec3| clearance(c) >= clear;
    let off_centroid = |c: DVec3| (flat(c) - flat(hand_centroid)).length();
    let seat = if fits(best) {
        pattern_search(best, 0.004, u, w, |c, cur| {
            off_centroid(c) < off_centroid(cur) - 1e-6 && fits(c)
        })
    } else {
        best
    };
    let across = flat(m1) - flat(seat);
    let knuckle = across
        .try_normalize()
        .unwrap_or_else(|| axis.any_orthonormal_vector());
    Some(FistHole {
        centre: seat,
        hand_centroid,
        axis,
        radius: best_r,
        knuckle,
    })
}

/// A pattern search in the plane spanned by `u` and `w`: from `start`, moves a `step` along six
/// directions while `better(candidate, current)` holds, halving the step when none is, down to
/// 0.1 mm.
fn pattern_search(
    start: DVec3,
    step: f64,
    u: DVec3,
    w: DVec3,
    better: impl Fn(DVec3, DVec3) -> bool,
) -> DVec3 {
    let diagonal = (u + w) * 0.5f64.sqrt();
    let mut current = start;
    let mut step = step;
    while step > 1e-4 {
        let mut moved = false;
        for d in [u, -u, w, -w, diagonal, -diagonal] {
            let c = current + d * step;
            if better(c, current) {
                current = c;
                moved = true;
            }
        }
        if !moved {
            step /= 2.0;
        }
    }
    current
}

/// The centre of the circle through three points (`None` when they are on a line).
fn circumcentre(a: DVec3, b: DVec3, c: DVec3) -> Option<DVec3> {
    let (ab, ac) = (b - a, c - a);
    let n = ab.cross(ac);
    let nn = n.length_squared();
    if nn < 1e-16 {
        return None;
    }
    Some(a + (n.cross(ab) * ac.length_squared() + ac.cross(n) * ab.length_squared()) / (2.0 * nn))
}

/// The two turns that take the fist's hole axis to `wanted` or to `−wanted` (a handle has no
/// direction), the smaller first.
fn turns(hole: &FistHole, wanted: DVec3) -> (DMat3, DMat3) {
    let arc = |to: DVec3| {
        DMat3::from_quat(DQuat::from_rotation_arc(
            hole.axis.normalize(),
            to.normalize(),
        ))
    };
    let (plus, minus) = (arc(wanted), arc(-wanted));
    if hole.axis.dot(wanted) < 0.0 {
        (minus, plus)
    } else {
        (plus, minus)
    }
}

/// Whether the smaller turn to `wanted` ([`turn_wrist`]) leaves the hand on the wrong side of
/// `outward` (a box's handle between the hand and the box) and the larger does not.
pub fn needs_larger_turn(hole: &FistHole, wanted: DVec3, outward: DVec3) -> bool {
    let (small, large) = turns(hole, wanted);
    let hand = hole.hand_centroid - hole.centre;
    let side_of = |q: DMat3| {
        let h = q * hand;
        (h - wanted * h.dot(wanted) / wanted.length_squared()).dot(outward)
    };
    side_of(small) < 0.0 && side_of(large) > 0.0
}

/// Turns frame `t`'s wrist of `side` so that the fist's hole runs along `wanted`: by the smaller
/// of the two turns that do, or by the larger with `larger` (the same choice for a whole clip, so
/// the wrist does not flip between frames).
pub fn turn_wrist(
    motion: &mut SmplxMotion,
    t: usize,
    side: Side,
    hole: &FistHole,
    wanted: DVec3,
    larger: bool,
) {
    let (small, large) = turns(hole, wanted);
    rotate_wrist(motion, t, side, if larger { large } else { small });
}

/// The turn of [`turn_wrist`] that lays the hole along `wanted`, as a world rotation.
pub fn wrist_turn(hole: &FistHole, wanted: DVec3, larger: bool) -> DMat3 {
    let (small, large) = turns(hole, wanted);
    if larger { large } else { small }
}

/// Turns frame `t`'s wrist of `side` so that the fist has the orientation `target` (columns:
/// hole axis, knuckle direction, their cross product; [`FistHole::frame`]): a hand that holds
/// an object rigidly keeps one orientation in the object's frame.
pub fn orient_wrist(
    motion: &mut SmplxMotion,
    t: usize,
    side: Side,
    hole: &FistHole,
    target: DMat3,
) {
    rotate_wrist(motion, t, side, target * hole.frame().transpose());
}

/// Applies the world rotation `q` to frame `t`'s wrist of `side` (about the wrist joint).
fn rotate_wrist(motion: &mut SmplxMotion, t: usize, side: Side, q: DMat3) {
    let pose = motion.smplx_pose(t);
    let parents = Skeleton::Smplx.parents();
    let wrist = side.smplx_wrist();
    // the wrist's parent's world rotation
    let mut chain = Vec::new();
    let mut j = parents[wrist];
    while j >= 0 {
        chain.push(j as usize);
        j = parents[j as usize];
    }
    let parent = chain
        .iter()
        .rev()
        .fold(DMat3::IDENTITY, |g, &j| g * rodrigues(pose[j]));
    let local = parent.transpose() * q * parent * rodrigues(pose[wrist]);
    let (axis, angle) = DQuat::from_mat3(&local).normalize().to_axis_angle();
    motion.body_pose[t][wrist - 1] = axis * angle;
}

/// Raises the arm of `side` sideways by `deg` degrees in every frame (about the shoulder's
/// parent's forward axis, outwards): a person carrying a suitcase holds it clear of the leg.
pub fn abduct_shoulder(motion: &mut SmplxMotion, side: Side, deg: f64) {
    let (joint, sign) = match side {
        Side::Left => (16, 1.0),
        Side::Right => (17, -1.0),
    };
    let lift = DMat3::from_rotation_z(sign * deg.to_radians());
    for pose in &mut motion.body_pose {
        let local = lift * rodrigues(pose[joint - 1]);
        let (axis, angle) = DQuat::from_mat3(&local).normalize().to_axis_angle();
        pose[joint - 1] = axis * angle;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use body::Body;
    use body::parts::code;

    /// A still T-pose with both hands closed.
    fn t_pose_fists() -> (Body, SmplxMotion) {
        let body = Body::shipped();
        let mut hands = [DVec3::ZERO; 30];
        hands[..15].copy_from_slice(&fist_pose(Side::Left, 1.0));
        hands[15..].copy_from_slice(&fist_pose(Side::Right, 1.0));
        let motion = SmplxMotion {
            global_orient: vec![DVec3::ZERO],
            body_pose: vec![[DVec3::ZERO; 21]],
            betas: vec![vec![]],
            transl: vec![DVec3::ZERO],
            hand_pose: vec![hands],
        };
        (body, motion)
    }

    /// The hole's centre itself (a handle too thick to move in it).
    fn centre_of_hole(j: &[DVec3], v: &[DVec3], side: Side) -> DVec3 {
        fist_hole(j, v, side, 1.0).unwrap().centre
    }

    /// The shipped body's joints and hand vertices of frame 0.
    fn hand(body: &Body, m: &SmplxMotion, c: u8) -> (Vec<DVec3>, Vec<DVec3>) {
        let v = body::pose_motion(&body.model, body.skeleton, m);
        let j = body::motion::posed_joints(&body.model, body.skeleton, m, 0);
        let hand = v[0]
            .iter()
            .zip(&body.part_labels)
            .filter(|(_, l)| **l == c)
            .map(|(p, _)| p.as_dvec3())
            .collect();
        (j, hand)
    }

    #[test]
    fn a_fist_curls_the_fingers_under_the_palm_and_closes_its_hole_with_closure() {
        let (body, fists) = t_pose_fists();
        let open = SmplxMotion {
            hand_pose: vec![],
            ..fists.clone()
        };
        for (side, c) in [
            (Side::Left, code::LEFT_HAND),
            (Side::Right, code::RIGHT_HAND),
        ] {
            let lowest = |m: &SmplxMotion| {
                hand(&body, m, c)
                    .1
                    .iter()
                    .map(|p| p.y)
                    .fold(f64::INFINITY, f64::min)
            };
            // SMPL-X's T-pose has the palms down: curled fingers reach lower
            assert!(lowest(&fists) < lowest(&open) - 0.02, "{side:?}");
            let radius = |closure: f64| {
                let mut h = [DVec3::ZERO; 30];
                let r = if side == Side::Left { 0..15 } else { 15..30 };
                h[r].copy_from_slice(&fist_pose(side, closure));
                let m = SmplxMotion {
                    hand_pose: vec![h],
                    ..fists.clone()
                };
                let (j, v) = hand(&body, &m, c);
                fist_hole(&j, &v, side, 0.01).unwrap().radius
            };
            let (loose, tight) = (radius(0.8), radius(1.3));
            assert!(tight < loose, "{side:?}: {tight} vs {loose}");
            assert!((0.01..0.04).contains(&tight), "{side:?}: {tight}");
        }
    }

    #[test]
    fn a_handle_in_the_hole_clears_every_hand_vertex_by_what_it_asked() {
        let (body, fists) = t_pose_fists();
        for (side, c) in [
            (Side::Left, code::LEFT_HAND),
            (Side::Right, code::RIGHT_HAND),
        ] {
            let (j, v) = hand(&body, &fists, c);
            for clear in [0.01, 0.015] {
                let h = fist_hole(&j, &v, side, clear).unwrap();
                assert!(h.radius >= clear, "{side:?}: hole {} < {clear}", h.radius);
                // distance across the axis from the handle's axis to the nearest vertex
                let nearest = v
                    .iter()
                    .map(|p| {
                        let d = *p - h.centre;
                        (d - h.axis * d.dot(h.axis)).length()
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(nearest >= clear - 1e-9, "{side:?}: {nearest} vs {clear}");
                // it moved towards the centroid until the hand stopped it (it touches) or the
                // centroid is on its axis
                let across = |p: DVec3| {
                    let d = p - h.hand_centroid;
                    (d - h.axis * d.dot(h.axis)).length()
                };
                let seated = across(h.centre);
                assert!(
                    (nearest - clear).abs() < 1e-3 || seated < 1e-3,
                    "{side:?}: {nearest} vs {clear}, {seated} from the centroid"
                );
                assert!(seated < across(centre_of_hole(&j, &v, side)) - 0.002);
            }
        }
    }

    #[test]
    fn turning_the_wrist_lines_the_hole_up_with_the_handle() {
        let (body, fists) = t_pose_fists();
        for (side, c) in [
            (Side::Left, code::LEFT_HAND),
            (Side::Right, code::RIGHT_HAND),
        ] {
            for wanted in [DVec3::Y, DVec3::new(1.0, 0.2, -0.5).normalize()] {
                for larger in [false, true] {
                    let (j, v) = hand(&body, &fists, c);
                    let before = fist_hole(&j, &v, side, 0.01).unwrap();
                    let mut m = fists.clone();
                    turn_wrist(&mut m, 0, side, &before, wanted, larger);
                    let (j, v) = hand(&body, &m, c);
                    let after = fist_hole(&j, &v, side, 0.01).unwrap();
                    assert!(
                        after.axis.cross(wanted).length() < 1e-6,
                        "{side:?} {wanted}"
                    );
                    // the turned hand still holds a handle 1 cm thick
                    assert!(after.radius >= 0.01, "{side:?} {wanted}: {}", after.radius);
                }
            }
        }
    }

    #[test]
    fn circumcentre_is_equidistant() {
        let (a, b, c) = (
            DVec3::new(0.3, 0.1, -0.2),
            DVec3::new(-0.1, 0.5, 0.0),
            DVec3::new(0.2, -0.4, 0.6),
        );
        let o = circumcentre(a, b, c).unwrap();
        let r = (o - a).length();
        assert!(((o - b).length() - r).abs() < 1e-12);
        assert!(((o - c).length() - r).abs() < 1e-12);
        assert!(
            (o - a).dot((b - a).cross(c - a)).abs() < 1e-12,
            "in the plane"
        );
        assert!(circumcentre(a, a * 2.0, a * 3.0).is_none());
    }
}
