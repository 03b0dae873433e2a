//! Signed distance to a triangle mesh that is right on the meshes people have.
//!
//! The magnitude is always the exact distance to the closest point ([`MeshBvh`]). The sign comes
//! from one of two methods, chosen by a mesh check ([`check_mesh`]):
//!
//! - **Angle-weighted pseudo-normals** (Bærentzen & Aanæs 2005): exact for closed, manifold,
//!   consistently oriented surfaces, and as fast as the closest-point query itself.
//! - **Generalized winding number** (Jacobson et al. 2013) with the hierarchical far-field
//!   approximation of Barill et al. 2018: robust for open, non-manifold or overlapping pieces;
//!   a point is inside where the winding number is at least ½.
//!
//! Before either, the mesh is welded, degenerate and duplicate triangles are dropped, and faces
//! are re-oriented to agree with their neighbours; a piece whose volume comes out negative is
//! flipped unless it sits inside another piece's box (a cavity). See [`SignReport`].

use super::bvh::{ClosestPoint, MeshBvh};
use super::triangle::Feature;
use crate::mesh::TriMesh;
use crate::mesh::topology::{MeshCheck, check_mesh, weld};
use glam::{Vec3, Vec3A};
use std::collections::HashMap;
use std::fmt;

/// How the sign of the distance is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignMethod {
    /// Pseudo-normals at the closest feature; exact on closed oriented manifolds.
    PseudoNormals,
    /// Generalized winding number ≥ ½ means inside; robust on messy meshes.
    WindingNumber,
}

/// What the mesh check found and which sign method it chose.
#[derive(Debug, Clone, PartialEq)]
pub struct SignReport {
    /// The topology check of the input mesh.
    pub check: MeshCheck,
    /// Triangles flipped to agree with their neighbours or to face outwards.
    pub flipped_triangles: usize,
    /// Edges whose faces could not be made to agree (a non-orientable surface).
    pub orientation_conflicts: usize,
    /// Pairs of shells whose boxes overlap (pseudo-normals would get their union wrong).
    pub overlapping_shells: usize,
    /// The method in use.
    pub method: SignMethod,
}

impl fmt::Display for SignReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let why = match self.method {
            SignMethod::PseudoNormals => "closed, manifold and orientable".to_string(),
            SignMethod::WindingNumber => {
                let mut reasons = Vec::new();
                if self.check.boundary_edges > 0 {
                    reasons.push("open edges");
                }
                if self.check.non_manifold_edges > 0 {
                    reasons.push("non-manifold edges");
                }
                if self.orientation_conflicts > 0 {
                    reasons.push("not orientable");
                }
                if self.overlapping_shells > 0 {
                    reasons.push("overlapping shells");
                }
                if reasons.is_empty() {
                    reasons.push("requested");
                }
                reasons.join(", ")
            }
        };
        write!(
            f,
            "{}; {} triangle{} re-oriented; sign by {} ({why})",
            self.check,
            self.flipped_triangles,
            if self.flipped_triangles == 1 { "" } else { "s" },
            match self.method {
                SignMethod::PseudoNormals => "pseudo-normals",
                SignMethod::WindingNumber => "winding number",
            }
        )
    }
}

/// Signed distance to a mesh: negative inside, positive outside, metres.
#[derive(Debug, Clone)]
pub struct MeshSdf {
    bvh: MeshBvh,
    /// Per leaf slot: face normal, 3 edge pseudo-normals, 3 vertex pseudo-normals.
    pseudo_normals: Vec<[Vec3A; 7]>,
    dipoles: Vec<Dipole>,
    report: SignReport,
}

/// Far-field data of one BVH node: Σ area-weighted normals, their centroid, and a radius.
#[derive(Debug, Clone, Copy, Default)]
struct Dipole {
    normal: Vec3A,
    centre: Vec3A,
    radius: f32,
}

/// Far-field accuracy: a node is approximated when the query is farther than this many radii.
const WINDING_BETA: f32 = 2.0;

impl MeshSdf {
    /// Prepares signed-distance queries, choosing the sign method by checking the mesh.
    pub fn new(mesh: &TriMesh) -> MeshSdf {
        MeshSdf::build(mesh, None)
    }

    /// Prepares signed-distance queries with a given sign method.
    pub fn with_method(mesh: &TriMesh, method: SignMethod) -> MeshSdf {
        MeshSdf::build(mesh, Some(method))
    }

