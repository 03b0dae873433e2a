//! Body model and motion files.
//!
//! - Body models: an `.npz` with SMPL-X's array names (`v_template`, `f`, `J_regressor` or
//!   `joints`, `weights`, `kintree_table`, optional `shapedirs`, `posedirs`); pickled object
//!   arrays such as `part2num` are skipped by name. SMPL-X files are licensed: users point
//!   hoipage at their own. The shipped CC0 body (`assets/bodies/hoipage_body.npz`) is built in.
//! - Motions: an `.npz` with GVHMR's `global_orient` (T,3), `body_pose` (T,63), `betas` (T,10)
//!   or (10,), `transl` (T,3).

use crate::error::BundleError;
use crate::npy::{Npz, NpzWriter};
use body::SmplxMotion;
pub use body::file::{Body, SHIPPED_BODY_PATH, load_body_model};
use glam::DVec3;
use std::path::Path;

/// A built-in clip played by `body` at `fps` for `frames` frames and placed as `spec` says
/// (docs/bundle.md §4), in the bundle's declared world axes like a motion file: the clip's
/// y-up floor frame stood on world up facing the camera, turned by `heading_deg` about up, its
/// floor point under the pelvis at frame 0 moved to `start`.
pub fn clip_motion(
    body: &Body,
    spec: &crate::manifest::ClipSpec,
    frames: usize,
    fps: f64,
    axes: &crate::axes::Axes,
) -> Result<SmplxMotion, String> {
    let clip = body::clips::Clip::from_name(&spec.clip).ok_or_else(|| {
        let names: Vec<&str> = body::clips::Clip::ALL.iter().map(|c| c.name()).collect();
        format!(
            "{:?} is no built-in clip; expected one of {}",
            spec.clip,
            names.join(", ")
        )
    })?;
    for (k, v) in [
        ("heading_deg", spec.heading_deg),
        ("turn_deg", spec.turn_deg),
        ("start_s", spec.start_s),
    ] {
        if !v.is_finite() {
            return Err(format!("{k} is {v}; expected a finite number"));
        }
    }
    if !spec.start.iter().all(|v| v.is_finite()) {
        return Err(format!(
            "start is {:?}; expected three finite numbers",
            spec.start
        ));
    }
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!(
            "the bundle's fps is {fps}; a clip needs a positive rate"
        ));
    }
    // A clip has at least two frames; a one-frame bundle keeps the first.
    let mut m = clip.motion_at(frames, fps, spec.start_s);
    m.global_orient.truncate(frames);
    m.body_pose.truncate(frames);
    m.transl.truncate(frames);
    let played = body::clips::grounded(&body.model, body.skeleton, &m);
    let root_rest = body.model.shape(&[]).joints[body.skeleton.smplx_root()];
    let played = played.turned_about_start(spec.turn_deg, root_rest);
    // Clip frame (y up, facing +z) → internal OpenCV world (up −y, facing the camera at −z),
    // then the heading about world up (Ry(−θ) in OpenCV axes), then to the declared axes.
    let stand = glam::DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
    let heading = glam::DMat3::from_rotation_y(-spec.heading_deg.to_radians());
    let rotation = axes.to_internal.transpose() * heading * stand;
    let pelvis = root_rest + played.transl[0];
    let floor = DVec3::new(pelvis.x, 0.0, pelvis.z);
    let translation = DVec3::from_array(spec.start) - rotation * floor;
    Ok(played.transformed(rotation, translation, root_rest))
}

