//! Nearest neighbours in 2D and 3D point sets: a static k-d tree, plus the reductions the
//! objective needs (one-sided Chamfer distance and the paper's minimum distance "MD").
//!
//! The tree keeps points in f64 and reorders a copy of them so that each leaf's points are
//! contiguous; queries descend the nearer side first and skip a side whose splitting plane is
//! farther than the best distance so far.

use rayon::prelude::*;

const LEAF_SIZE: usize = 8;

/// Squared Euclidean distance.
#[inline]
fn squared<const D: usize>(p: &[f64; D], q: &[f64; D]) -> f64 {
    let mut d = 0.0;
    for k in 0..D {
        let t = p[k] - q[k];
        d += t * t;
    }
    d
}

#[derive(Debug, Clone, Copy)]
enum Node {
    Leaf {
        start: u32,
        end: u32,
    },
    Split {
        axis: u8,
        value: f64,
        left: u32,
        right: u32,
    },
}

/// A static k-d tree over `D`-dimensional points.
#[derive(Debug, Clone)]
pub struct KdTree<const D: usize> {
    nodes: Vec<Node>,
    /// Tight bounding box of each node's points: a query far from the set skips a subtree by
    /// its box, which a splitting plane alone cannot prove.
    bounds: Vec<([f64; D], [f64; D])>,
    points: Vec<[f64; D]>,
    index: Vec<u32>,
}

/// Squared distance from `q` to the box `b` (0 inside).
#[inline]
fn box_distance<const D: usize>(b: &([f64; D], [f64; D]), q: &[f64; D]) -> f64 {
    let mut d = 0.0;
    for ((lo, hi), x) in b.0.iter().zip(&b.1).zip(q) {
        let t = (lo - x).max(x - hi).max(0.0);
        d += t * t;
    }
    d
}

/// How per-point nearest distances are reduced to one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reduction {
    /// Mean of squared distances.
    Mean,
    /// Minimum of squared distances.
    Min,
}

/// The answer of a nearest-neighbour query: which point, where, and how far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearestHit<const D: usize> {
    /// The nearest point's coordinates.
    pub point: [f64; D],
    /// Its index in the slice the tree was built from.
    pub index: usize,
    /// The squared distance from the query to it.
    pub distance_squared: f64,
}

impl NearestHit<3> {
    /// The nearest point as a glam vector.
    pub fn position(&self) -> glam::DVec3 {
        glam::DVec3::from_array(self.point)
    }
}

impl KdTree<3> {
    /// [`KdTree::nearest_point`] for a glam query point.
    pub fn closest(&self, q: glam::DVec3) -> Option<NearestHit<3>> {
        self.nearest_point(&q.to_array())
    }
}

impl<const D: usize> KdTree<D> {
    /// Builds the tree; an empty set gives a tree whose queries return `None`.
    pub fn new(points: &[[f64; D]]) -> KdTree<D> {
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1);
        if !points.is_empty() {
            build(points, &mut order, 0, &mut nodes);
        }
        let sorted: Vec<[f64; D]> = order.iter().map(|&i| points[i as usize]).collect();
        let mut bounds = vec![([f64::INFINITY; D], [f64::NEG_INFINITY; D]); nodes.len()];
        if !nodes.is_empty() {
            fill_bounds(&nodes, &sorted, 0, &mut bounds);
        }
        KdTree {
            nodes,
            bounds,
            points: sorted,
            index: order,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Index (into the input slice) and squared distance of the nearest point to `q`.
    pub fn nearest(&self, q: &[f64; D]) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let mut best = (u32::MAX, f64::INFINITY);
        self.search(0, q, &mut best);
        Some((self.index[best.0 as usize] as usize, best.1))
    }

    /// The nearest point itself, with its input index and squared distance; `None` for an
    /// empty tree.
    pub fn nearest_point(&self, q: &[f64; D]) -> Option<NearestHit<D>> {
        if self.points.is_empty() {
            return None;
        }
        let mut best = (u32::MAX, f64::INFINITY);
        self.search(0, q, &mut best);
        Some(self.hit(best))
    }

    /// The answer for a search's `(slot, squared distance)`.
    fn hit(&self, (slot, distance_squared): (u32, f64)) -> NearestHit<D> {
        NearestHit {
            point: self.points[slot as usize],
            index: self.index[slot as usize] as usize,
            distance_squared,
        }
    }

    /// The nearest point to `q`, starting from `start` (any point of the set, e.g. the previous
    /// query's answer): its distance bounds the search from the first node, which makes
    /// spatially coherent queries cheap. The answer is the nearest all the same; `start` itself
    /// when no point is strictly nearer.
    pub fn nearest_point_from(&self, q: &[f64; D], start: &NearestHit<D>) -> NearestHit<D> {
        let mut best = (u32::MAX, squared(&start.point, q));
        self.search(0, q, &mut best);
        if best.0 == u32::MAX {
            return NearestHit {
                distance_squared: best.1,
                ..*start
            };
        }
        self.hit(best)
    }

