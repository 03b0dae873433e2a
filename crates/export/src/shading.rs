//! Shading data for exported meshes: welded vertices with angle-weighted normals, split only
//! where a crease or a change of part needs a hard edge (docs/export.md, "Shading").
//!
//! A mesh loaded from OBJ or glTF often repeats a position once per face corner; animation
//! tools then see disconnected triangles. [`shade`] welds equal positions, then gives each
//! position one output vertex per smoothing region around it: faces that meet at an edge of
//! the vertex with a dihedral angle at most the crease angle, and carry the same key (the part,
//! when parts are coloured), share a vertex and its normal.

use glam::Vec3;
use std::collections::HashMap;

/// Blender's and most tools' default auto-smooth angle is 30°; 45° keeps a 12-sided cylinder
/// (30° between faces) smooth and a box's 90° edges hard.
pub const DEFAULT_CREASE_DEG: f32 = 45.0;

/// A mesh ready for smooth shading: `indices` index `positions`/`normals`; `source[i]` is the
/// welded input position output vertex `i` came from, and `welded` lists those positions.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadedMesh {
    /// Output vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit normals, one per output vertex.
    pub normals: Vec<[f32; 3]>,
    /// Triangles over the output vertices, in the input's face order and winding.
    pub indices: Vec<[u32; 3]>,
    /// The input face each triangle of `indices` is.
    pub faces: Vec<usize>,
    /// The welded position each output vertex stands on (an index into `welded`).
    pub source: Vec<u32>,
    /// The input's distinct positions (exactly equal coordinates welded into one).
    pub welded: Vec<[f32; 3]>,
    /// Triangles over `welded`.
    pub welded_indices: Vec<[u32; 3]>,
}

/// Angle-weighted vertex normals of an indexed triangle mesh (each face's unit normal weighted
/// by the face's corner angle at the vertex; Thürmer and Wüthrich). A vertex no face with area
/// touches gets +y.
pub fn vertex_normals(positions: &[Vec3], tris: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in tris {
        let Some(v) = corners(positions, t) else {
            continue;
        };
        let Some(face) = face_normal(&v) else {
            continue;
        };
        for k in 0..3 {
            n[t[k] as usize] += face * corner_angle(&v, k);
        }
    }
    n.into_iter().map(|x| x.normalize_or(Vec3::Y)).collect()
}

/// Welds, splits at creases and at changes of `key(face)`, and computes normals; see the module
/// comment. Faces that index outside `positions` are dropped.
pub fn shade(
    positions: &[[f32; 3]],
    tris: &[[u32; 3]],
    crease_deg: f32,
    key: impl Fn(usize) -> u32,
) -> ShadedMesh {
    // 1. weld bit-equal positions (the mesh check's welding)
    let points: Vec<Vec3> = positions.iter().map(|p| Vec3::from(*p)).collect();
    let (wp, remap) = geom::mesh::topology::weld_positions(&points);
    let welded: Vec<[f32; 3]> = wp.iter().map(|p| p.to_array()).collect();
    let n_in = positions.len() as u32;
    let faces: Vec<(usize, [u32; 3])> = tris
        .iter()
        .enumerate()
        .filter(|(_, t)| t.iter().all(|&i| i < n_in))
        .map(|(f, t)| (f, t.map(|i| remap[i as usize])))
        .collect();
    let normals: Vec<Option<Vec3>> = faces
        .iter()
        .map(|(_, t)| corners(&wp, t).and_then(|v| face_normal(&v)))
        .collect();
    let keys: Vec<u32> = faces.iter().map(|(f, _)| key(*f)).collect();

    // 2. corners (face, k) joined across edges where the shading stays smooth
    let cos_crease = crease_deg.to_radians().cos();
    let mut uf = UnionFind::new(faces.len() * 3);
    let mut edges: HashMap<(u32, u32), Vec<EdgeUse>> = HashMap::new();
    for (fi, (_, t)) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a == b {
                continue;
            }
            let (lo, hi, klo, khi) = if a < b {
                (a, b, k, (k + 1) % 3)
            } else {
                (b, a, (k + 1) % 3, k)
            };
            edges.entry((lo, hi)).or_default().push((fi, klo, khi));
        }
    }
    for list in edges.values() {
        for (i, &(f, flo, fhi)) in list.iter().enumerate() {
            for &(g, glo, ghi) in &list[i + 1..] {
                let smooth = keys[f] == keys[g]
                    && match (normals[f], normals[g]) {
                        (Some(a), Some(b)) => a.dot(b) >= cos_crease,
                        // a degenerate face takes its neighbours' shading
                        _ => true,
                    };
                if smooth {
                    uf.union(f * 3 + flo, g * 3 + glo);
                    uf.union(f * 3 + fhi, g * 3 + ghi);
                }
            }
        }
    }

    // 3. one output vertex per region, numbered in order of first use
    let mut out_of_root: HashMap<usize, u32> = HashMap::new();
    let mut out = ShadedMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::with_capacity(faces.len()),
        faces: faces.iter().map(|(f, _)| *f).collect(),
        source: Vec::new(),
        welded,
        welded_indices: faces.iter().map(|(_, t)| *t).collect(),
    };
    let mut sums: Vec<Vec3> = Vec::new();
    for (fi, (_, t)) in faces.iter().enumerate() {
        let v = corners(&wp, t);
        let mut tri = [0u32; 3];
        for k in 0..3 {
            let root = uf.find(fi * 3 + k);
            let id = *out_of_root.entry(root).or_insert_with(|| {
                out.positions.push(out.welded[t[k] as usize]);
                out.source.push(t[k]);
                sums.push(Vec3::ZERO);
                sums.len() as u32 - 1
            });
            if let (Some(v), Some(n)) = (v.as_ref(), normals[fi]) {
                sums[id as usize] += n * corner_angle(v, k);
            }
            tri[k] = id;
        }
        out.indices.push(tri);
    }
    // a region of degenerate faces only: the welded position's normal over every face
    let fallback = vertex_normals(&wp, &out.welded_indices);
    out.normals = sums
        .iter()
        .zip(&out.source)
        .map(|(s, &src)| {
            s.try_normalize()
                .unwrap_or(fallback[src as usize])
                .to_array()
        })
        .collect();
    out
}

