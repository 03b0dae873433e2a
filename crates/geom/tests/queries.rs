//! Accelerated queries against brute force: closest point, signed distance (both sign methods,
//! on clean and on broken meshes), and analytic signed distances of a box and a sphere.

use geom::mesh::TriMesh;
use geom::query::sdf::exact_winding_number;
use geom::query::{
    MeshBvh, MeshSdf, SignMethod, closest_point_on_triangle, closest_point_on_triangle_f64,
};
use geom::shapes::{box_mesh, uv_sphere};
use geom::{DistanceGrid, Rng};
use glam::{DVec3, Vec3, Vec3A};
use proptest::prelude::*;
use std::path::Path;

fn brute_distance_squared(mesh: &TriMesh, p: Vec3) -> f32 {
    (0..mesh.triangles().len())
        .map(|t| {
            let [a, b, c] = mesh.triangle(t).map(Vec3A::from);
            let (q, _, _) = closest_point_on_triangle(p.into(), a, b, c);
            (q - Vec3A::from(p)).length_squared()
        })
        .fold(f32::INFINITY, f32::min)
}

fn brute_inside(mesh: &TriMesh, p: Vec3) -> bool {
    let corners: Vec<[Vec3A; 3]> = (0..mesh.triangles().len())
        .map(|t| mesh.triangle(t).map(Vec3A::from))
        .collect();
    exact_winding_number(&corners, p.into()) >= 0.5
}

fn soup(points: Vec<[f32; 3]>, tris: Vec<[u32; 3]>) -> TriMesh {
    TriMesh::new(
        Path::new("soup"),
        points.into_iter().map(Vec3::from).collect(),
        tris,
    )
    .unwrap()
}

fn box_sdf(p: Vec3, half: Vec3) -> f32 {
    let q = p.abs() - half;
    q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
}

