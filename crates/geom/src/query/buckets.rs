//! Nearest neighbours among 2D points that change every evaluation (an object's projected
//! points): a uniform bucket grid with a pyramid of occupancy counts over it, both rebuilt in
//! linear time, searched nearest-first down the pyramid with exact pruning by cell boxes. Far
//! cheaper to rebuild than a k-d tree, which is what a per-step 2D term needs; and a query far
//! from every point (a mask pixel the model does not cover yet) skips whole empty regions
//! instead of walking rings of empty cells.

use glam::DVec2;

/// Rings of buckets searched around a query's own before the pyramid.
const RINGS: usize = 2;

/// Buckets per axis at most (2^12), so the pyramid has at most this many levels above them.
const MAX_LEVELS: usize = 12;

/// A uniform grid of buckets over a 2D point set.
#[derive(Debug, Clone, Default)]
pub struct PointBuckets2 {
    origin: DVec2,
    cell: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// Start of each bucket in `items` (nx·ny + 1 entries).
    starts: Vec<u32>,
    /// Point indices and positions, bucket by bucket.
    items: Vec<(u32, DVec2)>,
    /// Occupancy pyramid: level `l` (from 1) has cells of 2^l × 2^l buckets, each with its
    /// point count; the last level is one cell.
    levels: Vec<PyramidLevel>,
    /// A rebuild's fill cursors, kept for the next.
    fill: Vec<u32>,
}

/// One level of the occupancy pyramid.
#[derive(Debug, Clone, Default)]
struct PyramidLevel {
    nx: usize,
    ny: usize,
    counts: Vec<u32>,
}

impl PointBuckets2 {
    /// Buckets for `points`, about `per_bucket` points to a bucket.
    pub fn new(points: &[DVec2], per_bucket: f64) -> PointBuckets2 {
        let mut b = PointBuckets2::default();
        b.rebuild(points, per_bucket);
        b
    }

    /// Re-buckets a new point set, reusing the allocations.
    pub fn rebuild(&mut self, points: &[DVec2], per_bucket: f64) {
        self.items.clear();
        self.starts.clear();
        let finite = points.iter().filter(|p| p.is_finite());
        let (lo, hi) = finite.fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        if lo.x.partial_cmp(&hi.x).is_none_or(|o| o.is_gt()) {
            self.nx = 0;
            self.ny = 0;
            return;
        }
        let extent = (hi - lo).max(DVec2::splat(1e-9));
        let n = points.len().max(1) as f64;
        let cell = ((extent.x * extent.y) * per_bucket.max(0.5) / n)
            .sqrt()
            .max(extent.max_element() / 2048.0)
            .max(1e-9);
        self.origin = lo;
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        self.nx = ((extent.x * self.inv_cell) as usize + 1).min(1 << MAX_LEVELS);
        self.ny = ((extent.y * self.inv_cell) as usize + 1).min(1 << MAX_LEVELS);
        let cells = self.nx * self.ny;
        let key = |s: &Self, p: DVec2| {
            let (x, y) = s.cell_of(p);
            y * s.nx + x
        };
        let mut fill = std::mem::take(&mut self.fill);
        fill.clear();
        fill.resize(cells + 1, 0);
        for p in points.iter().filter(|p| p.is_finite()) {
            fill[key(self, *p) + 1] += 1;
        }
        for i in 0..cells {
            fill[i + 1] += fill[i];
        }
        self.starts.extend_from_slice(&fill);
        self.items.resize(fill[cells] as usize, (0, DVec2::ZERO));
        for (i, p) in points.iter().enumerate().filter(|(_, p)| p.is_finite()) {
            let slot = &mut fill[key(self, *p)];
            self.items[*slot as usize] = (i as u32, *p);
            *slot += 1;
        }
        self.fill = fill;
        self.build_pyramid();
    }

