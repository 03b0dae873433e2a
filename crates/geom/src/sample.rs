//! Surface sampling: area-weighted random points with their triangle and barycentric
//! coordinates (so face or vertex labels carry over), and an even, blue-noise variant by weighted
//! sample elimination (Yuksel 2015) over random candidates.

use crate::mesh::{Labels, TriMesh};
use crate::rng::Rng;
use glam::{DVec3, Vec3};
use std::collections::{BinaryHeap, HashMap};

/// One sampled surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// The point.
    pub position: Vec3,
    /// The triangle it lies on.
    pub triangle: u32,
    /// Its barycentric coordinates in that triangle.
    pub barycentric: [f32; 3],
}

/// `count` points, each triangle chosen with probability proportional to its area. The same
/// mesh, count and seed always give the same points.
pub fn sample_surface(mesh: &TriMesh, count: usize, seed: u64) -> Vec<SurfaceSample> {
    let mut cumulative = Vec::with_capacity(mesh.triangles().len());
    let mut total = 0.0f64;
    for t in 0..mesh.triangles().len() {
        total += mesh.triangle_area(t) as f64;
        cumulative.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|_| {
            let r = rng.next_f64() * total;
            let t = cumulative
                .partition_point(|&c| c <= r)
                .min(cumulative.len() - 1);
            let (r1, r2) = (rng.next_f64().sqrt(), rng.next_f64());
            let bary = [
                (1.0 - r1) as f32,
                (r1 * (1.0 - r2)) as f32,
                (r1 * r2) as f32,
            ];
            let [a, b, c] = mesh.triangle(t);
            SurfaceSample {
                position: a * bary[0] + b * bary[1] + c * bary[2],
                triangle: t as u32,
                barycentric: bary,
            }
        })
        .collect()
}

/// `count` evenly spread points (blue noise): `candidates_per_point × count` random candidates,
/// from which the most crowded are removed one by one until `count` remain.
pub fn sample_surface_even(mesh: &TriMesh, count: usize, seed: u64) -> Vec<SurfaceSample> {
    const CANDIDATES_PER_POINT: usize = 5;
    let candidates = sample_surface(mesh, count * CANDIDATES_PER_POINT, seed);
    if candidates.len() <= count || count == 0 {
        return candidates.into_iter().take(count).collect();
    }
    let area: f64 = (0..mesh.triangles().len())
        .map(|t| mesh.triangle_area(t) as f64)
        .sum();
    // Largest radius at which `count` disks pack the area (hexagonal packing), doubled.
    let r_max = (area / (2.0 * 3f64.sqrt() * count as f64)).sqrt() as f32;
    let reach = 2.0 * r_max;
    let key = |p: Vec3| ((p / reach).floor()).as_ivec3().to_array();
    let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
    for (i, s) in candidates.iter().enumerate() {
        cells.entry(key(s.position)).or_default().push(i as u32);
    }
    let neighbours = |i: usize| {
        let p = candidates[i].position;
        let c = key(p);
        let mut out = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        for &j in list {
                            let d = (candidates[j as usize].position - p).length();
                            if j as usize != i && d < reach {
                                out.push((j, d));
                            }
                        }
                    }
                }
            }
        }
        out
    };
    let weight_of = |d: f32| (1.0 - d / reach).powi(8) as f64;
    let near: Vec<Vec<(u32, f32)>> = (0..candidates.len()).map(neighbours).collect();
    let mut weight: Vec<f64> = near
        .iter()
        .map(|n| n.iter().map(|&(_, d)| weight_of(d)).sum())
        .collect();
    let mut alive = vec![true; candidates.len()];
    // Max-heap of (weight bits, index); stale entries are skipped.
    let mut heap: BinaryHeap<(u64, u32)> = weight
        .iter()
        .enumerate()
        .map(|(i, w)| (w.to_bits(), i as u32))
        .collect();
    let mut remaining = candidates.len();
    while remaining > count {
        let Some((wbits, i)) = heap.pop() else { break };
        let i = i as usize;
        if !alive[i] || wbits != weight[i].to_bits() {
            continue;
        }
        alive[i] = false;
        remaining -= 1;
        for &(j, d) in &near[i] {
            let j = j as usize;
            if alive[j] {
                weight[j] = (weight[j] - weight_of(d)).max(0.0);
                heap.push((weight[j].to_bits(), j as u32));
            }
        }
    }
    candidates
        .into_iter()
        .zip(alive)
        .filter_map(|(s, a)| a.then_some(s))
        .collect()
}

