//! Query throughput, each against a baseline measured in the same run:
//! exact closest point and exact signed distance against parry3d on the same points (with the
//! answers checked equal first), grid sampling with gradient, and k-d tree nearest neighbours
//! against brute force. All single-threaded.
//!
//! Run: `cargo bench -p geom`

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use geom::query::{KdTree, MeshBvh, MeshSdf, PointBuckets2};
use geom::shapes::{box_mesh, uv_sphere};
use geom::{DistanceGrid, Rng, TriMesh};
use glam::{DVec3, Vec3};
use parry3d::query::PointQuery;
use parry3d::shape::{TriMesh as ParryMesh, TriMeshFlags};
use std::hint::black_box;

fn points(n: usize, lo: Vec3, hi: Vec3, seed: u64) -> Vec<Vec3> {
    let mut r = Rng::new(seed);
    (0..n)
        .map(|_| {
            Vec3::new(
                r.uniform(lo.x as f64, hi.x as f64) as f32,
                r.uniform(lo.y as f64, hi.y as f64) as f32,
                r.uniform(lo.z as f64, hi.z as f64) as f32,
            )
        })
        .collect()
}

fn parry_mesh(mesh: &TriMesh) -> ParryMesh {
    ParryMesh::with_flags(
        mesh.positions().to_vec(),
        mesh.triangles().to_vec(),
        TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
    )
    .expect("a valid mesh")
}

fn meshes() -> Vec<(&'static str, TriMesh)> {
    vec![
        // 6 × 2 × 92² = 101,568 triangles; 2 × 160 × 159 = 50,880 triangles.
        (
            "box_101k",
            box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.5, 0.2), 92),
        ),
        ("sphere_51k", uv_sphere(Vec3::ZERO, 0.4, 160, 160)),
    ]
}

fn distance_queries(c: &mut Criterion) {
    for (name, mesh) in meshes() {
        let (lo, hi) = mesh.bounds();
        let margin = (hi - lo) * 0.2;
        let qs = points(20_000, lo - margin, hi + margin, 1);
        let ours = MeshSdf::new(&mesh);
        let bvh = MeshBvh::new(&mesh);
        let parry = parry_mesh(&mesh);
        // Same answers first: distances and signs.
        let (mut worst, mut sign_diff) = (0.0f32, 0usize);
        for &q in &qs {
            let p = parry.project_local_point(q, false);
            let d = (p.point - q).length();
            let s = ours.signed_distance(q);
            worst = worst
                .max((s.abs() - d).abs())
                .max((bvh.closest_point(q).distance() - d).abs());
            if p.is_inside != (s < 0.0) && d > 1e-6 {
                sign_diff += 1;
            }
        }
        println!(
            "{name}: {} triangles; max |distance − parry| = {worst:.2e} m; sign disagreements: {sign_diff} of {}; {}",
            mesh.triangles().len(),
            qs.len(),
            ours.report()
        );
        assert!(
            worst < 1e-5 && sign_diff == 0,
            "answers differ from parry3d"
        );

        let mut g = c.benchmark_group(format!("closest_point/{name}"));
        g.throughput(Throughput::Elements(qs.len() as u64));
        g.bench_function("hoipage", |b| {
            b.iter(|| {
                qs.iter()
                    .map(|&q| bvh.closest_point(q).distance_squared)
                    .sum::<f32>()
            })
        });
        g.bench_function("parry3d", |b| {
            b.iter(|| {
                qs.iter()
                    .map(|&q| parry.project_local_point(q, false).point.x)
                    .sum::<f32>()
            })
        });
        g.finish();
        let mut g = c.benchmark_group(format!("signed_distance/{name}"));
        g.throughput(Throughput::Elements(qs.len() as u64));
        g.bench_function("hoipage", |b| {
            b.iter(|| qs.iter().map(|&q| ours.signed_distance(q)).sum::<f32>())
        });
        g.bench_function("parry3d", |b| {
            b.iter(|| {
                qs.iter()
                    .map(|&q| {
                        let p = parry.project_local_point(q, false);
                        let d = (p.point - q).length();
                        if p.is_inside { -d } else { d }
                    })
                    .sum::<f32>()
            })
        });
        g.finish();
    }
}