    /// Sums each 2 × 2 block of the level below, up to a single cell.
    fn build_pyramid(&mut self) {
        let mut used = 0;
        let (mut nx, mut ny) = (self.nx, self.ny);
        while nx > 1 || ny > 1 {
            let (px, py) = (nx.div_ceil(2), ny.div_ceil(2));
            if self.levels.len() <= used {
                self.levels.push(PyramidLevel::default());
            }
            let (below, rest) = self.levels.split_at_mut(used);
            let level = &mut rest[0];
            level.nx = px;
            level.ny = py;
            level.counts.clear();
            level.counts.resize(px * py, 0);
            for y in 0..ny {
                for x in 0..nx {
                    let c = match below.last() {
                        None => self.starts[y * nx + x + 1] - self.starts[y * nx + x],
                        Some(b) => b.counts[y * nx + x],
                    };
                    level.counts[(y / 2) * px + x / 2] += c;
                }
            }
            used += 1;
            (nx, ny) = (px, py);
        }
        self.levels.truncate(used);
    }

    /// Squared distance from `q` to the box of cell (x, y) at pyramid level `level` (0: the
    /// buckets), widened by a hair so that rounding in `cell_of` never makes it exceed the
    /// distance to a point inside.
    #[inline]
    fn cell_distance(&self, level: usize, x: usize, y: usize, q: DVec2) -> f64 {
        let size = self.cell * (1u64 << level) as f64;
        let slack = self.cell * 1e-9;
        let lo = self.origin + DVec2::new(x as f64, y as f64) * size - slack;
        let hi = lo + size + 2.0 * slack;
        let d = (lo - q).max(q - hi).max(DVec2::ZERO);
        d.length_squared()
    }

    /// Point count of cell (x, y) at `level`.
    #[inline]
    fn count(&self, level: usize, x: usize, y: usize) -> u32 {
        if level == 0 {
            let k = y * self.nx + x;
            self.starts[k + 1] - self.starts[k]
        } else {
            let l = &self.levels[level - 1];
            l.counts[y * l.nx + x]
        }
    }

    /// Cells per row and column at `level`.
    #[inline]
    fn dims(&self, level: usize) -> (usize, usize) {
        if level == 0 {
            (self.nx, self.ny)
        } else {
            let l = &self.levels[level - 1];
            (l.nx, l.ny)
        }
    }

    #[inline(always)]
    fn cell_of(&self, p: DVec2) -> (usize, usize) {
        let u = ((p - self.origin) * self.inv_cell).max(DVec2::ZERO);
        (
            (u.x as usize).min(self.nx - 1),
            (u.y as usize).min(self.ny - 1),
        )
    }

    /// The first rings of buckets around `q`'s own: what settles a query near the points (the
    /// common case, once a fit is near its answer) without the pyramid. True when the rings
    /// prove `best` the nearest.
    fn search_rings(&self, q: DVec2, best: &mut (u32, f64)) -> bool {
        let (cx, cy) = self.cell_of(q);
        for r in 0..=RINGS.min(self.nx.max(self.ny)) {
            let (x0, x1) = (cx.saturating_sub(r), (cx + r).min(self.nx - 1));
            let (y0, y1) = (cy.saturating_sub(r), (cy + r).min(self.ny - 1));
            // The buckets of a row are contiguous in `items`: a row's run is one slice.
            let mut scan = |first: usize, last: usize| {
                let run = self.starts[first] as usize..self.starts[last + 1] as usize;
                for &(i, p) in &self.items[run] {
                    let d = (p - q).length_squared();
                    if d < best.1 || (d == best.1 && i < best.0) {
                        *best = (i, d);
                    }
                }
            };
            for y in y0..=y1 {
                let row = y * self.nx;
                if r == 0 || y + r == cy || y == cy + r {
                    scan(row + x0, row + x1);
                } else {
                    if cx >= r {
                        scan(row + cx - r, row + cx - r);
                    }
                    if cx + r < self.nx {
                        scan(row + cx + r, row + cx + r);
                    }
                }
            }
            // Every bucket not yet searched lies outside the block of rings ≤ r. The nearest
            // such bucket is at least this far from q (a side clipped by the grid has none);
            // one exactly as far could hold an equally near point of lower index.
            let lo = self.origin + DVec2::new(x0 as f64, y0 as f64) * self.cell;
            let hi = self.origin + DVec2::new((x1 + 1) as f64, (y1 + 1) as f64) * self.cell;
            let mut gap = f64::INFINITY;
            if x0 > 0 {
                gap = gap.min(q.x - lo.x);
            }
            if x1 + 1 < self.nx {
                gap = gap.min(hi.x - q.x);
            }
            if y0 > 0 {
                gap = gap.min(q.y - lo.y);
            }
            if y1 + 1 < self.ny {
                gap = gap.min(hi.y - q.y);
            }
            if best.0 != u32::MAX && (gap == f64::INFINITY || (gap > 0.0 && gap * gap > best.1)) {
                return true;
            }
        }
        false
    }

