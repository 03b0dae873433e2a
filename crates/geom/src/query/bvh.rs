//! A bounding-volume hierarchy over a mesh's triangles for closest-point queries, with a
//! nearest-first traversal.
//!
//! The tree is built top-down here rather than by obvhs: obvhs's bottom-up PLOC builder is made
//! for rays and pairs triangles of opposite faces of thin parts into tall "pillar" boxes, which
//! every interior point falls near; on a 100k-triangle box that made interior queries 40× slower
//! than parry3d. Splitting the longest axis of the centroid bounds (binned SAH) never keeps such
//! pillars. obvhs serves ray casting ([`super::ray`]).
//!
//! Nodes are stored depth-first (a left child follows its parent), and triangles are copied in
//! leaf order, so a query touches memory mostly forwards. The traversal visits the nearer child
//! first and prunes every box farther than the best distance so far.

use super::triangle::{Feature, closest_point_on_triangle, closest_point_on_triangle_f64};
use crate::mesh::TriMesh;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

/// The closest point of a mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint {
    /// The point on the surface.
    pub point: Vec3,
    /// Squared distance from the query.
    pub distance_squared: f32,
    /// Index of the triangle in the mesh the BVH was built from.
    pub triangle: u32,
    /// Barycentric coordinates of `point` in that triangle.
    pub barycentric: [f32; 3],
    /// The triangle feature the point lies on.
    pub feature: Feature,
}

impl ClosestPoint {
    /// Distance from the query.
    pub fn distance(&self) -> f32 {
        self.distance_squared.sqrt()
    }
}

/// One node: its box, and either a range of leaf-order triangles or the index of its right
/// child (the left child is the next node).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub(crate) min: Vec3A,
    pub(crate) max: Vec3A,
    /// Leaf: first triangle slot. Inner: index of the right child.
    pub(crate) index: u32,
    /// Leaf: number of triangles (> 0). Inner: 0.
    pub(crate) count: u32,
}

/// A hit inside the traversal: point, squared distance, barycentrics, feature.
pub(crate) type RawHit = (Vec3A, f32, [f32; 3], Feature);

const MAX_LEAF: usize = 4;
const BINS: usize = 16;

/// A BVH over a triangle mesh for closest-point queries.
#[derive(Debug, Clone)]
pub struct MeshBvh {
    nodes: Vec<Node>,
    /// Triangle corners in leaf order.
    corners: Vec<[Vec3A; 3]>,
    /// For each leaf slot, the index of its triangle in the list the tree was built from.
    primitive: Vec<u32>,
    /// For each leaf slot, the triangle index reported to callers.
    source: Vec<u32>,
}

impl MeshBvh {
    /// Builds the hierarchy over every triangle of `mesh`.
    pub fn new(mesh: &TriMesh) -> MeshBvh {
        MeshBvh::from_triangles(mesh.positions(), mesh.triangles(), None)
    }