fn grid_sampling(c: &mut Criterion) {
    let sdf = MeshSdf::new(&box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.5, 0.2), 8));
    let (grid, report) =
        DistanceGrid::signed_from_mesh(&sdf, DVec3::splat(-0.6), DVec3::splat(0.6), [64, 64, 64])
            .unwrap();
    println!(
        "64³ signed grid: built in {:.3} s ({} threads), {} KiB",
        report.seconds,
        rayon::current_num_threads(),
        report.bytes / 1024
    );
    let qs: Vec<DVec3> = points(1_000_000, Vec3::splat(-0.55), Vec3::splat(0.55), 2)
        .iter()
        .map(|p| p.as_dvec3())
        .collect();
    let mut g = c.benchmark_group("grid_sample_with_gradient");
    g.throughput(Throughput::Elements(qs.len() as u64));
    g.bench_function("hoipage", |b| {
        b.iter(|| {
            let mut acc = DVec3::ZERO;
            for &q in &qs {
                let (v, grad) = grid.sample_with_gradient(q);
                acc += grad * v;
            }
            acc
        })
    });
    // Coherent access, as at a body's vertices in mesh order: the same points sorted along x.
    let mut sorted = qs.clone();
    sorted.sort_by(|a, b| a.x.total_cmp(&b.x));
    g.bench_function("hoipage_coherent", |b| {
        b.iter(|| {
            let mut acc = DVec3::ZERO;
            for &q in &sorted {
                let (v, grad) = grid.sample_with_gradient(q);
                acc += grad * v;
            }
            acc
        })
    });
    // Baseline in the same run: the exact signed distance per point (what the grid replaces).
    let few: Vec<Vec3> = qs[..20_000].iter().map(|q| q.as_vec3()).collect();
    g.throughput(Throughput::Elements(few.len() as u64));
    g.bench_function("exact_sdf_baseline", |b| {
        b.iter(|| few.iter().map(|&q| sdf.signed_distance(q)).sum::<f32>())
    });
    g.finish();
}