/// A face along an undirected edge `(lo, hi)`: the face and its corners at `lo` and at `hi`.
type EdgeUse = (usize, usize, usize);

fn corners(p: &[Vec3], t: &[u32; 3]) -> Option<[Vec3; 3]> {
    Some([
        *p.get(t[0] as usize)?,
        *p.get(t[1] as usize)?,
        *p.get(t[2] as usize)?,
    ])
}

fn face_normal(v: &[Vec3; 3]) -> Option<Vec3> {
    (v[1] - v[0]).cross(v[2] - v[0]).try_normalize()
}

/// The triangle's interior angle at corner `k`.
fn corner_angle(v: &[Vec3; 3], k: usize) -> f32 {
    let a = v[(k + 1) % 3] - v[k];
    let b = v[(k + 2) % 3] - v[k];
    a.angle_between(b)
}

struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as a triangle soup: 12 faces, 36 corners, 8 distinct positions.
    fn cube_soup() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let c = |i: u32| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32];
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for q in quads {
            for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                let base = p.len() as u32;
                p.extend(tri.iter().map(|&i| c(i)));
                t.push([base, base + 1, base + 2]);
            }
        }
        (p, t)
    }

    #[test]
    fn a_cube_welds_to_eight_positions_and_keeps_its_edges_hard() {
        let (p, t) = cube_soup();
        let s = shade(&p, &t, DEFAULT_CREASE_DEG, |_| 0);
        assert_eq!(s.welded.len(), 8);
        // every corner of the cube carries three faces: three vertices per position
        assert_eq!(s.positions.len(), 24);
        for (tri, n) in s.indices.iter().zip(0..) {
            let v = tri.map(|i| Vec3::from(s.positions[i as usize]));
            let face = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
            for &i in tri {
                let got = Vec3::from(s.normals[i as usize]);
                assert!((got - face).length() < 1e-6, "face {n}: {got} vs {face}");
            }
        }
        // smooth everything (crease 180°): one vertex per position, normals along the diagonals
        let s = shade(&p, &t, 180.0, |_| 0);
        assert_eq!(s.positions.len(), 8);
        for (p, n) in s.positions.iter().zip(&s.normals) {
            let want = (Vec3::from(*p) - Vec3::splat(0.5)).normalize();
            assert!((Vec3::from(*n) - want).length() < 1e-6, "{p:?}: {n:?}");
        }
    }

    #[test]
    fn a_change_of_part_splits_even_a_flat_surface() {
        // two triangles of one square, in two parts
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let t = [[0, 1, 2], [0, 2, 3]];
        assert_eq!(shade(&p, &t, 45.0, |_| 0).positions.len(), 4);
        assert_eq!(shade(&p, &t, 45.0, |f| f as u32).positions.len(), 6);
    }

    #[test]
    fn a_fine_cylinder_is_smooth_and_its_normals_are_radial() {
        let n = 24;
        let mut p = Vec::new();
        for i in 0..n {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            p.push([a.cos(), a.sin(), 0.0]);
            p.push([a.cos(), a.sin(), 1.0]);
        }
        let mut t = Vec::new();
        for i in 0..n as u32 {
            let j = (i + 1) % n as u32;
            t.push([2 * i, 2 * j, 2 * j + 1]);
            t.push([2 * i, 2 * j + 1, 2 * i + 1]);
        }
        let s = shade(&p, &t, DEFAULT_CREASE_DEG, |_| 0);
        assert_eq!(s.positions.len(), p.len());
        for (q, m) in s.positions.iter().zip(&s.normals) {
            let radial = Vec3::new(q[0], q[1], 0.0).normalize();
            assert!(Vec3::from(*m).dot(radial) > 1.0 - 1e-5, "{q:?}: {m:?}");
        }
        // and the sources point back at the welded positions
        for (q, &src) in s.positions.iter().zip(&s.source) {
            assert_eq!(*q, s.welded[src as usize]);
        }
    }

    #[test]
    fn vertex_normals_of_a_tetrahedron_point_outwards() {
        let p = [
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(-1.0, 1.0, -1.0),
            Vec3::new(-1.0, -1.0, 1.0),
        ];
        let t = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
        for (v, n) in p.iter().zip(vertex_normals(&p, &t)) {
            assert!((n - v.normalize()).length() < 1e-6, "{v}: {n}");
        }
    }

    #[test]
    fn degenerate_and_out_of_range_faces_do_not_panic() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let s = shade(&p, &[[0, 1, 2], [0, 1, 9]], 45.0, |_| 0);
        assert_eq!(s.indices.len(), 1);
        assert!(
            s.normals
                .iter()
                .all(|n| (Vec3::from(*n).length() - 1.0).abs() < 1e-6)
        );
    }

    proptest::proptest! {
        /// On any triangle soup over a few shared positions: the shaded mesh keeps every
        /// face's corners where they were, gives unit normals, never adds faces, and with
        /// every split turned off has at least one vertex per welded position in use and no
        /// more vertices than with splits.
        #[test]
        fn shading_keeps_the_geometry(
            points in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 3..12),
            raw in proptest::collection::vec((0usize..100, 0usize..100, 0usize..100), 1..40),
            crease in 0.0f32..180.0,
        ) {
            let positions: Vec<[f32; 3]> = points.iter().map(|&(x, y, z)| [x, y, z]).collect();
            let n = positions.len();
            let tris: Vec<[u32; 3]> = raw
                .iter()
                .map(|&(a, b, c)| [(a % n) as u32, (b % n) as u32, (c % n) as u32])
                .collect();
            let s = shade(&positions, &tris, crease, |f| (f % 3) as u32);
            proptest::prop_assert_eq!(s.indices.len(), tris.len());
            for ((tri, &f), wtri) in s.indices.iter().zip(&s.faces).zip(&s.welded_indices) {
                for k in 0..3 {
                    let want = positions[tris[f][k] as usize];
                    proptest::prop_assert_eq!(s.positions[tri[k] as usize], want);
                    proptest::prop_assert_eq!(s.welded[wtri[k] as usize], want);
                    proptest::prop_assert_eq!(s.source[tri[k] as usize], wtri[k]);
                }
            }
            for m in &s.normals {
                proptest::prop_assert!((Vec3::from(*m).length() - 1.0).abs() < 1e-4);
            }
            proptest::prop_assert!(s.positions.len() <= 3 * tris.len());
            let whole = shade(&positions, &tris, 180.0, |_| 0);
            let mut used: Vec<u32> = whole.welded_indices.iter().flatten().copied().collect();
            used.sort_unstable();
            used.dedup();
            // (faces that share no edge around a vertex stay apart even then)
            proptest::prop_assert!(whole.positions.len() >= used.len());
            proptest::prop_assert!(whole.positions.len() <= s.positions.len());
        }
    }
}
