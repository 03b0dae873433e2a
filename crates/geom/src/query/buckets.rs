//! Nearest neighbours among 2D points that change every evaluation (an object's projected
//! points): a uniform bucket grid, rebuilt in linear time, searched ring by ring with an exact
//! stopping rule. Far cheaper to rebuild than a k-d tree, which is what a per-step 2D term needs.

use glam::DVec2;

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
        self.nx = ((extent.x * self.inv_cell) as usize + 1).min(4096);
        self.ny = ((extent.y * self.inv_cell) as usize + 1).min(4096);
        let cells = self.nx * self.ny;
        let mut counts = vec![0u32; cells + 1];
        let key = |s: &Self, p: DVec2| s.cell_of(p).1 * s.nx + s.cell_of(p).0;
        for p in points.iter().filter(|p| p.is_finite()) {
            counts[key(self, *p) + 1] += 1;
        }
        for i in 0..cells {
            counts[i + 1] += counts[i];
        }
        self.starts = counts.clone();
        self.items.resize(counts[cells] as usize, (0, DVec2::ZERO));
        let mut fill = counts;
        for (i, p) in points.iter().enumerate().filter(|(_, p)| p.is_finite()) {
            let k = key(self, *p);
            self.items[fill[k] as usize] = (i as u32, *p);
            fill[k] += 1;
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

    /// Index and squared distance of the nearest point to `q`; `None` when there are no points.
    pub fn nearest(&self, q: DVec2) -> Option<(usize, f64)> {
        if self.items.is_empty() {
            return None;
        }
        let (cx, cy) = self.cell_of(q);
        let mut best = (u32::MAX, f64::INFINITY);
        let max_r = self.nx.max(self.ny);
        for r in 0..=max_r {
            let (x0, x1) = (cx.saturating_sub(r), (cx + r).min(self.nx - 1));
            let (y0, y1) = (cy.saturating_sub(r), (cy + r).min(self.ny - 1));
            for y in y0..=y1 {
                let full_row = r == 0 || y + r == cy || y == cy + r;
                let left = (cx >= r).then(|| cx - r);
                let right = (cx + r < self.nx && r > 0).then_some(cx + r);
                let mut visit = |x: usize| {
                    let k = y * self.nx + x;
                    for &(i, p) in &self.items[self.starts[k] as usize..self.starts[k + 1] as usize]
                    {
                        let d = (p - q).length_squared();
                        if d < best.1 || (d == best.1 && i < best.0) {
                            best = (i, d);
                        }
                    }
                };
                if full_row {
                    (x0..=x1).for_each(&mut visit);
                } else {
                    left.into_iter().chain(right).for_each(&mut visit);
                }
            }
            // Every cell not yet searched lies outside the block of rings ≤ r. The nearest such
            // cell is at least this far from q (a side clipped by the grid has none).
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
            if gap == f64::INFINITY || (gap > 0.0 && gap * gap >= best.1) {
                break;
            }
        }
        (best.0 != u32::MAX).then_some((best.0 as usize, best.1))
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