    /// Builds the hierarchy over `triangles` of `positions`; `source_index[i]`, when given, is
    /// reported as the triangle index of `triangles[i]`.
    pub fn from_triangles(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        source_index: Option<&[u32]>,
    ) -> MeshBvh {
        let corners: Vec<[Vec3A; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| Vec3A::from(positions[i as usize])))
            .collect();
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let info: Vec<(Vec3A, Vec3A, Vec3A)> = corners
            .iter()
            .map(|c| {
                let lo = c[0].min(c[1]).min(c[2]);
                let hi = c[0].max(c[1]).max(c[2]);
                (lo, hi, (lo + hi) * 0.5)
            })
            .collect();
        let mut nodes = Vec::with_capacity(2 * triangles.len() / MAX_LEAF + 1);
        if !triangles.is_empty() {
            build(&info, &mut order, 0, &mut nodes);
        }
        let sorted = order.iter().map(|&i| corners[i as usize]).collect();
        let source = order
            .iter()
            .map(|&i| source_index.map_or(i, |s| s[i as usize]))
            .collect();
        MeshBvh {
            nodes,
            corners: sorted,
            primitive: order,
            source,
        }
    }

    /// Index, in the triangle list the BVH was built from, of the triangle in leaf slot `slot`.
    pub(crate) fn slot_primitive(&self, slot: usize) -> u32 {
        self.primitive[slot]
    }

    /// The reported (source) triangle index of leaf slot `slot`.
    pub(crate) fn slot_source(&self, slot: usize) -> u32 {
        self.source[slot]
    }

    /// The hierarchy's nodes (for per-node data such as winding-number dipoles).
    pub(crate) fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Triangle corners in leaf order.
    pub(crate) fn corners(&self) -> &[[Vec3A; 3]] {
        &self.corners
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.corners.len()
    }

    /// Bytes held by the hierarchy and its triangle copy.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>()
            + self.corners.len() * std::mem::size_of::<[Vec3A; 3]>()
            + (self.primitive.len() + self.source.len()) * 4
    }

    /// The closest point on the mesh to `p`.
    pub fn closest_point(&self, p: Vec3) -> ClosestPoint {
        self.closest_point_within(p, f32::INFINITY)
            .expect("a BVH always holds a triangle")
    }

    /// The closest point within distance `radius` of `p`, if any.
    pub fn closest_point_within(&self, p: Vec3, radius: f32) -> Option<ClosestPoint> {
        let (slot, hit) = self.nearest(p.into(), radius * radius)?;
        Some(ClosestPoint {
            point: hit.0.into(),
            distance_squared: hit.1,
            triangle: self.source[slot],
            barycentric: hit.2,
            feature: hit.3,
        })
    }

    /// Distance from `p` to the mesh in double precision, so that evaluation numbers agree with
    /// any other implementation to about 1e-12 instead of single precision's 1e-7 m. The tree
    /// (single precision) finds the closest triangle; every triangle within single precision's
    /// error of it is then measured again in f64 from its corners (exact in f64), and the
    /// nearest wins. Infinite for an empty tree.
    pub fn distance_exact(&self, p: glam::DVec3) -> f64 {
        match self.nearest(p.as_vec3().into(), f32::INFINITY) {
            Some((_, hit)) => self.refine_exact(p, hit.1),
            None => f64::INFINITY,
        }
    }

    /// The f64 distance from `p` to the nearest triangle, given the single-precision squared
    /// distance `d2` of the tree's answer: every triangle whose box lies within `√d2` plus a
    /// margin for single-precision error is measured in f64.
    pub(crate) fn refine_exact(&self, p: glam::DVec3, d2: f32) -> f64 {
        let scale = 1.0 + p.abs().max_element() + (d2 as f64).sqrt();
        let radius = (d2 as f64).sqrt() + 1e-5 * scale;
        let limit = (radius * radius) as f32;
        let pa: Vec3A = p.as_vec3().into();
        let mut best = f64::INFINITY;
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            if box_distance_squared(pa, node) > limit {
                continue;
            }
            if node.count > 0 {
                let start = node.index as usize;
                for slot in start..start + node.count as usize {
                    let [a, b, c] = self.corners[slot].map(|v| glam::Vec3::from(v).as_dvec3());
                    best = best.min(closest_point_on_triangle_f64(p, a, b, c).0.distance(p));
                }
            } else {
                stack.push(n + 1);
                stack.push(node.index);
            }
        }
        best
    }

    /// Closest points for many queries, in parallel.
    pub fn closest_points(&self, points: &[Vec3]) -> Vec<ClosestPoint> {
        points.par_iter().map(|&p| self.closest_point(p)).collect()
    }

    /// The leaf slot of the nearest triangle within `max_distance_squared`, and the hit.
    #[inline]
    pub(crate) fn nearest(&self, p: Vec3A, max_distance_squared: f32) -> Option<(usize, RawHit)> {
        let nodes = &self.nodes;
        if nodes.is_empty() {
            return None;
        }
        let mut best_d = max_distance_squared;
        let mut best: Option<(usize, RawHit)> = None;
        let mut stack = TraversalStack::new();
        let mut n = 0u32;
        loop {
            let node = &nodes[n as usize];
            if node.count > 0 {
                let start = node.index as usize;
                for slot in start..start + node.count as usize {
                    let [a, b, c] = self.corners[slot];
                    let (q, bary, feature) = closest_point_on_triangle(p, a, b, c);
                    let dq = (p - q).length_squared();
                    if dq < best_d || (best.is_none() && dq <= best_d) {
                        best_d = dq;
                        best = Some((slot, (q, dq, bary, feature)));
                    }
                }
            } else {
                let (l, r) = (n + 1, node.index);
                let dl = box_distance_squared(p, &nodes[l as usize]);
                let dr = box_distance_squared(p, &nodes[r as usize]);
                let (near, dn, far, df) = if dl <= dr {
                    (l, dl, r, dr)
                } else {
                    (r, dr, l, dl)
                };
                if dn <= best_d {
                    if df <= best_d {
                        stack.push((far, df));
                    }
                    n = near;
                    continue;
                }
            }
            // Next candidate from the stack that can still beat the best.
            loop {
                match stack.pop() {
                    None => return best,
                    Some((m, d)) if d <= best_d => {
                        n = m;
                        break;
                    }
                    Some(_) => {}
                }
            }
        }
    }
}

#[inline(always)]
pub(crate) fn box_distance_squared(p: Vec3A, node: &Node) -> f32 {
    let d = (node.min - p).max(p - node.max).max(Vec3A::ZERO);
    d.length_squared()
}