    /// The nearest point to `q` if it is strictly nearer than `bound` (a squared distance):
    /// what a minimum over many queries needs, since every query after the first only has to
    /// beat the best so far.
    pub fn nearest_point_below(&self, q: &[f64; D], bound: f64) -> Option<NearestHit<D>> {
        if self.points.is_empty() {
            return None;
        }
        let mut best = (u32::MAX, bound);
        self.search(0, q, &mut best);
        (best.0 != u32::MAX).then(|| self.hit(best))
    }

    /// Depth-first, nearer side first; the farther side is skipped when its splitting plane
    /// or its box is no nearer than the best point so far. `best` may start from any point's
    /// distance (a warm start): the answer is still the nearest.
    fn search(&self, n: usize, q: &[f64; D], best: &mut (u32, f64)) {
        match self.nodes[n] {
            Node::Leaf { start, end } => {
                for s in start..end {
                    let d = squared(&self.points[s as usize], q);
                    if d < best.1 {
                        *best = (s, d);
                    }
                }
            }
            Node::Split {
                axis,
                value,
                left,
                right,
            } => {
                let diff = q[axis as usize] - value;
                let (near, far) = if diff <= 0.0 {
                    (left, right)
                } else {
                    (right, left)
                };
                if box_distance(&self.bounds[near as usize], q) < best.1 {
                    self.search(near as usize, q, best);
                }
                if diff * diff < best.1 && box_distance(&self.bounds[far as usize], q) < best.1 {
                    self.search(far as usize, q, best);
                }
            }
        }
    }