    fn build(mesh: &TriMesh, forced: Option<SignMethod>) -> MeshSdf {
        let check = check_mesh(mesh);
        let (welded, _, _) = weld(mesh);
        let mut triangles = welded.triangles.clone();
        let (flipped, conflicts) = orient(&welded.positions, &mut triangles);
        let overlapping = overlapping_shells(&welded.positions, &triangles);
        let closed = check.boundary_edges == 0 && check.non_manifold_edges == 0;
        let method = forced.unwrap_or(if closed && conflicts == 0 && overlapping == 0 {
            SignMethod::PseudoNormals
        } else {
            SignMethod::WindingNumber
        });
        let bvh = MeshBvh::from_triangles(
            &welded.positions,
            &triangles,
            Some(&welded.original_triangle),
        );
        let pseudo_normals = match method {
            SignMethod::PseudoNormals => pseudo_normals(&welded.positions, &triangles, &bvh),
            SignMethod::WindingNumber => Vec::new(),
        };
        let dipoles = match method {
            SignMethod::WindingNumber => dipoles(&bvh),
            SignMethod::PseudoNormals => Vec::new(),
        };
        MeshSdf {
            bvh,
            pseudo_normals,
            dipoles,
            report: SignReport {
                check,
                flipped_triangles: flipped,
                orientation_conflicts: conflicts,
                overlapping_shells: overlapping,
                method,
            },
        }
    }

    /// The mesh check and the chosen method.
    pub fn report(&self) -> &SignReport {
        &self.report
    }

    /// The closest-point hierarchy (over the cleaned, re-oriented mesh).
    pub fn bvh(&self) -> &MeshBvh {
        &self.bvh
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.bvh.memory_bytes()
            + self.pseudo_normals.len() * std::mem::size_of::<[Vec3A; 7]>()
            + self.dipoles.len() * std::mem::size_of::<Dipole>()
    }

    /// Signed distance at `p`: negative inside.
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        self.query(p).0
    }

    /// Signed distance at `p` in double precision: the sign as [`MeshSdf::signed_distance`]
    /// decides it, the magnitude as [`MeshBvh::distance_exact`] measures it (welding merges
    /// only bit-identical vertices, so the surface is the mesh's own).
    pub fn signed_distance_exact(&self, p: glam::DVec3) -> f64 {
        let pa: Vec3A = p.as_vec3().into();
        let (slot, hit) = self
            .bvh
            .nearest(pa, f32::INFINITY)
            .expect("a mesh always has a triangle");
        let d = self.bvh.refine_exact(p, hit.1);
        if self.is_inside(pa, slot, hit.0, hit.3) {
            -d
        } else {
            d
        }
    }

    /// Whether `pa` is inside, given its closest point `q` on the triangle in leaf `slot`.
    fn is_inside(&self, pa: Vec3A, slot: usize, q: Vec3A, feature: Feature) -> bool {
        match self.report.method {
            SignMethod::PseudoNormals => {
                let n = &self.pseudo_normals[slot];
                let normal = match feature {
                    Feature::Face => n[0],
                    Feature::Edge(k) => n[1 + k as usize],
                    Feature::Vertex(k) => n[4 + k as usize],
                };
                (pa - q).dot(normal) < 0.0
            }
            SignMethod::WindingNumber => self.winding_number_a(pa) >= 0.5,
        }
    }

    /// Signed distance at `p` and the closest point it was measured to.
    pub fn query(&self, p: Vec3) -> (f32, ClosestPoint) {
        let pa: Vec3A = p.into();
        let (slot, (q, d2, bary, feature)) = self
            .bvh
            .nearest(pa, f32::INFINITY)
            .expect("a mesh always has a triangle");
        let inside = self.is_inside(pa, slot, q, feature);
        let d = d2.sqrt();
        let closest = ClosestPoint {
            point: q.into(),
            distance_squared: d2,
            triangle: self.bvh_source(slot),
            barycentric: bary,
            feature,
        };
        (if inside { -d } else { d }, closest)
    }

    fn bvh_source(&self, slot: usize) -> u32 {
        // The BVH was built with original triangle indices as its source map.
        self.bvh.slot_source(slot)
    }

    /// Generalized winding number at `p` (1 inside a closed outward surface, 0 outside), using
    /// the far-field approximation; on a pseudo-normal mesh, computed exactly.
    pub fn winding_number(&self, p: Vec3) -> f32 {
        if self.dipoles.is_empty() {
            return exact_winding_number(self.bvh.corners(), p.into());
        }
        self.winding_number_a(p.into())
    }

    fn winding_number_a(&self, p: Vec3A) -> f32 {
        let nodes = self.bvh.nodes();
        let corners = self.bvh.corners();
        let mut w = 0.0f32;
        let mut stack = super::bvh::TraversalStack::new();
        stack.push((0, 0.0));
        while let Some((n, _)) = stack.pop() {
            let node = &nodes[n as usize];
            let dip = &self.dipoles[n as usize];
            let r = dip.centre - p;
            let dist = r.length();
            if dist > WINDING_BETA * dip.radius {
                w += dip.normal.dot(r) / (4.0 * std::f32::consts::PI * dist * dist * dist);
                continue;
            }
            if node.count > 0 {
                let s = node.index as usize;
                for c in &corners[s..s + node.count as usize] {
                    w += solid_angle(c[0] - p, c[1] - p, c[2] - p) / (4.0 * std::f32::consts::PI);
                }
            } else {
                stack.push((n + 1, 0.0));
                stack.push((node.index, 0.0));
            }
        }
        w
    }
}