/// Top-down build: binned SAH along the longest axis of the centroid bounds. Returns the node
/// index; `offset` is the slot of `order[0]`.
fn build(
    info: &[(Vec3A, Vec3A, Vec3A)],
    order: &mut [u32],
    offset: u32,
    nodes: &mut Vec<Node>,
) -> u32 {
    let id = nodes.len() as u32;
    let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
    let (mut clo, mut chi) = (lo, hi);
    for &i in order.iter() {
        let (a, b, c) = info[i as usize];
        lo = lo.min(a);
        hi = hi.max(b);
        clo = clo.min(c);
        chi = chi.max(c);
    }
    nodes.push(Node {
        min: lo,
        max: hi,
        index: offset,
        count: order.len() as u32,
    });
    if order.len() <= MAX_LEAF {
        return id;
    }
    let extent = chi - clo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    if extent[axis] <= 0.0 {
        // All centroids coincide: split the list in half.
        let mid = order.len() / 2;
        return split(info, order, offset, nodes, id, mid);
    }
    // Binned SAH.
    let scale = BINS as f32 / extent[axis];
    let bin_of = |i: u32| (((info[i as usize].2[axis] - clo[axis]) * scale) as usize).min(BINS - 1);
    let mut bins = [(
        Vec3A::splat(f32::INFINITY),
        Vec3A::splat(f32::NEG_INFINITY),
        0usize,
    ); BINS];
    for &i in order.iter() {
        let b = &mut bins[bin_of(i)];
        b.0 = b.0.min(info[i as usize].0);
        b.1 = b.1.max(info[i as usize].1);
        b.2 += 1;
    }
    let area = |lo: Vec3A, hi: Vec3A| {
        let d = (hi - lo).max(Vec3A::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    };
    let mut left_cost = [0.0f32; BINS];
    let (mut l_lo, mut l_hi, mut l_n) = (
        Vec3A::splat(f32::INFINITY),
        Vec3A::splat(f32::NEG_INFINITY),
        0,
    );
    for k in 0..BINS - 1 {
        l_lo = l_lo.min(bins[k].0);
        l_hi = l_hi.max(bins[k].1);
        l_n += bins[k].2;
        left_cost[k] = if l_n > 0 {
            area(l_lo, l_hi) * l_n as f32
        } else {
            0.0
        };
    }
    let (mut r_lo, mut r_hi, mut r_n) = (
        Vec3A::splat(f32::INFINITY),
        Vec3A::splat(f32::NEG_INFINITY),
        0,
    );
    let mut best = (f32::INFINITY, BINS / 2);
    for k in (1..BINS).rev() {
        r_lo = r_lo.min(bins[k].0);
        r_hi = r_hi.max(bins[k].1);
        r_n += bins[k].2;
        let cost = left_cost[k - 1]
            + if r_n > 0 {
                area(r_lo, r_hi) * r_n as f32
            } else {
                0.0
            };
        if r_n > 0 && r_n < order.len() && cost < best.0 {
            best = (cost, k);
        }
    }
    let mid = partition(order, |i| bin_of(i) < best.1);
    let mid = if mid == 0 || mid == order.len() {
        order.select_nth_unstable_by(order.len() / 2, |&a, &b| {
            info[a as usize].2[axis].total_cmp(&info[b as usize].2[axis])
        });
        order.len() / 2
    } else {
        mid
    };
    split(info, order, offset, nodes, id, mid)
}

fn split(
    info: &[(Vec3A, Vec3A, Vec3A)],
    order: &mut [u32],
    offset: u32,
    nodes: &mut Vec<Node>,
    id: u32,
    mid: usize,
) -> u32 {
    let (left, right) = order.split_at_mut(mid);
    build(info, left, offset, nodes);
    let r = build(info, right, offset + mid as u32, nodes);
    nodes[id as usize].index = r;
    nodes[id as usize].count = 0;
    id
}

fn partition(order: &mut [u32], pred: impl Fn(u32) -> bool) -> usize {
    let mut i = 0;
    for j in 0..order.len() {
        if pred(order[j]) {
            order.swap(i, j);
            i += 1;
        }
    }
    i
}

/// A traversal stack on the call stack, spilling to the heap for unusually deep trees.
pub(crate) struct TraversalStack {
    inline: [(u32, f32); 64],
    len: usize,
    spill: Vec<(u32, f32)>,
}

impl TraversalStack {
    #[inline(always)]
    pub(crate) fn new() -> TraversalStack {
        TraversalStack {
            inline: [(0, 0.0); 64],
            len: 0,
            spill: Vec::new(),
        }
    }

    #[inline(always)]
    pub(crate) fn push(&mut self, item: (u32, f32)) {
        if self.len < self.inline.len() {
            self.inline[self.len] = item;
            self.len += 1;
        } else {
            self.spill.push(item);
        }
    }

    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<(u32, f32)> {
        if let Some(item) = self.spill.pop() {
            return Some(item);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        Some(self.inline[self.len])
    }
}