    /// The `k` nearest points to `q` as (input index, squared distance), nearest first (ties in
    /// input order). Fewer when the tree holds fewer points.
    pub fn k_nearest(&self, q: &[f64; D], k: usize) -> Vec<(usize, f64)> {
        let mut best: Vec<(f64, u32)> = Vec::with_capacity(k + 1);
        if k > 0 && !self.points.is_empty() {
            self.search_k(0, q, k, &mut best);
        }
        let mut out: Vec<(usize, f64)> = best
            .into_iter()
            .map(|(d, s)| (self.index[s as usize] as usize, d))
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    /// `best` is kept sorted by distance, at most `k` long.
    fn search_k(&self, n: usize, q: &[f64; D], k: usize, best: &mut Vec<(f64, u32)>) {
        let worst = |best: &Vec<(f64, u32)>| {
            if best.len() < k {
                f64::INFINITY
            } else {
                best[best.len() - 1].0
            }
        };
        match self.nodes[n] {
            Node::Leaf { start, end } => {
                for s in start..end {
                    let d = squared(&self.points[s as usize], q);
                    if d <= worst(best) {
                        let at = best.partition_point(|e| e.0 <= d);
                        best.insert(at, (d, s));
                        best.truncate(k);
                    }
                }
            }
            Node::Split {
                axis,
                value,
                left,
                right,
            } => {
                let diff = q[axis as usize] - value;
                let (near, far) = if diff <= 0.0 {
                    (left, right)
                } else {
                    (right, left)
                };
                self.search_k(near as usize, q, k, best);
                if diff * diff <= worst(best) {
                    self.search_k(far as usize, q, k, best);
                }
            }
        }
    }

    /// Nearest neighbours of many queries, in parallel.
    pub fn nearest_many(&self, queries: &[[f64; D]]) -> Vec<Option<(usize, f64)>> {
        queries.par_iter().map(|q| self.nearest(q)).collect()
    }
}

/// Fills `bounds[n]` (and its subtree's) with the tight box of the node's points.
fn fill_bounds<const D: usize>(
    nodes: &[Node],
    points: &[[f64; D]],
    n: usize,
    bounds: &mut [([f64; D], [f64; D])],
) -> ([f64; D], [f64; D]) {
    let b = match nodes[n] {
        Node::Leaf { start, end } => {
            let mut b = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
            for p in &points[start as usize..end as usize] {
                for ((lo, hi), x) in b.0.iter_mut().zip(b.1.iter_mut()).zip(p) {
                    *lo = lo.min(*x);
                    *hi = hi.max(*x);
                }
            }
            b
        }
        Node::Split { left, right, .. } => {
            let l = fill_bounds(nodes, points, left as usize, bounds);
            let r = fill_bounds(nodes, points, right as usize, bounds);
            let mut b = l;
            for k in 0..D {
                b.0[k] = b.0[k].min(r.0[k]);
                b.1[k] = b.1[k].max(r.1[k]);
            }
            b
        }
    };
    bounds[n] = b;
    b
}

/// The order of a point set along a Morton (Z-order) curve over its bounding box, as indices.
/// A rigid motion keeps neighbours neighbours, so queries taken in this order stay close to
/// each other in any pose, and each exact search can start from the previous answer
/// ([`KdTree::nearest_point_from`]).
pub fn spatial_order(points: &[glam::DVec3]) -> Vec<u32> {
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    if points.len() < 3 {
        return order;
    }
    let (lo, hi) = points.iter().fold(
        (
            glam::DVec3::splat(f64::INFINITY),
            glam::DVec3::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let extent = (hi - lo).max_element().max(f64::MIN_POSITIVE);
    // 10 bits per axis: a 1 m set in 1 mm cells.
    let spread = |x: f64| -> u32 {
        let mut v = ((x / extent * 1023.0).clamp(0.0, 1023.0)) as u32;
        v = (v | (v << 16)) & 0x0300_00ff;
        v = (v | (v << 8)) & 0x0300_f00f;
        v = (v | (v << 4)) & 0x030c_30c3;
        (v | (v << 2)) & 0x0924_9249
    };
    order.sort_by_cached_key(|&i| {
        let d = points[i as usize] - lo;
        spread(d.x) | (spread(d.y) << 1) | (spread(d.z) << 2)
    });
    order
}

fn build<const D: usize>(
    points: &[[f64; D]],
    order: &mut [u32],
    offset: u32,
    nodes: &mut Vec<Node>,
) -> u32 {
    let id = nodes.len() as u32;
    if order.len() <= LEAF_SIZE {
        nodes.push(Node::Leaf {
            start: offset,
            end: offset + order.len() as u32,
        });
        return id;
    }
    // Split the widest axis at the median.
    let mut lo = [f64::INFINITY; D];
    let mut hi = [f64::NEG_INFINITY; D];
    for &i in order.iter() {
        for k in 0..D {
            lo[k] = lo[k].min(points[i as usize][k]);
            hi[k] = hi[k].max(points[i as usize][k]);
        }
    }
    let axis = (0..D)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    if hi[axis] - lo[axis] <= 0.0 {
        // All points coincide: one (possibly large) leaf.
        nodes.push(Node::Leaf {
            start: offset,
            end: offset + order.len() as u32,
        });
        return id;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        points[a as usize][axis].total_cmp(&points[b as usize][axis])
    });
    let value = points[order[mid] as usize][axis];
    nodes.push(Node::Leaf { start: 0, end: 0 });
    let (left_part, right_part) = order.split_at_mut(mid);
    let left = build(points, left_part, offset, nodes);
    let right = build(points, right_part, offset + mid as u32, nodes);
    nodes[id as usize] = Node::Split {
        axis: axis as u8,
        value,
        left,
        right,
    };
    id
}

/// One-sided Chamfer distance: the squared distance from each point of `from` to its nearest
/// point of `to`, reduced by mean or min. `None` when either set is empty.
pub fn one_sided_distance<const D: usize>(
    from: &[[f64; D]],
    to: &KdTree<D>,
    reduction: Reduction,
) -> Option<f64> {
    if from.is_empty() || to.is_empty() {
        return None;
    }
    let d = from
        .iter()
        .map(|q| to.nearest(q).map_or(f64::INFINITY, |(_, d)| d));
    Some(match reduction {
        Reduction::Mean => d.sum::<f64>() / from.len() as f64,
        Reduction::Min => d.fold(f64::INFINITY, f64::min),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute<const D: usize>(pts: &[[f64; D]], q: &[f64; D]) -> f64 {
        pts.iter()
            .map(|p| (0..D).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    }

    proptest! {
        #[test]
        fn nearest_3d_matches_brute_force(pts in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..300),
                                          qs in prop::collection::vec(prop::array::uniform3(-6.0f64..6.0), 1..30)) {
            let tree = KdTree::new(&pts);
            for q in &qs {
                let (i, d) = tree.nearest(q).unwrap();
                prop_assert_eq!(d, brute(&pts, q));
                prop_assert_eq!(brute(&pts[i..i + 1], q), d);
            }
        }

        #[test]
        fn warm_started_and_bounded_queries_match_brute_force(pts in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..300),
                                                             qs in prop::collection::vec(prop::array::uniform3(-8.0f64..8.0), 1..30),
                                                             start in 0usize..300, bound in 0.0f64..20.0) {
            let tree = KdTree::new(&pts);
            let first = tree.nearest_point(&pts[start % pts.len()]).unwrap();
            let mut hint = first;
            for q in &qs {
                let want = brute(&pts, q);
                // from the previous answer, and from a fixed, possibly far, point
                hint = tree.nearest_point_from(q, &hint);
                prop_assert_eq!(hint.distance_squared, want);
                prop_assert_eq!(brute(&pts[hint.index..hint.index + 1], q), want);
                prop_assert_eq!(hint.point, pts[hint.index]);
                let from_first = tree.nearest_point_from(q, &first);
                prop_assert_eq!(from_first.distance_squared, want);
                match tree.nearest_point_below(q, bound) {
                    Some(hit) => {
                        prop_assert!(want < bound);
                        prop_assert_eq!(hit.distance_squared, want);
                        prop_assert_eq!(hit.point, pts[hit.index]);
                    }
                    None => prop_assert!(want >= bound),
                }
            }
        }

        #[test]
        fn nearest_2d_matches_brute_force_with_duplicates(pts in prop::collection::vec(prop::array::uniform2(0i32..20), 1..200),
                                                          qs in prop::collection::vec(prop::array::uniform2(-2.0f64..22.0), 1..30)) {
            // Integer pixel grids have many ties and duplicates.
            let pts: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
            let tree = KdTree::new(&pts);
            for q in &qs {
                prop_assert_eq!(tree.nearest(q).unwrap().1, brute(&pts, q));
            }
        }

        #[test]
        fn k_nearest_matches_brute_force(pts in prop::collection::vec(prop::array::uniform3(-3i32..3), 1..200),
                                         q in prop::array::uniform3(-4.0f64..4.0), k in 0usize..20) {
            // integer coordinates: many equal distances, so ties are exercised
            let pts: Vec<[f64; 3]> = pts.iter().map(|p| p.map(|c| c as f64)).collect();
            let tree = KdTree::new(&pts);
            let got = tree.k_nearest(&q, k);
            let mut all: Vec<(usize, f64)> = pts.iter().enumerate().map(|(i, p)| (i, brute(&[*p], &q))).collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            all.truncate(k);
            prop_assert_eq!(got.len(), all.len());
            // the same distances; indices may differ only among equal distances
            for (g, b) in got.iter().zip(&all) {
                prop_assert_eq!(g.1, b.1);
                prop_assert_eq!(brute(&pts[g.0..g.0 + 1], &q), g.1);
            }
            let mut ids: Vec<usize> = got.iter().map(|g| g.0).collect();
            ids.sort_unstable();
            ids.dedup();
            prop_assert_eq!(ids.len(), got.len(), "no point twice");
        }
    }

    #[test]
    fn the_spatial_order_is_a_permutation_that_keeps_neighbours_together() {
        use glam::DVec3;
        // Points on a 16 x 16 x 16 lattice, shuffled: along the order, consecutive points are
        // much nearer than in the shuffled order.
        let mut rng = crate::Rng::new(3);
        let mut pts: Vec<DVec3> = (0..4096)
            .map(|i| DVec3::new((i % 16) as f64, ((i / 16) % 16) as f64, (i / 256) as f64) * 0.01)
            .collect();
        for i in (1..pts.len()).rev() {
            pts.swap(i, rng.below(i + 1));
        }
        let order = spatial_order(&pts);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert!(seen.iter().enumerate().all(|(i, &j)| j as usize == i));
        let step = |ix: &[usize]| {
            ix.windows(2)
                .map(|w| (pts[w[0]] - pts[w[1]]).length())
                .sum::<f64>()
                / ix.len() as f64
        };
        let along: Vec<usize> = order.iter().map(|&i| i as usize).collect();
        let stored: Vec<usize> = (0..pts.len()).collect();
        assert!(
            step(&along) < 0.25 * step(&stored),
            "{} vs {}",
            step(&along),
            step(&stored)
        );
        assert_eq!(spatial_order(&pts[..2]), [0, 1]);
        assert!(spatial_order(&[]).is_empty());
    }

    #[test]
    fn empty_and_coincident_sets() {
        let empty: KdTree<3> = KdTree::new(&[]);
        assert!(empty.nearest(&[0.0; 3]).is_none());
        let same = KdTree::new(&vec![[1.0, 2.0]; 50]);
        assert_eq!(same.nearest(&[1.0, 3.0]).unwrap().1, 1.0);
        let from = [[0.0, 0.0], [3.0, 0.0]];
        let to = KdTree::new(&[[1.0, 0.0]]);
        assert_eq!(one_sided_distance(&from, &to, Reduction::Mean), Some(2.5));
        assert_eq!(one_sided_distance(&from, &to, Reduction::Min), Some(1.0));
        assert_eq!(one_sided_distance(&[], &to, Reduction::Min), None);
    }
}