fn nearest_neighbours(c: &mut Criterion) {
    let cloud: Vec<[f64; 3]> = points(5_000, Vec3::splat(-0.5), Vec3::splat(0.5), 3)
        .iter()
        .map(|p| p.as_dvec3().to_array())
        .collect();
    let qs: Vec<[f64; 3]> = points(2_000, Vec3::splat(-0.6), Vec3::splat(0.6), 4)
        .iter()
        .map(|p| p.as_dvec3().to_array())
        .collect();
    let tree = KdTree::new(&cloud);
    let mut g = c.benchmark_group("nearest_3d_5k");
    g.throughput(Throughput::Elements(qs.len() as u64));
    g.bench_function("kd_tree", |b| {
        b.iter(|| qs.iter().map(|q| tree.nearest(q).unwrap().1).sum::<f64>())
    });
    g.bench_function("brute_force", |b| {
        b.iter(|| {
            qs.iter()
                .map(|q| {
                    cloud
                        .iter()
                        .map(|p| {
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
                        })
                        .fold(f64::INFINITY, f64::min)
                })
                .sum::<f64>()
        })
    });
    g.bench_function("build", |b| {
        b.iter_batched(
            || cloud.clone(),
            |c| black_box(KdTree::new(&c)),
            BatchSize::LargeInput,
        )
    });
    // kiddo (a well-kept k-d tree crate) on the same points and queries: the justification
    // for keeping our own tree (crates/geom/README.md).
    let kiddo_tree: kiddo::ImmutableKdTree<f64, 3> =
        kiddo::ImmutableKdTree::new_from_slice(&cloud).expect("kiddo builds");
    g.bench_function("kiddo_immutable", |b| {
        b.iter(|| kiddo_nearest_sum(&kiddo_tree, &qs))
    });
    g.bench_function("kiddo_build", |b| {
        b.iter_batched(
            || cloud.clone(),
            |c| {
                black_box(
                    kiddo::ImmutableKdTree::<f64, 3>::new_from_slice(&c).expect("kiddo builds"),
                )
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// kiddo's exact nearest neighbour of every query, summed (what the k-d tree benches time).
fn kiddo_nearest_sum<const K: usize>(
    tree: &kiddo::ImmutableKdTree<f64, K>,
    queries: &[[f64; K]],
) -> f64 {
    queries
        .iter()
        .map(|q| {
            tree.query(q)
                .nearest_one::<kiddo::SquaredEuclidean<f64>>()
                .execute()
                .distance
        })
        .sum()
}

/// A surface cloud (the shape of an object's canonical points) with queries 1 cm and 20 cm off
/// it: the objective's observed points near a good pose, and the same at a poor start, where a
/// nearest-neighbour ball is wide.
fn nearest_neighbours_surface(c: &mut Criterion) {
    let mut r = Rng::new(7);
    let mut on_sphere = |radius: f64| {
        let d = DVec3::new(r.normal(), r.normal(), r.normal()).normalize_or(DVec3::X);
        (d * radius).to_array()
    };
    let cloud: Vec<[f64; 3]> = (0..5_000).map(|_| on_sphere(0.3)).collect();
    let near: Vec<[f64; 3]> = (0..2_000).map(|_| on_sphere(0.31)).collect();
    let far: Vec<[f64; 3]> = (0..2_000).map(|_| on_sphere(0.5)).collect();
    let tree = KdTree::new(&cloud);
    let kiddo_tree: kiddo::ImmutableKdTree<f64, 3> =
        kiddo::ImmutableKdTree::new_from_slice(&cloud).expect("kiddo builds");
    let mut g = c.benchmark_group("nearest_3d_surface_5k");
    g.throughput(Throughput::Elements(near.len() as u64));
    for (name, qs) in [("1cm", &near), ("20cm", &far)] {
        g.bench_function(format!("kd_tree_{name}"), |b| {
            b.iter(|| qs.iter().map(|q| tree.nearest(q).unwrap().1).sum::<f64>())
        });
        g.bench_function(format!("kiddo_immutable_{name}"), |b| {
            b.iter(|| kiddo_nearest_sum(&kiddo_tree, qs))
        });
    }
    g.finish();
}

fn nearest_neighbours_2d(c: &mut Criterion) {
    // Projected object points against mask pixels: the shape of the 2D fitting terms.
    let flat: Vec<[f64; 2]> = points(5_000, Vec3::splat(0.0), Vec3::new(700.0, 480.0, 0.0), 5)
        .iter()
        .map(|p| [p.x as f64, p.y as f64])
        .collect();
    let pix: Vec<[f64; 2]> = points(2_000, Vec3::splat(0.0), Vec3::new(700.0, 480.0, 0.0), 6)
        .iter()
        .map(|p| [p.x.round() as f64, p.y.round() as f64])
        .collect();
    let tree = KdTree::new(&flat);
    let mut g = c.benchmark_group("nearest_2d_5k");
    g.throughput(Throughput::Elements(pix.len() as u64));
    g.bench_function("kd_tree", |b| {
        b.iter(|| pix.iter().map(|q| tree.nearest(q).unwrap().1).sum::<f64>())
    });
    // The 2D terms' own structure: rebuilt per frame, queried by every mask pixel; pixels 0 and
    // 60 px off the projected cloud (a fit near its answer, and at a poor start).
    let flat_points: Vec<glam::DVec2> = flat.iter().map(|p| glam::DVec2::from_array(*p)).collect();
    let buckets = PointBuckets2::new(&flat_points, 3.0);
    let far: Vec<glam::DVec2> = pix
        .iter()
        .map(|p| glam::DVec2::new(p[0] * 0.3 + 760.0, p[1]))
        .collect();
    g.bench_function("buckets", |b| {
        b.iter(|| {
            pix.iter()
                .map(|q| buckets.nearest(glam::DVec2::from_array(*q)).unwrap().1)
                .sum::<f64>()
        })
    });
    g.bench_function("buckets_60px_off", |b| {
        b.iter(|| {
            far.iter()
                .map(|&q| buckets.nearest(q).unwrap().1)
                .sum::<f64>()
        })
    });
    // The same far pixels in raster order, each search starting from the previous answer (as
    // the 2D terms query a mask).
    let mut raster = far.clone();
    raster.sort_by(|a, b| a.y.total_cmp(&b.y).then(a.x.total_cmp(&b.x)));
    g.bench_function("buckets_60px_off_raster_hinted", |b| {
        b.iter(|| {
            let mut hint = None;
            raster
                .iter()
                .map(|&q| {
                    let (j, d) = buckets.nearest_from(q, hint).unwrap();
                    hint = Some((j, flat_points[j]));
                    d
                })
                .sum::<f64>()
        })
    });
    g.bench_function("buckets_60px_off_raster", |b| {
        b.iter(|| {
            raster
                .iter()
                .map(|&q| buckets.nearest(q).unwrap().1)
                .sum::<f64>()
        })
    });
    g.bench_function("buckets_rebuild", |b| {
        let pts: Vec<glam::DVec2> = flat.iter().map(|p| glam::DVec2::from_array(*p)).collect();
        let mut bk = PointBuckets2::default();
        b.iter(|| {
            bk.rebuild(&pts, 3.0);
            black_box(&bk);
        })
    });
    let kiddo_tree: kiddo::ImmutableKdTree<f64, 2> =
        kiddo::ImmutableKdTree::new_from_slice(&flat).expect("kiddo builds");
    g.bench_function("kiddo_immutable", |b| {
        b.iter(|| kiddo_nearest_sum(&kiddo_tree, &pix))
    });
    g.bench_function("brute_force", |b| {
        b.iter(|| {
            pix.iter()
                .map(|q| {
                    flat.iter()
                        .map(|p| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
                        .fold(f64::INFINITY, f64::min)
                })
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = distance_queries, grid_sampling, nearest_neighbours, nearest_neighbours_surface, nearest_neighbours_2d
}
criterion_main!(benches);