/// Reads a GVHMR-style motion; every error names the file and the array.
pub fn read_motion(path: &Path) -> Result<SmplxMotion, BundleError> {
    let z = Npz::read(path)?;
    let (gs, g) = z.f64("global_orient", &[None, Some(3)])?;
    let t = gs[0];
    let bad = |key: &str, message: String| BundleError {
        file: path.into(),
        key: Some(key.into()),
        message,
    };
    if t == 0 {
        return Err(bad("global_orient", "has no frames".into()));
    }
    let (_, b) = z.f64("body_pose", &[Some(t), Some(63)])?;
    let (_, tr) = z.f64("transl", &[Some(t), Some(3)])?;
    let betas = if z.arrays.contains_key("betas") {
        let a = z.get("betas")?;
        let v = a.to_f64();
        match a.shape.as_slice() {
            [k] => vec![v[..*k].to_vec()],
            [rows, k] if *rows == t => v.chunks_exact((*k).max(1)).map(<[f64]>::to_vec).collect(),
            other => {
                return Err(bad(
                    "betas",
                    format!("has shape {other:?}, expected ({t}, K) or (K,)"),
                ));
            }
        }
    } else {
        Vec::new()
    };
    // Optional finger joints (not in GVHMR's output; SMPL-X's own, as other estimators give).
    let mut hands: Vec<Vec<f64>> = Vec::new();
    let has_left = z.arrays.contains_key("left_hand_pose");
    let has_right = z.arrays.contains_key("right_hand_pose");
    if has_left != has_right {
        let missing = if has_left {
            "right_hand_pose"
        } else {
            "left_hand_pose"
        };
        return Err(bad(
            missing,
            "is missing; a motion gives both hands' poses or neither".into(),
        ));
    }
    if has_left {
        for key in ["left_hand_pose", "right_hand_pose"] {
            hands.push(z.f64(key, &[Some(t), Some(45)])?.1);
        }
    }
    let hand_keys: Vec<(&str, &Vec<f64>)> = ["left_hand_pose", "right_hand_pose"]
        .into_iter()
        .zip(&hands)
        .collect();
    for (key, values) in [("global_orient", &g), ("body_pose", &b), ("transl", &tr)]
        .into_iter()
        .chain(hand_keys)
    {
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            let width = values.len() / t;
            return Err(bad(
                key,
                format!("frame {} holds a non-finite value", i / width),
            ));
        }
    }
    let v3 = |c: &[f64]| DVec3::new(c[0], c[1], c[2]);
    Ok(SmplxMotion {
        global_orient: g.chunks_exact(3).map(v3).collect(),
        body_pose: b
            .chunks_exact(63)
            .map(|f| {
                let mut out = [DVec3::ZERO; 21];
                for (o, c) in out.iter_mut().zip(f.chunks_exact(3)) {
                    *o = v3(c);
                }
                out
            })
            .collect(),
        betas,
        transl: tr.chunks_exact(3).map(v3).collect(),
        hand_pose: match hands.as_slice() {
            [l, r] => l
                .chunks_exact(45)
                .zip(r.chunks_exact(45))
                .map(|(l, r)| {
                    let mut out = [DVec3::ZERO; 30];
                    for (o, c) in out
                        .iter_mut()
                        .zip(l.chunks_exact(3).chain(r.chunks_exact(3)))
                    {
                        *o = v3(c);
                    }
                    out
                })
                .collect(),
            _ => Vec::new(),
        },
    })
}

