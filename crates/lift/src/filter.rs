//! The pixel-level filters of lifting: mask erosion, flying-pixel (depth-edge) removal, the depth
//! window around the people, and even subsampling to a point budget.

/// Erodes a binary mask with a 3×3 square once (pixels outside the image count as outside).
pub fn erode(mask: &[bool], width: usize, height: usize) -> Vec<bool> {
    let mut out = vec![false; mask.len()];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            if !mask[i] || x == 0 || y == 0 || x + 1 == width || y + 1 == height {
                continue;
            }
            out[i] = (y - 1..=y + 1).all(|yy| (x - 1..=x + 1).all(|xx| mask[yy * width + xx]));
        }
    }
    out
}

/// Marks depth edges: a valid pixel whose 3×3 neighbourhood of valid depths spans more than
/// `rtol` times its own depth. MoGe (like every monocular depth network) smears depth across
/// object boundaries; the points there float between foreground and background ("flying
/// pixels"). The reference removes them with this test at `rtol` = 0.02.
pub fn depth_edges(depth: &[Option<f64>], width: usize, height: usize, rtol: f64) -> Vec<bool> {
    let mut out = vec![false; depth.len()];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let Some(z) = depth[i] else { continue };
            let (mut lo, mut hi) = (z, z);
            for yy in y.saturating_sub(1)..=(y + 1).min(height - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(width - 1) {
                    if let Some(d) = depth[yy * width + xx] {
                        lo = lo.min(d);
                        hi = hi.max(d);
                    }
                }
            }
            out[i] = hi - lo > rtol * z;
        }
    }
    out
}

/// Indices `0..n` thinned evenly to at most `budget` (all of them when `budget` is 0 or ≥ n).
/// Even strides over row-major pixels keep the spatial coverage of the mask; no randomness.
pub fn even_subset(n: usize, budget: usize) -> Vec<usize> {
    if budget == 0 || n <= budget {
        return (0..n).collect();
    }
    (0..budget).map(|i| i * n / budget).collect()
}

/// The depth window the reference keeps object points in: depth within
/// `z_mean ± factor · ½ · max(x extent, y extent)` of the people's points in the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthWindow {
    /// Lowest kept depth, metres.
    pub near: f64,
    /// Highest kept depth, metres.
    pub far: f64,
}

impl DepthWindow {
    /// The window around a set of people's points, or `None` without points.
    pub fn around(points: &[glam::DVec3], factor: f64) -> Option<DepthWindow> {
        if points.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = (
            glam::DVec3::splat(f64::INFINITY),
            glam::DVec3::splat(f64::NEG_INFINITY),
        );
        let mut z = 0.0;
        for p in points {
            lo = lo.min(*p);
            hi = hi.max(*p);
            z += p.z;
        }
        let z = z / points.len() as f64;
        let half = factor * 0.5 * (hi.x - lo.x).max(hi.y - lo.y);
        Some(DepthWindow {
            near: z - half,
            far: z + half,
        })
    }

    /// Whether a depth lies inside.
    pub fn contains(&self, z: f64) -> bool {
        z >= self.near && z <= self.far
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The brute-force definition of erosion, pixel by pixel.
    fn erode_reference(mask: &[bool], w: usize, h: usize) -> Vec<bool> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                (-1..=1).all(|dy| {
                    (-1..=1).all(|dx| {
                        let (xx, yy) = (x + dx, y + dy);
                        xx >= 0
                            && yy >= 0
                            && xx < w as i64
                            && yy < h as i64
                            && mask[(yy * w as i64 + xx) as usize]
                    })
                })
            })
            .collect()
    }

    proptest! {
        #[test]
        fn erosion_matches_its_definition(w in 1usize..12, h in 1usize..12, bits in proptest::collection::vec(any::<bool>(), 144)) {
            let mask: Vec<bool> = bits[..w * h].to_vec();
            prop_assert_eq!(erode(&mask, w, h), erode_reference(&mask, w, h));
        }

        #[test]
        fn even_subsets_are_sorted_distinct_and_within_budget(n in 0usize..5000, budget in 0usize..2000) {
            let s = even_subset(n, budget);
            prop_assert_eq!(s.len(), if budget == 0 { n } else { n.min(budget) });
            prop_assert!(s.windows(2).all(|w| w[0] < w[1]));
            prop_assert!(s.iter().all(|&i| i < n));
        }
    }

    #[test]
    fn a_step_in_depth_is_an_edge_on_both_sides_and_a_flat_plane_is_not() {
        let (w, h) = (8, 4);
        // left half at 2 m, right half at 3 m
        let depth: Vec<Option<f64>> = (0..w * h)
            .map(|i| Some(if i % w < 4 { 2.0 } else { 3.0 }))
            .collect();
        let e = depth_edges(&depth, w, h, 0.02);
        for y in 0..h {
            for x in 0..w {
                assert_eq!(e[y * w + x], x == 3 || x == 4, "pixel ({x}, {y})");
            }
        }
        // a slanted plane changes depth by 1 % per pixel: not an edge at rtol 0.02 (span 2 % of ≥ 1)
        let slant: Vec<Option<f64>> = (0..w * h)
            .map(|i| Some(1.0 + 0.004 * (i % w) as f64))
            .collect();
        assert!(depth_edges(&slant, w, h, 0.02).iter().all(|e| !e));
        // invalid neighbours are ignored
        let holes: Vec<Option<f64>> = (0..w * h).map(|i| (i % 3 != 0).then_some(2.0)).collect();
        assert!(depth_edges(&holes, w, h, 0.02).iter().all(|e| !e));
    }

    #[test]
    fn the_depth_window_is_centred_on_the_people() {
        let pts = [
            glam::DVec3::new(0.0, -0.8, 3.0),
            glam::DVec3::new(0.4, 0.9, 3.2),
        ];
        let win = DepthWindow::around(&pts, 0.8).unwrap();
        assert!((win.near - (3.1 - 0.68)).abs() < 1e-12 && (win.far - (3.1 + 0.68)).abs() < 1e-12);
        assert!(win.contains(3.5) && !win.contains(4.0));
        assert!(DepthWindow::around(&[], 0.8).is_none());
    }
}
