//! Skinning throughput on a synthetic model of SMPL-X's size (10,475 vertices, 55 joints,
//! 10 shape coefficients, 486 pose correctives; generated here), single-threaded, against a
//! dense-weights skinning loop measured in the same run.
//!
//! Also the shipped CC0 body (3,452 vertices, 53 joints, no correctives) playing a clip
//! through the SMPL-X retargeting.
//!
//! Run: `cargo bench -p body --bench skinning`

use body::{BodyModel, RestJoints};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geom::Rng;
use glam::{DMat4, DVec3, Vec3};

fn smplx_sized(correctives: bool) -> BodyModel {
    let (v, j, k) = (10_475, 55, 10);
    let mut r = Rng::new(1);
    let template: Vec<Vec3> = (0..v)
        .map(|_| {
            Vec3::new(
                r.uniform(-0.5, 0.5) as f32,
                r.uniform(-1.0, 1.0) as f32,
                r.uniform(-0.2, 0.2) as f32,
            )
        })
        .collect();
    let parents: Vec<i64> = (0..j)
        .map(|i| if i == 0 { -1 } else { r.below(i) as i64 })
        .collect();
    let mut weights = vec![0.0f32; v * j];
    for i in 0..v {
        // SMPL-X vertices have up to ~4 influences.
        for _ in 0..4 {
            weights[i * j + r.below(j)] += 0.25;
        }
    }
    let mut regressor = vec![0.0f32; j * v];
    for row in 0..j {
        for _ in 0..30 {
            regressor[row * v + r.below(v)] += 1.0 / 30.0;
        }
    }
    let sd: Vec<f32> = (0..v * 3 * k)
        .map(|_| r.uniform(-0.01, 0.01) as f32)
        .collect();
    let pd: Vec<f32> = (0..v * 3 * 486)
        .map(|_| r.uniform(-0.001, 0.001) as f32)
        .collect();
    BodyModel::new(
        template,
        vec![],
        Some((&sd, k)),
        correctives.then_some(&pd[..]),
        RestJoints::Regressor(&regressor),
        &weights,
        &parents,
    )
    .unwrap()
}

fn skinning(c: &mut Criterion) {
    let mut r = Rng::new(2);
    let pose: Vec<DVec3> = (0..55)
        .map(|_| {
            DVec3::new(
                r.uniform(-0.5, 0.5),
                r.uniform(-0.5, 0.5),
                r.uniform(-0.5, 0.5),
            )
        })
        .collect();
    let mut g = c.benchmark_group("skinned_frames_smplx_size");
    g.throughput(Throughput::Elements(1));
    for (name, correctives) in [
        ("hoipage_with_pose_correctives", true),
        ("hoipage_lbs_only", false),
    ] {
        let m = smplx_sized(correctives);
        let shaped = m.shape(&[0.5; 10]);
        g.bench_function(name, |b| b.iter(|| m.pose(&shaped, &pose, DVec3::ZERO)));
    }
    // Batched: 48 frames through pose_frames, which reads each corrective once for all of them.
    let m = smplx_sized(true);
    let poses: Vec<Vec<DVec3>> = (0..48).map(|_| pose.clone()).collect();
    g.throughput(Throughput::Elements(48));
    g.bench_function("hoipage_with_pose_correctives_batched", |b| {
        b.iter(|| m.pose_frames(&[vec![0.5; 10]], &poses, &[]))
    });
    g.throughput(Throughput::Elements(1));
    // Baseline: linear blend skinning with dense (V × J) weights, the textbook loop.
    let m = smplx_sized(false);
    let shaped = m.shape(&[0.5; 10]);
    let dense: Vec<f32> = (0..m.template.len())
        .flat_map(|v| {
            let mut row = vec![0.0f32; 55];
            for &(j, w) in m.vertex_weights(v) {
                row[j as usize] = w;
            }
            row
        })
        .collect();
    let joints = m.posed_joints(&shaped, &pose, DVec3::ZERO);
    let mats: Vec<DMat4> = joints.iter().map(|j| DMat4::from_translation(*j)).collect();
    g.bench_function("dense_lbs_baseline", |b| {
        b.iter(|| {
            shaped
                .vertices
                .iter()
                .enumerate()
                .map(|(v, p)| {
                    let mut acc = DVec3::ZERO;
                    for j in 0..55 {
                        acc += mats[j].transform_point3(p.as_dvec3()) * dense[v * 55 + j] as f64;
                    }
                    acc.as_vec3()
                })
                .collect::<Vec<Vec3>>()
        })
    });
    g.finish();
}

fn shipped_body(c: &mut Criterion) {
    let b = body::Body::shipped();
    let m = body::clips::Clip::Walk.motion();
    let mut g = c.benchmark_group("skinned_frames_shipped_body");
    g.throughput(Throughput::Elements(m.frame_count() as u64));
    g.bench_function("clip_walk_49_frames_retargeted", |bench| {
        bench.iter(|| b.pose_motion(&m))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = skinning, shipped_body
}
criterion_main!(benches);