fn random_points(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<Vec3> {
    let mut r = Rng::new(seed);
    (0..n)
        .map(|_| {
            Vec3::new(
                r.uniform(lo as f64, hi as f64) as f32,
                r.uniform(lo as f64, hi as f64) as f32,
                r.uniform(lo as f64, hi as f64) as f32,
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn closest_point_matches_brute_force_on_triangle_soups(
        pts in prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 3..60),
        raw in prop::collection::vec(prop::array::uniform3(0u32..1000), 1..80),
        queries in prop::collection::vec(prop::array::uniform3(-2.0f32..2.0), 1..20),
        radius in 0.05f32..1.5,
    ) {
        // Soups include degenerate (repeated index) and duplicate triangles.
        let n = pts.len() as u32;
        let tris: Vec<[u32; 3]> = raw.iter().map(|t| t.map(|i| i % n)).collect();
        let mesh = soup(pts, tris);
        let bvh = MeshBvh::new(&mesh);
        for q in queries {
            let q = Vec3::from(q);
            let want = brute_distance_squared(&mesh, q);
            let got = bvh.closest_point(q);
            prop_assert!((got.distance_squared - want).abs() <= 1e-5 * (1.0 + want), "{} vs {}", got.distance_squared, want);
            let [a, b, c] = mesh.triangle(got.triangle as usize);
            let on = a * got.barycentric[0] + b * got.barycentric[1] + c * got.barycentric[2];
            prop_assert!((on - got.point).length() < 1e-4);
            match bvh.closest_point_within(q, radius) {
                Some(h) => prop_assert!(h.distance_squared <= radius * radius * (1.0 + 1e-5)),
                None => prop_assert!(want >= radius * radius * (1.0 - 1e-5)),
            }
        }
    }

    #[test]
    fn signed_distance_matches_brute_force_on_closed_meshes(seed in 0u64..10_000, n in 1usize..4) {
        // A randomly placed box and sphere: two disjoint closed shells.
        let mut r = Rng::new(seed);
        let half = Vec3::new(r.uniform(0.1, 0.5) as f32, r.uniform(0.1, 0.5) as f32, r.uniform(0.1, 0.5) as f32);
        let b = box_mesh(Vec3::new(-0.8, 0.0, 0.0), half, n);
        let s = uv_sphere(Vec3::new(0.8, 0.0, 0.0), 0.3, 6, 9);
        let mesh = geom::shapes::merge(&[("box", b), ("sphere", s)]);
        let sdf = MeshSdf::new(&mesh);
        prop_assert_eq!(sdf.report().method, SignMethod::PseudoNormals);
        let wn = MeshSdf::with_method(&mesh, SignMethod::WindingNumber);
        for q in random_points(40, -1.5, 1.5, seed) {
            let d = brute_distance_squared(&mesh, q).sqrt();
            let want = if brute_inside(&mesh, q) { -d } else { d };
            let got = sdf.signed_distance(q);
            prop_assert!((got - want).abs() < 1e-5, "pseudo-normals at {q}: {got} vs {want}");
            if d > 1e-3 {
                prop_assert!((wn.signed_distance(q) - want).abs() < 1e-5, "winding at {q}");
            }
        }
    }
}

#[test]
fn box_sdf_is_exact_with_both_sign_methods() {
    let half = Vec3::new(0.3, 0.5, 0.2);
    // 6 faces × 2 × 20² = 4,800 triangles.
    let mesh = box_mesh(Vec3::ZERO, half, 20);
    for method in [SignMethod::PseudoNormals, SignMethod::WindingNumber] {
        let sdf = MeshSdf::with_method(&mesh, method);
        let mut worst = 0.0f32;
        let mut sign_errors = 0;
        for p in random_points(4000, -0.8, 0.8, 11) {
            let want = box_sdf(p, half);
            let got = sdf.signed_distance(p);
            worst = worst.max((got.abs() - want.abs()).abs());
            if want.abs() > 1e-5 && got.signum() != want.signum() {
                sign_errors += 1;
            }
        }
        assert!(worst < 1e-5, "{method:?}: max |d| error {worst}");
        assert_eq!(sign_errors, 0, "{method:?}");
    }
    assert_eq!(
        MeshSdf::new(&mesh).report().method,
        SignMethod::PseudoNormals
    );
}

#[test]
fn sphere_sdf_is_within_the_tessellation_error() {
    let (rings, segments, r) = (48, 96, 0.5f32);
    let mesh = uv_sphere(Vec3::ZERO, r, rings, segments);
    // Largest gap between the polyhedron and the sphere (the sagitta of the longest chord).
    let chord = 2.0
        * r
        * (std::f32::consts::PI / rings as f32)
            .sin()
            .max((std::f32::consts::PI / segments as f32).sin());
    let sagitta = r - (r * r - chord * chord / 4.0).sqrt();
    let sdf = MeshSdf::new(&mesh);
    for p in random_points(4000, -1.0, 1.0, 5) {
        let want = p.length() - r;
        let got = sdf.signed_distance(p);
        assert!(
            (got - want).abs() <= sagitta * 1.01 + 1e-6,
            "{p}: {got} vs {want}"
        );
        if want.abs() > sagitta {
            assert_eq!(got.signum(), want.signum(), "{p}");
        }
    }
}

fn remove_faces(mesh: &TriMesh, drop: impl Fn(usize) -> bool) -> TriMesh {
    let tris = mesh
        .triangles()
        .iter()
        .enumerate()
        .filter(|(t, _)| !drop(*t))
        .map(|(_, t)| *t)
        .collect();
    TriMesh::new(Path::new("edited"), mesh.positions().to_vec(), tris).unwrap()
}

fn edit_faces(mesh: &TriMesh, f: impl Fn(usize, [u32; 3]) -> Vec<[u32; 3]>) -> TriMesh {
    let tris = mesh
        .triangles()
        .iter()
        .enumerate()
        .flat_map(|(t, tri)| f(t, *tri))
        .collect();
    TriMesh::new(Path::new("edited"), mesh.positions().to_vec(), tris).unwrap()
}

/// Fraction of points (away from the surface) whose sign is right, judged by the box's analytic SDF.
fn sign_accuracy(sdf: &MeshSdf, half: Vec3, keep: impl Fn(Vec3) -> bool) -> f64 {
    let pts: Vec<Vec3> = random_points(3000, -0.8, 0.8, 3)
        .into_iter()
        .filter(|p| box_sdf(*p, half).abs() > 0.02 && keep(*p))
        .collect();
    let right = pts
        .iter()
        .filter(|&&p| sdf.signed_distance(p).signum() == box_sdf(p, half).signum())
        .count();
    right as f64 / pts.len() as f64
}

#[test]
fn broken_meshes_still_get_the_right_sign() {
    let half = Vec3::new(0.3, 0.4, 0.25);
    let clean = box_mesh(Vec3::ZERO, half, 6);

    // Every other face flipped: orientation is repaired, pseudo-normals stay exact.
    let flipped = edit_faces(&clean, |t, [a, b, c]| {
        vec![if t % 3 == 0 { [a, c, b] } else { [a, b, c] }]
    });
    let sdf = MeshSdf::new(&flipped);
    assert!(sdf.report().check.misoriented_edges > 0);
    assert!(sdf.report().flipped_triangles > 0);
    assert_eq!(sdf.report().method, SignMethod::PseudoNormals);
    assert_eq!(sign_accuracy(&sdf, half, |_| true), 1.0);

    // Inside-out: the whole shell is flipped back.
    let inverted = edit_faces(&clean, |_, [a, b, c]| vec![[a, c, b]]);
    assert_eq!(sign_accuracy(&MeshSdf::new(&inverted), half, |_| true), 1.0);

    // Duplicate and degenerate triangles are dropped.
    let messy = edit_faces(&clean, |t, [a, b, c]| {
        if t % 5 == 0 {
            vec![[a, b, c], [b, c, a], [a, a, b]]
        } else {
            vec![[a, b, c]]
        }
    });
    let sdf = MeshSdf::new(&messy);
    assert!(
        sdf.report().check.duplicate_triangles > 0 && sdf.report().check.degenerate_triangles > 0
    );
    assert_eq!(sdf.report().method, SignMethod::PseudoNormals);
    assert_eq!(sign_accuracy(&sdf, half, |_| true), 1.0);

    // A hole in the +z face: winding numbers, right away from the hole.
    let holed = remove_faces(&clean, |t| {
        let c = clean.triangle(t).iter().fold(Vec3::ZERO, |s, &p| s + p) / 3.0;
        c.z > half.z - 1e-4 && c.x.abs() < 0.15 && c.y.abs() < 0.15
    });
    let sdf = MeshSdf::new(&holed);
    assert!(sdf.report().check.boundary_edges > 0);
    assert_eq!(sdf.report().method, SignMethod::WindingNumber);
    let acc = sign_accuracy(&sdf, half, |p| {
        (p - Vec3::new(0.0, 0.0, half.z)).length() > 0.25
    });
    assert_eq!(acc, 1.0, "{}", sdf.report());

    // Two overlapping boxes: the union's inside, by winding numbers.
    let other = box_mesh(Vec3::new(0.2, 0.0, 0.0), half, 4);
    let both = geom::shapes::merge(&[("a", clean.clone()), ("b", other)]);
    let sdf = MeshSdf::new(&both);
    assert_eq!(sdf.report().method, SignMethod::WindingNumber);
    for p in random_points(2000, -0.8, 0.8, 9) {
        let d = box_sdf(p, half).min(box_sdf(p - Vec3::new(0.2, 0.0, 0.0), half));
        if d.abs() > 0.02 {
            assert_eq!(sdf.signed_distance(p) < 0.0, d < 0.0, "{p}");
        }
    }
}

#[test]
fn hierarchical_winding_number_is_close_to_the_exact_one() {
    let mesh = uv_sphere(Vec3::ZERO, 0.5, 20, 40);
    let holed = remove_faces(&mesh, |t| t % 17 == 0);
    let sdf = MeshSdf::with_method(&holed, SignMethod::WindingNumber);
    let corners: Vec<[Vec3A; 3]> = (0..holed.triangles().len())
        .map(|t| holed.triangle(t).map(Vec3A::from))
        .collect();
    let mut worst = 0.0f32;
    for p in random_points(500, -1.5, 1.5, 2) {
        worst = worst.max((sdf.winding_number(p) - exact_winding_number(&corners, p.into())).abs());
    }
    // First-order far field at 2 radii: a few hundredths at most, far below the ½ threshold.
    assert!(worst < 0.05, "{worst}");
}

#[test]
fn sdf_grid_of_a_box_matches_the_analytic_field() {
    let half = Vec3::new(0.3, 0.5, 0.2);
    let sdf = MeshSdf::new(&box_mesh(Vec3::ZERO, half, 4));
    let (grid, report) =
        DistanceGrid::signed_from_mesh(&sdf, DVec3::splat(-0.6), DVec3::splat(0.6), [49, 49, 49])
            .unwrap();
    assert_eq!(report.bytes, 49 * 49 * 49 * 4);
    // At nodes the grid holds the exact value; between nodes, within the interpolation error.
    let h = 1.2 / 48.0;
    for p in random_points(2000, -0.55, 0.55, 4) {
        let want = box_sdf(p, half) as f64;
        assert!((grid.sample(p.as_dvec3()) - want).abs() < h, "{p}");
    }
    assert!(
        (grid.sample(grid.node(10, 20, 30))
            - box_sdf(grid.node(10, 20, 30).as_vec3(), half) as f64)
            .abs()
            < 1e-6
    );
}

/// A ray from a uniform point of the box of half-extents `half` about the origin, along a
/// direction normalised from a uniform point of the unit cube.
fn random_ray(rng: &mut Rng, half: DVec3) -> (DVec3, DVec3) {
    let start = DVec3::new(
        rng.uniform(-half.x, half.x),
        rng.uniform(-half.y, half.y),
        rng.uniform(-half.z, half.z),
    );
    let dir = DVec3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    )
    .normalize();
    (start, dir)
}

/// A ray's exit from a box's signed grid equals a brute-force march in steps of 10 µm along the
/// same interpolated field (the first inside-to-outside crossing after the ray has been inside),
/// found or missed alike; rays from outside, from inside, through the box and past it.
#[test]
fn ray_exits_match_a_fine_march_through_the_grid() {
    let half = Vec3::new(0.3, 0.05, 0.2);
    let sdf = MeshSdf::new(&box_mesh(Vec3::ZERO, half, 4));
    let (grid, _) =
        DistanceGrid::signed_from_mesh(&sdf, DVec3::splat(-0.6), DVec3::splat(0.6), [49, 49, 49])
            .unwrap();
    let max = 1.5;
    let brute = |start: DVec3, dir: DVec3| {
        let (mut inside, mut s) = (false, 0.0);
        while s <= max {
            let v = grid.sample(start + dir * s);
            if v < 0.0 {
                inside = true;
            } else if inside {
                return Some(s);
            }
            s += 1e-5;
        }
        None
    };
    let mut rng = Rng::new(5);
    let (mut found, mut missed) = (0, 0);
    for _ in 0..300 {
        let (start, dir) = random_ray(&mut rng, DVec3::new(0.5, 0.3, 0.5));
        let traced = match grid.exit_along(start, dir, max, geom::Outside::Extend) {
            geom::RayPass::Exit(e) => Some(e),
            geom::RayPass::Inside => panic!("{start} {dir}: still inside a 10 cm box after {max}"),
            geom::RayPass::Missed => None,
            geom::RayPass::Before => panic!("{start} {dir}: no exit was asked to be beyond 0"),
        };
        match (traced, brute(start, dir)) {
            (Some(e), Some(b)) => {
                found += 1;
                assert!(
                    (e.distance - b).abs() < 2e-5,
                    "{start} {dir}: {} vs {b}",
                    e.distance
                );
                assert!(grid.sample(start + dir * e.distance).abs() < 1e-9);
                // Leaving: the field grows along the ray there.
                assert!(e.gradient.dot(dir) > 0.0);
            }
            (None, None) => missed += 1,
            (t, b) => {
                // Only a grazing pass through a sliver thinner than the march's step may differ.
                let t = t.map(|e| e.distance);
                let depth = (0..=1000)
                    .map(|i| grid.sample(start + dir * (max * i as f64 / 1000.0)))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    depth > -2e-3,
                    "{start} {dir}: traced {t:?} vs brute {b:?}, depth {depth}"
                );
            }
        }
    }
    assert!(found > 50 && missed > 50, "found {found}, missed {missed}");
}

/// An exit asked to be beyond a distance is `exit_along`'s exit (to the refinement's tolerance)
/// where that is farther, `Before` where it is nearer, and the same miss or inside answer
/// otherwise: on a box's and a sphere's signed grids, for rays from inside and outside.
#[test]
fn exits_beyond_a_distance_are_the_full_marchs_or_come_before_it() {
    let shapes = [
        box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.05, 0.2), 4),
        uv_sphere(Vec3::new(0.05, 0.0, 0.0), 0.25, 32, 16),
    ];
    let mut rng = Rng::new(11);
    let (mut same, mut before, mut other) = (0, 0, 0);
    for mesh in &shapes {
        let sdf = MeshSdf::new(mesh);
        let lo = DVec3::splat(-0.6);
        let (grid, _) = DistanceGrid::signed_from_mesh(&sdf, lo, -lo, [41, 41, 41]).unwrap();
        for _ in 0..400 {
            let (start, dir) = random_ray(&mut rng, DVec3::new(0.4, 0.3, 0.4));
            let (min, max) = (rng.uniform(0.0, 0.4), 1.2);
            let outside = geom::Outside::Extend;
            let at_start = grid.sample_with_gradient_in(start, outside);
            let full = grid.exit_along(start, dir, max, outside);
            let beyond = grid.exit_beyond(start, at_start, dir, min, max, outside);
            match (full, beyond) {
                (geom::RayPass::Exit(a), geom::RayPass::Exit(b)) => {
                    assert!(a.distance >= min, "{start} {dir}: {a:?} within {min}");
                    assert!((a.distance - b.distance).abs() < 1e-9, "{a:?} vs {b:?}");
                    assert!((a.gradient - b.gradient).length() < 1e-6, "{a:?} vs {b:?}");
                    same += 1;
                }
                (geom::RayPass::Exit(a), geom::RayPass::Before) => {
                    assert!(a.distance <= min, "{start} {dir}: {a:?} beyond {min}");
                    before += 1;
                }
                (a, b) => {
                    assert_eq!(a, b, "{start} {dir} beyond {min}");
                    assert!(!matches!(a, geom::RayPass::Exit(_) | geom::RayPass::Before));
                    other += 1;
                }
            }
        }
    }
    assert!(
        same > 50 && before > 50 && other > 50,
        "{same} exits, {before} before, {other} misses or inside"
    );
}

