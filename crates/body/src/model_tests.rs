//! Forward-pass tests on synthetic models, against a plain dense implementation.

use super::*;
use geom::Rng;
use proptest::prelude::*;

/// A random chain-and-branch skeleton over random vertices, each weighted to up to 3 joints.
fn model(seed: u64, v: usize, j: usize, shapes: usize, correctives: bool) -> BodyModel {
    let mut r = Rng::new(seed);
    let template: Vec<Vec3> = (0..v)
        .map(|_| {
            Vec3::new(
                r.uniform(-1.0, 1.0) as f32,
                r.uniform(-1.0, 1.0) as f32,
                r.uniform(-1.0, 1.0) as f32,
            )
        })
        .collect();
    let parents: Vec<i64> = (0..j)
        .map(|i| if i == 0 { -1 } else { r.below(i) as i64 })
        .collect();
    let mut weights = vec![0.0f32; v * j];
    for i in 0..v {
        let picks: Vec<usize> = (0..3).map(|_| r.below(j)).collect();
        let w: Vec<f32> = picks.iter().map(|_| r.uniform(0.1, 1.0) as f32).collect();
        let s: f32 = w.iter().sum();
        for (p, x) in picks.iter().zip(&w) {
            weights[i * j + p] += x / s;
        }
    }
    let mut regressor = vec![0.0f32; j * v];
    for row in 0..j {
        for _ in 0..4 {
            regressor[row * v + r.below(v)] += 0.25;
        }
    }
    let sd: Vec<f32> = (0..v * 3 * shapes)
        .map(|_| r.uniform(-0.1, 0.1) as f32)
        .collect();
    let pd: Vec<f32> = (0..v * 3 * 9 * (j - 1))
        .map(|_| r.uniform(-0.01, 0.01) as f32)
        .collect();
    BodyModel::new(
        template,
        vec![],
        (shapes > 0).then_some((&sd[..], shapes)),
        correctives.then_some(&pd[..]),
        RestJoints::Regressor(&regressor),
        &weights,
        &parents,
    )
    .unwrap()
}

/// The forward pass written out per vertex with dense arrays, for comparison.
fn brute(m: &BodyModel, betas: &[f64], pose: &[DVec3], tr: DVec3) -> Vec<DVec3> {
    let v = m.template.len();
    let j = m.joint_count();
    let mut shaped: Vec<DVec3> = m.template.iter().map(|p| p.as_dvec3()).collect();
    for (k, &b) in betas.iter().enumerate().take(m.shape_dirs.len()) {
        for (i, s) in shaped.iter_mut().enumerate() {
            *s += DVec3::new(
                m.shape_dirs[k][i * 3] as f64,
                m.shape_dirs[k][i * 3 + 1] as f64,
                m.shape_dirs[k][i * 3 + 2] as f64,
            ) * b;
        }
    }
    let joints: Vec<DVec3> = (0..j)
        .map(|r| match &m.joints {
            JointSource::Regressor(rows) => rows[r]
                .iter()
                .fold(DVec3::ZERO, |s, &(i, w)| s + shaped[i as usize] * w as f64),
            JointSource::Fixed(p) => p[r],
        })
        .collect();
    let rot: Vec<DMat3> = (0..j)
        .map(|i| rodrigues(pose.get(i).copied().unwrap_or(DVec3::ZERO)))
        .collect();
    let mut posed = shaped.clone();
    if !m.pose_dirs.is_empty() {
        // The model keeps each row padded to whole vectors (the padding is zeros).
        let stride = corrective::stride(9 * (j - 1));
        let feature: Vec<f64> = rot[1..]
            .iter()
            .flat_map(|r| {
                let d = *r - DMat3::IDENTITY;
                (0..3).flat_map(move |row| (0..3).map(move |col| d.col(col)[row]))
            })
            .collect();
        for (i, p) in posed.iter_mut().enumerate() {
            for c in 0..3 {
                p[c] += feature
                    .iter()
                    .enumerate()
                    .map(|(k, f)| f * m.pose_dirs[(i * 3 + c) * stride + k] as f64)
                    .sum::<f64>();
            }
        }
    }
    let mut g: Vec<DMat4> = Vec::new();
    for i in 0..j {
        let p = m.parents[i];
        let off = if p < 0 {
            joints[i]
        } else {
            joints[i] - joints[p as usize]
        };
        let l = DMat4::from_mat3_translation(rot[i], off);
        g.push(if p < 0 { l } else { g[p as usize] * l });
    }
    (0..v)
        .map(|i| {
            m.weights[i].iter().fold(DVec3::ZERO, |s, &(jt, w)| {
                s + (g[jt as usize] * DMat4::from_translation(-joints[jt as usize]))
                    .transform_point3(posed[i])
                    * w as f64
            }) + tr
        })
        .collect()
}