    /// Index and squared distance of the nearest point to `q` (the lowest index among equally
    /// near ones); `None` when there are no points.
    pub fn nearest(&self, q: DVec2) -> Option<(usize, f64)> {
        self.nearest_from(q, None)
    }

    /// [`PointBuckets2::nearest`], bounded from the start by `hint`, one of the set's points
    /// (its index and position; e.g. the previous query's answer) when it is far: neighbouring
    /// queries far from the set then prune from the first cell. The answer is the same as
    /// without it.
    pub fn nearest_from(&self, q: DVec2, hint: Option<(usize, DVec2)>) -> Option<(usize, f64)> {
        if self.items.is_empty() {
            return None;
        }
        // The rings prove an answer only within their reach: a hint beyond it skips them for
        // the pyramid, bounded by the hint; a hint within it is left out (the rings settle such
        // a query as fast without one).
        let reach = (RINGS + 1) as f64 * self.cell;
        let far_hint = hint
            .map(|(i, p)| (i as u32, (p - q).length_squared()))
            .filter(|&(_, d)| d.is_finite() && d > reach * reach);
        let mut best = (u32::MAX, f64::INFINITY);
        match far_hint {
            Some(h) => best = h,
            None => {
                if self.search_rings(q, &mut best) {
                    return Some((best.0 as usize, best.1));
                }
            }
        }
        self.search_pyramid(q, &mut best);
        (best.0 != u32::MAX).then_some((best.0 as usize, best.1))
    }

    /// Depth-first down the pyramid, nearer cells first; a cell is skipped when its box is
    /// farther than the best point so far (not when equally far, so ties resolve to the lowest
    /// index). At most 3 cells wait per level above the one searched, plus its 4 children.
    /// Kept out of line: most queries settle in the rings.
    #[inline(never)]
    fn search_pyramid(&self, q: DVec2, best: &mut (u32, f64)) {
        let top = self.levels.len();
        let mut stack = [(0u8, 0u32, 0u32, 0.0f64); 4 * (MAX_LEVELS + 1)];
        stack[0] = (top as u8, 0, 0, self.cell_distance(top, 0, 0, q));
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (level, x, y, lower) = stack[len];
            if lower > best.1 {
                continue;
            }
            let (level, x, y) = (level as usize, x as usize, y as usize);
            if level == 0 {
                let k = y * self.nx + x;
                for &(i, p) in &self.items[self.starts[k] as usize..self.starts[k + 1] as usize] {
                    let d = (p - q).length_squared();
                    if d < best.1 || (d == best.1 && i < best.0) {
                        *best = (i, d);
                    }
                }
                continue;
            }
            let (cx, cy) = self.dims(level - 1);
            let mut children: [(u32, u32, f64); 4] = [(0, 0, f64::INFINITY); 4];
            let mut n = 0;
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (u, v) = (2 * x + dx, 2 * y + dy);
                if u < cx && v < cy && self.count(level - 1, u, v) > 0 {
                    let d = self.cell_distance(level - 1, u, v, q);
                    if d <= best.1 {
                        children[n] = (u as u32, v as u32, d);
                        n += 1;
                    }
                }
            }
            // Farthest pushed first, so the nearest is searched first.
            children[..n].sort_unstable_by(|a, b| b.2.total_cmp(&a.2));
            for &(u, v, d) in &children[..n] {
                stack[len] = ((level - 1) as u8, u, v, d);
                len += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn nearest_matches_brute_force(pts in prop::collection::vec((-50.0f64..50.0, -30.0f64..30.0), 1..300),
                                       qs in prop::collection::vec((-80.0f64..80.0, -60.0f64..60.0), 1..40),
                                       per in 0.5f64..8.0) {
            let pts: Vec<DVec2> = pts.into_iter().map(|(x, y)| DVec2::new(x, y)).collect();
            let b = PointBuckets2::new(&pts, per);
            for (x, y) in qs {
                let q = DVec2::new(x, y);
                let want = pts.iter().map(|p| (*p - q).length_squared()).fold(f64::INFINITY, f64::min);
                let (i, d) = b.nearest(q).unwrap();
                prop_assert_eq!(d, want);
                prop_assert_eq!((pts[i] - q).length_squared(), d);
                // the lowest index among equally near points
                let first = pts.iter().position(|p| (*p - q).length_squared() == want).unwrap();
                prop_assert_eq!(i, first);
            }
        }
    }