/// The double-precision distances equal a brute-force f64 search over every triangle of the
/// mesh's own corners (to 1e-12), and keep the sign of the analytic box field.
#[test]
fn exact_distances_hold_to_double_precision_with_the_right_sign() {
    let half = Vec3::new(0.3, 0.5, 0.2);
    let mesh = box_mesh(Vec3::ZERO, half, 6);
    let brute = |p: DVec3| {
        (0..mesh.triangles().len())
            .map(|t| {
                let [a, b, c] = mesh.triangle(t).map(|v| v.as_dvec3());
                closest_point_on_triangle_f64(p, a, b, c).0.distance(p)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let bvh = MeshBvh::new(&mesh);
    for method in [SignMethod::PseudoNormals, SignMethod::WindingNumber] {
        let sdf = MeshSdf::with_method(&mesh, method);
        for p in random_points(2000, -0.8, 0.8, 17) {
            let p = p.as_dvec3() + DVec3::splat(1e-9); // off the f32 grid
            let want = brute(p);
            let exact = sdf.signed_distance_exact(p);
            assert!(
                (exact.abs() - want).abs() < 1e-12,
                "{method:?} {p}: {exact} vs {want}"
            );
            assert!((bvh.distance_exact(p) - want).abs() < 1e-12);
            let field = box_sdf(p.as_vec3(), half);
            if field.abs() > 1e-5 {
                assert_eq!(exact < 0.0, field < 0.0, "{method:?} {p}");
            }
        }
    }
}