/// A motion as `.npz` bytes with GVHMR's array names (f64).
pub fn encode_motion(m: &SmplxMotion) -> Vec<u8> {
    let t = m.frame_count();
    let flat = |v: &[DVec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f64>>();
    let body: Vec<f64> = m
        .body_pose
        .iter()
        .flat_map(|f| f.iter().flat_map(|p| p.to_array()))
        .collect();
    let mut w = NpzWriter::new();
    w.add("global_orient", &[t, 3], &flat(&m.global_orient));
    w.add("body_pose", &[t, 63], &body);
    w.add("transl", &[t, 3], &flat(&m.transl));
    if m.hand_pose.len() == t {
        for (key, range) in [("left_hand_pose", 0..15), ("right_hand_pose", 15..30)] {
            let v: Vec<f64> = m
                .hand_pose
                .iter()
                .flat_map(|f| f[range.clone()].iter().flat_map(|p| p.to_array()))
                .collect();
            w.add(key, &[t, 45], &v);
        }
    }
    if let Some(k) = m.betas.first().map(Vec::len) {
        let all: Vec<f64> = m.betas.iter().flatten().copied().collect();
        if m.betas.len() == 1 {
            w.add("betas", &[k], &all);
        } else {
            w.add("betas", &[m.betas.len(), k], &all);
        }
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, skip: Option<&str>, bad_weights: bool) -> std::path::PathBuf {
        let (v, j) = (4usize, 2usize);
        let mut w = NpzWriter::new();
        let keep = |name: &str| skip != Some(name);
        if keep("v_template") {
            w.add(
                "v_template",
                &[v, 3],
                &[
                    0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
                ],
            );
        }
        w.add("f", &[1, 3], &[0u32, 1, 2]);
        if keep("kintree_table") {
            w.add("kintree_table", &[2, j], &[-1i64, 0, 0, 1]);
        }
        w.add("J_regressor", &[j, v], &[0.25f32; 8]);
        if bad_weights {
            w.add("weights", &[v, 3], &[0.5f32; 12]);
        } else {
            w.add(
                "weights",
                &[v, j],
                &[1.0f32, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
            );
        }
        w.add("shapedirs", &[v, 3, 1], &[0.1f32; 12]);
        w.add("posedirs", &[v, 3, 9], &[0.0f32; 108]);
        let p = dir.join("model.npz");
        std::fs::write(&p, w.finish()).unwrap();
        p
    }

    #[test]
    fn reads_smplx_arrays_and_names_missing_or_misshaped_ones() {
        let dir = tempfile::tempdir().unwrap();
        let m = load_body_model(&write(dir.path(), None, false)).unwrap();
        assert_eq!(
            (m.template.len(), m.joint_count(), m.shape_count()),
            (4, 2, 1)
        );
        for (skip, name) in [
            (Some("v_template"), "v_template"),
            (Some("kintree_table"), "kintree_table"),
        ] {
            let e = load_body_model(&write(dir.path(), skip, false))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("model.npz") && e.contains(name) && e.contains("missing"),
                "{e}"
            );
        }
        let e = load_body_model(&write(dir.path(), None, true))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("weights") && e.contains("expected (4, 2)"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod hand_mean_tests {
    use super::*;
    use body::Skeleton;
    use glam::Vec3;

    #[test]
    fn smplx_mean_hands_bend_the_fingers_of_a_motion_without_hand_parameters() {
        // 55 joints in SMPL-X's tree at the origin except the left index finger's first joint
        // (25) at x = 1; vertex 0 at x = 2 rides joint 25, vertex 1 the pelvis.
        let j = 55;
        let dir = tempfile::tempdir().unwrap();
        let mut w = NpzWriter::new();
        w.add("v_template", &[2, 3], &[2.0f32, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let mut kin: Vec<i64> = body::skeleton::SMPLX_PARENTS.to_vec();
        kin.extend(0..j as i64);
        w.add("kintree_table", &[2, j], &kin);
        let mut joints = vec![0.0f32; j * 3];
        joints[25 * 3] = 1.0;
        w.add("joints", &[j, 3], &joints);
        let mut weights = vec![0.0f32; 2 * j];
        weights[25] = 1.0;
        weights[j] = 1.0;
        w.add("weights", &[2, j], &weights);
        let mut mean_l = vec![0.0f64; 45];
        mean_l[2] = std::f64::consts::FRAC_PI_2; // index1: a quarter turn about z
        w.add("hands_meanl", &[45], &mean_l);
        w.add("hands_meanr", &[45], &[0.0f64; 45]);
        let p = dir.path().join("smplx.npz");
        std::fs::write(&p, w.finish()).unwrap();
        let b = Body::load(&p, Skeleton::Smplx).unwrap();
        assert!(b.hand_mean.is_some());
        let still = SmplxMotion {
            global_orient: vec![DVec3::ZERO],
            body_pose: vec![[DVec3::ZERO; 21]],
            betas: vec![],
            transl: vec![DVec3::ZERO],
            hand_pose: vec![],
        };
        let v = &b.pose_motion(&still)[0];
        assert!(
            (v[0] - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6,
            "{:?}",
            v[0]
        );
        assert!(v[1].length() < 1e-6);
        let flat = body::pose_motion(&b.model, b.skeleton, &still);
        assert!((flat[0][0] - Vec3::new(2.0, 0.0, 0.0)).length() < 1e-6);
    }
}

#[cfg(test)]
mod shipped_body_tests {
    use super::*;
    use body::Skeleton;
    use body::clips::{CLIP_FRAMES, Clip, grounded};
    use body::parts::code;
    use glam::Vec3;

    #[test]
    fn the_shipped_body_has_mirrored_usable_parts() {
        let b = Body::shipped();
        assert_eq!(b.model.joint_count(), 53);
        assert!(b.model.template.len() > 2000 && b.model.template.len() < 10_000);
        let count = |c: u8| b.part_labels.iter().filter(|&&l| l == c).count();
        assert!(b.part_labels.iter().all(|&l| l <= code::TORSO));
        for (l, r) in [(0u8, 1u8), (2, 3), (4, 5), (6, 7), (8, 9)] {
            let (nl, nr) = (count(l), count(r));
            assert!(nl >= 40, "part {l} has only {nl} vertices");
            let ratio = nl as f64 / nr as f64;
            assert!((0.9..=1.1).contains(&ratio), "parts {l}/{r}: {nl} vs {nr}");
        }
        assert!(count(code::HEAD) > 100 && count(code::HIPS) > 20);
        // The left hand is on the body's left (+x), the head on top.
        let mean = |c: u8| {
            let (s, n) = b
                .model
                .template
                .iter()
                .zip(&b.part_labels)
                .filter(|(_, l)| **l == c)
                .fold((Vec3::ZERO, 0.0), |(s, n), (p, _)| (s + *p, n + 1.0));
            s / n
        };
        assert!(mean(code::LEFT_HAND).x > 0.3 && mean(code::RIGHT_HAND).x < -0.3);
        assert!(mean(code::HEAD).y > mean(code::HIPS).y + 0.4);
        assert!(mean(code::LEFT_FOOT).y < mean(code::LEFT_LEG).y);
    }

    #[test]
    fn the_shipped_body_is_one_closed_surface_without_repeated_faces() {
        let b = Body::shipped();
        let faces = &b.model.faces;
        assert_eq!((b.model.template.len(), faces.len()), (3450, 6896));
        // no two faces on the same three vertices (a repeated face, of either winding, is what
        // glTF importers drop and OBJ importers keep)
        let mut sets: Vec<[u32; 3]> = faces
            .iter()
            .map(|f| {
                let mut s = *f;
                s.sort_unstable();
                s
            })
            .collect();
        sets.sort_unstable();
        assert!(sets.windows(2).all(|w| w[0] != w[1]), "a repeated face");
        // every edge in exactly two faces, once in each direction (closed, consistently wound)
        let mut directed: Vec<(u32, u32)> = faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .collect();
        directed.sort_unstable();
        assert!(
            directed.windows(2).all(|w| w[0] != w[1]),
            "an edge used twice one way"
        );
        for &(a, c) in &directed {
            assert!(
                directed.binary_search(&(c, a)).is_ok(),
                "edge {a}-{c} is open"
            );
        }
        // every vertex on some face
        let mut used = vec![false; b.model.template.len()];
        for &i in faces.iter().flatten() {
            used[i as usize] = true;
        }
        assert!(used.iter().all(|&u| u), "a vertex no face uses");
        // part sizes (docs/bodies.md §4)
        let count = |c: u8| b.part_labels.iter().filter(|&&l| l == c).count();
        let counts: Vec<usize> = (0..=code::TORSO).map(count).collect();
        assert_eq!(
            counts,
            [372, 372, 94, 94, 49, 49, 183, 183, 298, 298, 1053, 86, 319],
            "hands, arms, shoulders, legs, feet (left, right), head, hips, torso"
        );
    }

    #[test]
    fn the_smplx_zero_pose_puts_the_shipped_body_in_a_t_pose() {
        let b = Body::shipped();
        let names = Skeleton::HoipageBody.joint_names();
        let at = |n: &str| names.iter().position(|&m| m == n).unwrap();
        let rest = b.model.shape(&[]).joints;
        // At rest (an A-pose) the left hand hangs well below the shoulder...
        assert!(rest[at("hand_l")].y < rest[at("upperarm_l")].y - 0.2);
        let zero = SmplxMotion {
            global_orient: vec![DVec3::ZERO],
            body_pose: vec![[DVec3::ZERO; 21]],
            betas: vec![],
            transl: vec![DVec3::ZERO],
            hand_pose: vec![],
        };
        let j = body::motion::posed_joints(&b.model, b.skeleton, &zero, 0);
        // ...driven by SMPL-X's zero pose the arm is horizontal along +x.
        for (s, dir) in [("l", 1.0), ("r", -1.0)] {
            let shoulder = j[at(&format!("upperarm_{s}"))];
            for child in ["lowerarm", "hand"] {
                let d = (j[at(&format!("{child}_{s}"))] - shoulder).normalize();
                assert!(d.x * dir > 0.999, "{child}_{s}: {d:?}");
            }
        }
        // Legs and spine were not touched.
        assert!((j[at("calf_l")] - rest[at("calf_l")]).length() < 1e-9);
    }

    #[test]
    fn every_clip_keeps_its_feet_on_the_ground_and_moves_smoothly() {
        let b = Body::shipped();
        for clip in Clip::ALL {
            let m = grounded(&b.model, b.skeleton, &clip.motion());
            assert_eq!(m.frame_count(), CLIP_FRAMES);
            let frames = b.pose_motion(&m);
            let mut worst = 0.0f32;
            for (t, f) in frames.iter().enumerate() {
                let low = f.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
                assert!(
                    low.abs() < 1e-4,
                    "{} frame {t}: lowest vertex at {low}",
                    clip.name()
                );
                if t > 0 {
                    let step = f
                        .iter()
                        .zip(&frames[t - 1])
                        .map(|(a, b)| a.distance(*b))
                        .fold(0.0, f32::max);
                    worst = worst.max(step);
                }
            }
            // At 8 fps no vertex moves more than 0.3 m between frames (≈ 2.4 m/s).
            // At 8 fps a swinging foot of the 0.7 m/s walk moves 0.39 m between frames; a
            // flipped axis-angle or a grounding jump would be far more.
            assert!(worst < 0.45, "{}: a vertex jumps {worst} m", clip.name());
        }
        // The clips do what their names say.
        let hands = |clip: Clip, t: usize| {
            let m = grounded(&b.model, b.skeleton, &clip.motion());
            let j = body::motion::posed_joints(&b.model, b.skeleton, &m, t);
            (j[8], j[27], j[1])
        };
        let (_, _, start) = hands(Clip::Walk, 0);
        let (_, _, end) = hands(Clip::Walk, 48);
        assert!(end.z - start.z > 3.0, "walks forward");
        let (l, r, pelvis) = hands(Clip::StandHold, 20);
        assert!(
            l.z > pelvis.z + 0.2 && r.z > pelvis.z + 0.2,
            "hands in front"
        );
        assert!(
            (l.x - r.x) > 0.3 && (l.x - r.x) < 0.8,
            "two hands apart: {l:?} {r:?}"
        );
        let (l, _, _) = hands(Clip::Lift, 22);
        assert!(l.y < 0.3, "reaches the floor: {l:?}");
        let (_, _, seated) = hands(Clip::Sit, 48);
        let (_, _, standing) = hands(Clip::Sit, 0);
        assert!(
            standing.y - seated.y > 0.3,
            "sits down: {standing:?} → {seated:?}"
        );
    }

    #[test]
    fn motions_round_trip_and_bad_arrays_name_themselves() {
        let dir = tempfile::tempdir().unwrap();
        let m = Clip::Walk.motion();
        let p = dir.path().join("motion.npz");
        std::fs::write(&p, encode_motion(&m)).unwrap();
        assert_eq!(read_motion(&p).unwrap(), m);
        let mut w = NpzWriter::new();
        w.add("global_orient", &[2, 3], &[0.0f64; 6]);
        w.add("body_pose", &[2, 60], &[0.0f64; 120]);
        w.add("transl", &[2, 3], &[0.0f64; 6]);
        std::fs::write(&p, w.finish()).unwrap();
        let e = read_motion(&p).unwrap_err().to_string();
        assert!(
            e.contains("motion.npz") && e.contains("body_pose") && e.contains("63"),
            "{e}"
        );
    }

    #[test]
    fn hand_poses_round_trip_and_move_the_fingers() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("motion.npz");
        let mut m = Clip::StandHold.motion();
        let frames = m.frame_count();
        m.hand_pose = (0..frames)
            .map(|t| {
                let mut h = [DVec3::ZERO; 30];
                h[3] = DVec3::new(0.0, 0.0, 0.1 + 0.01 * t as f64); // left middle1
                h[18] = DVec3::new(0.0, 0.0, -0.3); // right middle1
                h
            })
            .collect();
        std::fs::write(&p, encode_motion(&m)).unwrap();
        assert_eq!(read_motion(&p).unwrap(), m);
        // The fingers move; nothing else does.
        let b = Body::shipped();
        let rest = SmplxMotion {
            hand_pose: Vec::new(),
            ..m.clone()
        };
        let (a, z) = (&b.pose_motion(&m)[0], &b.pose_motion(&rest)[0]);
        let hands = [code::LEFT_HAND, code::RIGHT_HAND];
        let mut moved_hand = 0.0f32;
        let mut moved_other = 0.0f32;
        for ((p, q), l) in a.iter().zip(z).zip(&b.part_labels) {
            let d = (*p - *q).length();
            if hands.contains(l) {
                moved_hand = moved_hand.max(d);
            } else {
                moved_other = moved_other.max(d);
            }
        }
        assert!(
            moved_hand > 0.005 && moved_other < 1e-4,
            "{moved_hand} {moved_other}"
        );
        // One hand without the other is an error naming the missing array.
        let mut w = NpzWriter::new();
        w.add("global_orient", &[1, 3], &[0.0f64; 3]);
        w.add("body_pose", &[1, 63], &[0.0f64; 63]);
        w.add("transl", &[1, 3], &[0.0f64; 3]);
        w.add("left_hand_pose", &[1, 45], &[0.0f64; 45]);
        std::fs::write(&p, w.finish()).unwrap();
        let e = read_motion(&p).unwrap_err().to_string();
        assert!(e.contains("right_hand_pose"), "{e}");
    }
}