/// The exact winding number of a triangle soup at `p` (O(n), for tests and small meshes).
pub fn exact_winding_number(corners: &[[Vec3A; 3]], p: Vec3A) -> f32 {
    let total: f64 = corners
        .iter()
        .map(|c| solid_angle(c[0] - p, c[1] - p, c[2] - p) as f64)
        .sum();
    (total / (4.0 * std::f64::consts::PI)) as f32
}

/// Signed solid angle of triangle (a, b, c) seen from the origin (van Oosterom & Strackee).
#[inline]
fn solid_angle(a: Vec3A, b: Vec3A, c: Vec3A) -> f32 {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(den)
}

/// Makes faces agree with their neighbours across manifold edges (breadth first per piece) and
/// flips pieces with negative volume unless their box lies inside another piece's box.
/// Returns (triangles flipped, edges that could not agree).
fn orient(positions: &[Vec3], triangles: &mut [[u32; 3]]) -> (usize, usize) {
    let n = triangles.len();
    let mut edge_faces: HashMap<(u32, u32), Vec<u32>> = HashMap::with_capacity(n * 2);
    for (f, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edge_faces
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(f as u32);
        }
    }
    let runs_forward =
        |t: &[u32; 3], a: u32, b: u32| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
    let mut flip = vec![false; n];
    let mut component = vec![u32::MAX; n];
    let mut conflicts = 0;
    let mut pieces = 0u32;
    for seed in 0..n {
        if component[seed] != u32::MAX {
            continue;
        }
        component[seed] = pieces;
        let mut queue = std::collections::VecDeque::from([seed as u32]);
        while let Some(f) = queue.pop_front() {
            let t = triangles[f as usize];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let faces = &edge_faces[&(a.min(b), a.max(b))];
                if faces.len() != 2 {
                    continue;
                }
                let g = if faces[0] == f { faces[1] } else { faces[0] };
                // f (as oriented) runs a→b iff not flipped; g must then run b→a.
                let f_forward = !flip[f as usize];
                let g_runs_ab = runs_forward(&triangles[g as usize], a, b);
                let want_flip_g = g_runs_ab == f_forward;
                if component[g as usize] == u32::MAX {
                    component[g as usize] = pieces;
                    flip[g as usize] = want_flip_g;
                    queue.push_back(g);
                } else if flip[g as usize] != want_flip_g && f < g {
                    conflicts += 1;
                }
            }
        }
        pieces += 1;
    }
    // Volume and box per piece, with the neighbour-agreeing orientation.
    let mut volume = vec![0.0f64; pieces as usize];
    let mut boxes =
        vec![(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)); pieces as usize];
    for (f, t) in triangles.iter().enumerate() {
        let c = component[f] as usize;
        let [a, b, d] = t.map(|i| positions[i as usize].as_dvec3());
        let v = a.dot(b.cross(d)) / 6.0;
        volume[c] += if flip[f] { -v } else { v };
        for &i in t {
            boxes[c].0 = boxes[c].0.min(positions[i as usize]);
            boxes[c].1 = boxes[c].1.max(positions[i as usize]);
        }
    }
    let inside_other = |c: usize| {
        (0..pieces as usize).any(|o| {
            o != c
                && boxes[o].0.cmple(boxes[c].0).all()
                && boxes[c].1.cmple(boxes[o].1).all()
                && volume[o].abs() > volume[c].abs()
        })
    };
    let flip_piece: Vec<bool> = (0..pieces as usize)
        .map(|c| volume[c] < 0.0 && !inside_other(c))
        .collect();
    let mut flipped = 0;
    for (f, t) in triangles.iter_mut().enumerate() {
        if flip[f] != flip_piece[component[f] as usize] {
            t.swap(1, 2);
            flipped += 1;
        }
    }
    (flipped, conflicts)
}