    proptest! {
        /// Any of the set's points as a hint (near the query or not) gives the answer without
        /// one, ties included: on a pixel lattice, where ties are common, and off it.
        #[test]
        fn a_hint_never_changes_the_answer(pts in prop::collection::vec((0i32..40, 0i32..30), 1..300),
                                           qs in prop::collection::vec((-60i32..100, -60i32..90, 0usize..300), 1..40),
                                           jitter in prop::bool::ANY) {
            let shift = |v: i32, k: usize| v as f64 + if jitter { (k % 7) as f64 * 0.13 } else { 0.0 };
            let pts: Vec<DVec2> = pts.iter().enumerate().map(|(k, &(x, y))| DVec2::new(shift(x, k), shift(y, k + 3))).collect();
            let b = PointBuckets2::new(&pts, 3.0);
            for (x, y, h) in qs {
                let q = DVec2::new(x as f64 * 0.5, y as f64 * 0.5);
                let h = h % pts.len();
                prop_assert_eq!(b.nearest_from(q, Some((h, pts[h]))), b.nearest(q));
            }
        }
    }

    proptest! {
        #[test]
        fn ties_on_pixel_grids_resolve_to_the_lowest_index(pts in prop::collection::vec((0i32..12, 0i32..8), 1..200),
                                                          qs in prop::collection::vec((-20i32..30, -20i32..30), 1..40)) {
            let pts: Vec<DVec2> = pts.into_iter().map(|(x, y)| DVec2::new(x as f64, y as f64)).collect();
            let b = PointBuckets2::new(&pts, 3.0);
            for (x, y) in qs {
                let q = DVec2::new(x as f64, y as f64);
                let want = pts.iter().map(|p| (*p - q).length_squared()).fold(f64::INFINITY, f64::min);
                let first = pts.iter().position(|p| (*p - q).length_squared() == want).unwrap();
                prop_assert_eq!(b.nearest(q), Some((first, want)));
            }
        }
    }

    #[test]
    fn degenerate_sets() {
        assert!(PointBuckets2::new(&[], 2.0).nearest(DVec2::ZERO).is_none());
        let same = vec![DVec2::new(3.0, 4.0); 10];
        assert_eq!(
            PointBuckets2::new(&same, 2.0)
                .nearest(DVec2::ZERO)
                .unwrap()
                .1,
            25.0
        );
        let line: Vec<DVec2> = (0..100).map(|i| DVec2::new(i as f64, 0.0)).collect();
        assert_eq!(
            PointBuckets2::new(&line, 2.0)
                .nearest(DVec2::new(50.2, 7.0))
                .unwrap()
                .0,
            50
        );
        let with_nan = vec![DVec2::new(f64::NAN, 0.0), DVec2::new(1.0, 1.0)];
        assert_eq!(
            PointBuckets2::new(&with_nan, 2.0)
                .nearest(DVec2::ZERO)
                .unwrap()
                .0,
            1
        );
    }
}