fn pose_of(seed: u64, j: usize) -> Vec<DVec3> {
    let mut r = Rng::new(seed);
    (0..j)
        .map(|_| {
            DVec3::new(
                r.uniform(-1.0, 1.0),
                r.uniform(-1.0, 1.0),
                r.uniform(-1.0, 1.0),
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn forward_pass_matches_the_dense_reference(seed in 0u64..1000, correctives in any::<bool>()) {
        let m = model(seed, 60, 7, 3, correctives);
        let betas = [0.5, -1.0, 2.0];
        let pose = pose_of(seed + 1, 7);
        let tr = DVec3::new(0.1, -0.2, 3.0);
        let got = m.pose(&m.shape(&betas), &pose, tr);
        let want = brute(&m, &betas, &pose, tr);
        for (a, b) in got.iter().zip(&want) {
            prop_assert!((a.as_dvec3() - *b).length() < 1e-4, "{a} vs {b}");
        }
    }
}

#[test]
fn zero_pose_and_shape_give_the_template() {
    let m = model(3, 80, 9, 4, true);
    let out = m.pose(&m.shape(&[]), &[], DVec3::ZERO);
    for (a, b) in out.iter().zip(&m.template) {
        assert!((*a - *b).length() < 1e-6);
    }
}

#[test]
fn rotating_a_leaf_moves_only_its_vertices() {
    let m = model(4, 200, 8, 0, false);
    let leaf = (1..8).find(|&j| !m.parents.contains(&(j as i32))).unwrap();
    let mut pose = vec![DVec3::ZERO; 8];
    pose[leaf] = DVec3::new(0.0, 0.7, 0.0);
    let shaped = m.shape(&[]);
    let out = m.pose(&shaped, &pose, DVec3::ZERO);
    let mut moved = 0;
    for (i, (a, b)) in out.iter().zip(&m.template).enumerate() {
        let weighted = m.vertex_weights(i).iter().any(|&(j, _)| j as usize == leaf);
        if (*a - *b).length() > 1e-6 {
            assert!(weighted, "vertex {i} moved without weight on joint {leaf}");
            moved += 1;
        }
    }
    assert!(moved > 0);
}

#[test]
fn batched_frames_equal_single_frames_and_translation_is_added_last() {
    // 300 vertices: 900 corrective rows, more than one thread's share (768 rows).
    let m = model(5, 300, 6, 2, true);
    // One full batch of frames sharing each corrective row, and 6 more (tiles of 4 and of 1).
    let frames = POSE_BATCH + 6;
    let poses: Vec<Vec<DVec3>> = (0..frames as u64).map(|t| pose_of(t, 6)).collect();
    let trs: Vec<DVec3> = (0..frames)
        .map(|t| DVec3::new(t as f64, 0.0, 0.0))
        .collect();
    let batched = m.pose_frames(&[vec![0.3, 0.1]], &poses, &trs);
    assert_eq!(batched.len(), frames);
    for t in 0..frames {
        let single = m.pose(&m.shape(&[0.3, 0.1]), &poses[t], trs[t]);
        assert_eq!(batched[t], single);
        let at_origin = m.pose(&m.shape(&[0.3, 0.1]), &poses[t], DVec3::ZERO);
        assert!((single[0] - at_origin[0] - trs[t].as_vec3()).length() < 1e-5);
    }
    // Posed joints: the root joint moves only by the translation.
    let shaped = m.shape(&[0.3, 0.1]);
    let j = m.posed_joints(&shaped, &poses[2], trs[2]);
    assert!((j[0] - shaped.joints[0] - trs[2]).length() < 1e-9);
}

#[test]
fn bad_arrays_name_themselves() {
    let t = vec![Vec3::ZERO; 3];
    let e = BodyModel::new(
        t.clone(),
        vec![],
        None,
        None,
        RestJoints::Regressor(&[0.0; 5]),
        &[1.0; 3],
        &[-1],
    )
    .unwrap_err();
    assert_eq!(e.array, "J_regressor");
    let e = BodyModel::new(
        t.clone(),
        vec![[0, 1, 7]],
        None,
        None,
        RestJoints::Regressor(&[0.0; 3]),
        &[1.0; 3],
        &[-1],
    )
    .unwrap_err();
    assert_eq!(e.array, "f");
    let e = BodyModel::new(
        t.clone(),
        vec![],
        None,
        None,
        RestJoints::Regressor(&[0.0; 6]),
        &[1.0; 6],
        &[-1, 1],
    )
    .unwrap_err();
    assert_eq!(e.array, "kintree_table");
    let e = BodyModel::new(
        t,
        vec![],
        Some((&[0.0; 4], 2)),
        None,
        RestJoints::Regressor(&[0.0; 3]),
        &[1.0; 3],
        &[-1],
    )
    .unwrap_err();
    assert_eq!(e.array, "shapedirs");
}

#[test]
fn fixed_joint_positions_are_used_as_given() {
    let t = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
    let m = BodyModel::new(
        t.clone(),
        vec![[0, 1, 2]],
        None,
        None,
        RestJoints::Positions(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        &[1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
        &[-1, 0],
    )
    .unwrap();
    assert_eq!(m.shape(&[]).joints[1], DVec3::X);
    // A quarter turn of joint 1 about z moves vertex 1 (at the joint) not at all and vertex 2
    // (one unit above the origin, weighted to joint 1) to (0, 0)+(1,0)+R·(−1, 1).
    let posed = m.pose(
        &m.shape(&[]),
        &[DVec3::ZERO, DVec3::Z * std::f64::consts::FRAC_PI_2],
        DVec3::ZERO,
    );
    assert!((posed[1] - Vec3::X).length() < 1e-6);
    assert!(
        (posed[2] - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6,
        "{:?}",
        posed[2]
    );
    let e = BodyModel::new(
        t,
        vec![],
        None,
        None,
        RestJoints::Positions(&[0.0; 5]),
        &[1.0; 6],
        &[-1, 0],
    )
    .unwrap_err();
    assert_eq!(e.array, "joints");
}