/// Pairs of pieces whose boxes overlap, not counting a piece nested in another's box (a cavity).
/// Pieces are edge-connected: two boxes touching at a corner vertex are still two pieces.
fn overlapping_shells(positions: &[Vec3], triangles: &[[u32; 3]]) -> usize {
    let pieces = crate::mesh::topology::edge_connected_pieces(triangles);
    let count = pieces.iter().copied().max().map_or(0, |m| m as usize + 1);
    let mut boxes = vec![(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)); count];
    for (t, &piece) in triangles.iter().zip(&pieces) {
        let e = &mut boxes[piece as usize];
        for &i in t {
            e.0 = e.0.min(positions[i as usize]);
            e.1 = e.1.max(positions[i as usize]);
        }
    }
    let mut overlapping = 0;
    for i in 0..count {
        for j in i + 1..count {
            let (a, b) = (boxes[i], boxes[j]);
            let overlap = a.0.cmplt(b.1).all() && b.0.cmplt(a.1).all();
            let nested = (a.0.cmple(b.0).all() && b.1.cmple(a.1).all())
                || (b.0.cmple(a.0).all() && a.1.cmple(b.1).all());
            if overlap && !nested {
                overlapping += 1;
            }
        }
    }
    overlapping
}

fn pseudo_normals(positions: &[Vec3], triangles: &[[u32; 3]], bvh: &MeshBvh) -> Vec<[Vec3A; 7]> {
    let face_normal = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut vertex = vec![Vec3::ZERO; positions.len()];
    let mut edge: HashMap<(u32, u32), Vec3> = HashMap::with_capacity(triangles.len() * 2);
    for t in triangles {
        let n = face_normal(t);
        for k in 0..3 {
            let (i, j, l) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let (p, q, r) = (
                positions[i as usize],
                positions[j as usize],
                positions[l as usize],
            );
            let angle = (q - p)
                .normalize_or_zero()
                .dot((r - p).normalize_or_zero())
                .clamp(-1.0, 1.0)
                .acos();
            vertex[i as usize] += n * angle;
            *edge.entry((i.min(j), i.max(j))).or_insert(Vec3::ZERO) += n;
        }
    }
    (0..bvh.triangle_count())
        .map(|slot| {
            let t = &triangles[bvh.slot_primitive(slot) as usize];
            let mut out = [Vec3A::ZERO; 7];
            out[0] = face_normal(t).into();
            for k in 0..3 {
                let (i, j) = (t[k], t[(k + 1) % 3]);
                out[1 + k] = edge[&(i.min(j), i.max(j))].into();
                out[4 + k] = vertex[t[k] as usize].into();
            }
            out
        })
        .collect()
}

fn dipoles(bvh: &MeshBvh) -> Vec<Dipole> {
    let nodes = bvh.nodes();
    let corners = bvh.corners();
    let mut out = vec![Dipole::default(); nodes.len()];
    // Depth-first layout: every child has a larger index than its parent, so a reverse sweep
    // sees children before parents. Sums: (area-weighted normal, area-weighted centre, area).
    let mut sums = vec![(Vec3A::ZERO, Vec3A::ZERO, 0.0f32); nodes.len()];
    for n in (0..nodes.len()).rev() {
        let node = &nodes[n];
        let (normal, weighted_centre, area) = if node.count > 0 {
            let s = node.index as usize;
            corners[s..s + node.count as usize].iter().fold(
                (Vec3A::ZERO, Vec3A::ZERO, 0.0f32),
                |(nn, cc, aa), c| {
                    let an = 0.5 * (c[1] - c[0]).cross(c[2] - c[0]);
                    let a = an.length();
                    (nn + an, cc + (c[0] + c[1] + c[2]) / 3.0 * a, aa + a)
                },
            )
        } else {
            let (l, r) = (sums[n + 1], sums[node.index as usize]);
            (l.0 + r.0, l.1 + r.1, l.2 + r.2)
        };
        sums[n] = (normal, weighted_centre, area);
        let centre = if area > 0.0 {
            weighted_centre / area
        } else {
            (node.min + node.max) * 0.5
        };
        // The farthest box corner from the centre bounds every triangle of the node.
        let far = (centre - node.min).abs().max((node.max - centre).abs());
        out[n] = Dipole {
            normal,
            centre,
            radius: far.length(),
        };
    }
    out
}