/// At most `budget` of `points`, spread evenly: the point nearest the centre of each occupied
/// cell of a voxel grid whose cell size is shrunk until about `budget` cells are occupied.
pub fn even_point_subset(points: &[DVec3], budget: usize) -> Vec<DVec3> {
    if budget == 0 || points.len() <= budget {
        return points.to_vec();
    }
    let (lo, hi) = crate::mesh::point_bounds(points);
    let extent = (hi - lo).max(DVec3::splat(1e-9));
    // Surface points cover roughly the box's surface area: start from that cell size.
    let mut cell = ((extent.x * extent.y + extent.y * extent.z + extent.z * extent.x) * 2.0
        / budget as f64)
        .sqrt();
    let mut last: Vec<usize> = Vec::new();
    for _ in 0..60 {
        let mut best: std::collections::HashMap<[i64; 3], (f64, usize)> =
            std::collections::HashMap::new();
        for (i, p) in points.iter().enumerate() {
            let u = (*p - lo) / cell;
            let key = [u.x.floor() as i64, u.y.floor() as i64, u.z.floor() as i64];
            let centre =
                (DVec3::new(key[0] as f64, key[1] as f64, key[2] as f64) + 0.5) * cell + lo;
            let d = (*p - centre).length_squared();
            let e = best.entry(key).or_insert((f64::INFINITY, i));
            if d < e.0 {
                *e = (d, i);
            }
        }
        let mut idx: Vec<usize> = best.values().map(|&(_, i)| i).collect();
        idx.sort_unstable();
        if idx.len() > budget {
            break;
        }
        last = idx;
        cell *= 0.9;
    }
    if last.is_empty() {
        return points.to_vec();
    }
    last.into_iter().map(|i| points[i]).collect()
}

/// The label of every sample, from the mesh's per-face labels or by the nearest corner's
/// per-vertex label; `None` when the mesh has no labels.
pub fn sample_labels(mesh: &TriMesh, samples: &[SurfaceSample]) -> Option<Vec<i32>> {
    match mesh.labels.as_ref()? {
        Labels::PerFace(l) => Some(samples.iter().map(|s| l[s.triangle as usize]).collect()),
        Labels::PerVertex(l) => Some(
            samples
                .iter()
                .map(|s| {
                    let t = mesh.triangles()[s.triangle as usize];
                    let k = (0..3)
                        .max_by(|&a, &b| s.barycentric[a].total_cmp(&s.barycentric[b]))
                        .unwrap_or(0);
                    l[t[k] as usize]
                })
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::query::KdTree;
    use std::path::Path;

    fn two_squares() -> TriMesh {
        // A 1×1 square (2 triangles) and a 2×2 square (2 triangles), far apart.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(5.0, 0.0, 0.0),
            Vec3::new(7.0, 0.0, 0.0),
            Vec3::new(7.0, 2.0, 0.0),
            Vec3::new(5.0, 2.0, 0.0),
        ];
        let t = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let mut m = TriMesh::new(Path::new("squares"), p, t).unwrap();
        m.labels = Some(Labels::PerFace(vec![0, 0, 1, 1]));
        m
    }

    #[test]
    fn sampling_is_area_weighted_deterministic_and_on_the_surface() {
        let m = two_squares();
        let s = sample_surface(&m, 10000, 3);
        assert_eq!(s, sample_surface(&m, 10000, 3));
        assert_ne!(s, sample_surface(&m, 10000, 4));
        let labels = sample_labels(&m, &s).unwrap();
        let big = labels.iter().filter(|&&l| l == 1).count() as f64 / s.len() as f64;
        assert!((big - 0.8).abs() < 0.02, "{big}");
        for x in &s {
            let [a, b, c] = m.triangle(x.triangle as usize);
            let q = a * x.barycentric[0] + b * x.barycentric[1] + c * x.barycentric[2];
            assert!((q - x.position).length() < 1e-5);
            assert_eq!(labels[0] == 1, s[0].position.x >= 5.0);
        }
    }

    #[test]
    fn even_point_subsets_keep_the_budget_and_spread() {
        let m = two_squares();
        let pts: Vec<DVec3> = sample_surface(&m, 5000, 2)
            .iter()
            .map(|s| s.position.as_dvec3())
            .collect();
        let sub = even_point_subset(&pts, 500);
        assert!(sub.len() <= 500 && sub.len() >= 300, "{}", sub.len());
        assert!(sub.iter().all(|p| pts.contains(p)));
        assert_eq!(even_point_subset(&pts[..100], 500).len(), 100);
        assert_eq!(even_point_subset(&pts, 0).len(), pts.len());
        // Both squares keep points in proportion to their area (1 : 4), within a margin.
        let big = sub.iter().filter(|p| p.x >= 5.0).count() as f64 / sub.len() as f64;
        assert!((big - 0.8).abs() < 0.08, "{big}");
    }

    #[test]
    fn even_sampling_spreads_points_further_than_random() {
        let m = two_squares();
        let min_gap = |s: &[SurfaceSample]| {
            let pts: Vec<[f64; 3]> = s.iter().map(|x| x.position.as_dvec3().to_array()).collect();
            (0..pts.len())
                .map(|i| {
                    let others: Vec<[f64; 3]> = pts
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, p)| *p)
                        .collect();
                    KdTree::new(&others).nearest(&pts[i]).unwrap().1.sqrt()
                })
                .fold(f64::INFINITY, f64::min)
        };
        let even = sample_surface_even(&m, 200, 1);
        let random = sample_surface(&m, 200, 1);
        assert_eq!(even.len(), 200);
        assert_eq!(even, sample_surface_even(&m, 200, 1));
        assert!(
            min_gap(&even) > 3.0 * min_gap(&random),
            "{} vs {}",
            min_gap(&even),
            min_gap(&random)
        );
    }
}
