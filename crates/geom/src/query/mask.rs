//! Image masks as distance queries: inside tests and distances to the boundary, for comparing a
//! projected shape with a segmentation mask.

use super::PointBuckets2;
use glam::DVec2;

/// A mask's bounding box may hold at most this many pixels (8K video is 35 M).
const MAX_MASK_BOX: usize = 1 << 26;

/// A binary image mask given by its pixels: whether a point is inside, and the distance from a
/// point outside to the mask's nearest boundary pixel (exact, through [`PointBuckets2`]).
#[derive(Debug, Clone, Default)]
pub struct PixelMask {
    x0: i64,
    y0: i64,
    width: usize,
    height: usize,
    /// Row-major inside bits over the mask's bounding box.
    bits: Vec<u64>,
    /// Mask pixels with a 4-neighbour outside the mask.
    boundary: Vec<DVec2>,
    buckets: PointBuckets2,
    /// How far (pixels) a sparse mask was grown to close its gaps; 0 for a full mask.
    closing_px: f64,
}

impl PixelMask {
    /// The mask of `pixels` (`[column, row]`, rounded to whole pixels) within an image of
    /// `image_size` where known; `None` when none is left, or when their bounding box holds more
    /// than 2²⁶ (67 M) pixels (not a mask: nothing to compare with).
    pub fn new(pixels: &[DVec2], image_size: Option<[u32; 2]>) -> Option<PixelMask> {
        let cells: Vec<(i64, i64)> = pixels
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| (p.x.round() as i64, p.y.round() as i64))
            .filter(|&(x, y)| {
                image_size.is_none_or(|[w, h]| x >= 0 && y >= 0 && x < w as i64 && y < h as i64)
            })
            .collect();
        let (x0, x1) = cells
            .iter()
            .fold((i64::MAX, i64::MIN), |(a, b), c| (a.min(c.0), b.max(c.0)));
        let (y0, y1) = cells
            .iter()
            .fold((i64::MAX, i64::MIN), |(a, b), c| (a.min(c.1), b.max(c.1)));
        let side = |lo: i64, hi: i64| hi.saturating_sub(lo).saturating_add(1);
        if cells.is_empty() || side(x0, x1).saturating_mul(side(y0, y1)) > MAX_MASK_BOX as i64 {
            return None;
        }
        // Inside bits: the pixels, each grown to a disc of radius r.
        let fill = |r: i64| {
            let mut shape = PixelMask {
                x0: x0 - r,
                y0: y0 - r,
                width: (x1 - x0 + 1 + 2 * r) as usize,
                height: (y1 - y0 + 1 + 2 * r) as usize,
                ..PixelMask::default()
            };
            shape.bits = vec![0; (shape.width * shape.height).div_ceil(64)];
            for &(x, y) in &cells {
                for dy in -r..=r {
                    for dx in -r..=r {
                        if dx * dx + dy * dy <= r * r {
                            let i = shape.bit(x + dx, y + dy).unwrap_or(0);
                            shape.bits[i / 64] |= 1 << (i % 64);
                        }
                    }
                }
            }
            shape
        };
        // A sparse subset of a mask's pixels is closed first: every pixel within its typical
        // gap of one of them is inside.
        let mut shape = fill(0);
        let gap = shape.typical_gap(&cells);
        let r = if gap >= 1.5 { gap.ceil() as i64 } else { 0 };
        if r > 0 {
            shape = fill(r);
        }
        let on_boundary = |shape: &PixelMask, x: i64, y: i64| {
            shape.is_set(x, y)
                && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(dx, dy)| !shape.is_set(x + dx, y + dy))
        };
        let mut boundary = Vec::new();
        if r == 0 {
            // (A pixel listed twice is one boundary pixel.)
            let mut seen = vec![false; shape.width * shape.height];
            for &(x, y) in &cells {
                let i = shape.bit(x, y).unwrap_or(0);
                if on_boundary(&shape, x, y) && !std::mem::replace(&mut seen[i], true) {
                    boundary.push(DVec2::new(x as f64, y as f64));
                }
            }
        } else {
            for y in shape.y0..shape.y0 + shape.height as i64 {
                for x in shape.x0..shape.x0 + shape.width as i64 {
                    if on_boundary(&shape, x, y) {
                        boundary.push(DVec2::new(x as f64, y as f64));
                    }
                }
            }
        }
        shape.buckets = PointBuckets2::new(&boundary, 3.0);
        shape.boundary = boundary;
        shape.closing_px = r as f64;
        Some(shape)
    }

    fn bit(&self, x: i64, y: i64) -> Option<usize> {
        let (dx, dy) = (x.saturating_sub(self.x0), y.saturating_sub(self.y0));
        (dx >= 0 && dy >= 0 && (dx as usize) < self.width && (dy as usize) < self.height)
            .then(|| dy as usize * self.width + dx as usize)
    }

    fn is_set(&self, x: i64, y: i64) -> bool {
        self.bit(x, y)
            .is_some_and(|i| self.bits[i / 64] >> (i % 64) & 1 == 1)
    }

    /// The typical gap between mask pixels, from the share `f` of them with a 4-neighbour in the
    /// mask: a random subset of density ρ has `f = 1 − (1 − ρ)⁴`, and its gap is `1/√ρ`. A full
    /// mask, and a thin line of pixels, have `f = 1`: gap 1.
    fn typical_gap(&self, cells: &[(i64, i64)]) -> f64 {
        let linked = cells
            .iter()
            .filter(|&&(x, y)| {
                [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(dx, dy)| self.is_set(x + dx, y + dy))
            })
            .count();
        let f = linked as f64 / cells.len().max(1) as f64;
        let density = 1.0 - (1.0 - f).max(0.0).powf(0.25);
        1.0 / density.clamp(1e-3, 1.0).sqrt()
    }

    /// Whether the pixel nearest `u` is in the mask.
    pub fn contains(&self, u: DVec2) -> bool {
        self.is_set(u.x.round() as i64, u.y.round() as i64)
    }

    /// How far (pixels) the mask was grown to close the gaps of a sparse pixel set; 0 for a full
    /// mask.
    pub fn closing_px(&self) -> f64 {
        self.closing_px
    }

    /// The boundary pixel nearest `u` and its squared distance.
    pub fn nearest_boundary(&self, u: DVec2) -> Option<(DVec2, f64)> {
        self.buckets.nearest(u).map(|(j, d)| (self.boundary[j], d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(r: f64, step: usize) -> Vec<DVec2> {
        let n = r.ceil() as i64;
        (-n..=n)
            .flat_map(|y| (-n..=n).map(move |x| (x, y)))
            .filter(|&(x, y)| ((x * x + y * y) as f64) <= r * r)
            .enumerate()
            .filter(|(i, _)| i % step == 0)
            .map(|(_, (x, y))| DVec2::new(x as f64 + 100.0, y as f64 + 50.0))
            .collect()
    }

    #[test]
    fn a_point_outside_a_mask_is_as_far_from_its_boundary_as_from_any_of_its_pixels() {
        let pixels = disc(20.0, 1);
        let shape = PixelMask::new(&pixels, None).expect("mask");
        for i in 0..200 {
            let a = i as f64 * 0.37;
            let r = 5.0 + (i % 40) as f64;
            let u = DVec2::new(100.0 + r * a.cos(), 50.0 + r * a.sin());
            let brute = pixels
                .iter()
                .map(|p| p.distance_squared(u))
                .fold(f64::INFINITY, f64::min);
            let inside = pixels.iter().any(|p| (*p - u).abs().max_element() <= 0.5);
            assert_eq!(shape.contains(u), inside, "at {u}");
            if !inside {
                let (_, d) = shape.nearest_boundary(u).expect("boundary");
                assert!((d - brute).abs() < 1e-9, "at {u}: {d} vs {brute}");
            }
        }
    }

    #[test]
    fn a_sparse_mask_is_closed_over_its_gaps_and_a_full_one_is_not() {
        assert!(PixelMask::new(&[], None).is_none());
        let full = PixelMask::new(&disc(30.0, 1), None).expect("mask");
        assert_eq!(full.closing_px(), 0.0);
        // A random tenth of the disc's pixels.
        let mut rng = crate::Rng::new(3);
        let tenth: Vec<DVec2> = disc(30.0, 1)
            .into_iter()
            .filter(|_| rng.uniform(0.0, 1.0) < 0.1)
            .collect();
        let sparse = PixelMask::new(&tenth, None).expect("mask");
        assert!(
            (3.0..=4.0).contains(&sparse.closing_px()),
            "{}",
            sparse.closing_px()
        );
        // Nearly all of the disc is inside, and nothing beyond it by more than the closing.
        let inside = disc(29.0, 1)
            .iter()
            .filter(|p| sparse.contains(**p))
            .count();
        assert!(
            inside as f64 >= 0.99 * disc(29.0, 1).len() as f64,
            "{inside}"
        );
        let centre = DVec2::new(100.0, 50.0);
        for a in 0..360 {
            let d = DVec2::from_angle((a as f64).to_radians());
            assert!(!sparse.contains(centre + d * (31.0 + sparse.closing_px())));
        }
    }

    #[test]
    fn pixels_beyond_the_image_or_spread_over_an_absurd_box_make_no_mask() {
        let far = [DVec2::new(1.0, 1.0), DVec2::new(1e9, 1e9)];
        assert!(PixelMask::new(&far, None).is_none());
        let huge = [DVec2::new(-1e300, 0.0), DVec2::new(1e300, 0.0)];
        assert!(PixelMask::new(&huge, None).is_none());
        let kept = PixelMask::new(&far, Some([64, 48])).expect("the pixel in the image");
        assert!(kept.contains(DVec2::new(1.2, 0.9)));
        assert!(PixelMask::new(&[DVec2::new(70.0, 3.0)], Some([64, 48])).is_none());
        // A projected point near the camera plane lands anywhere: never a panic.
        for u in [
            DVec2::splat(1e300),
            DVec2::splat(-1e300),
            DVec2::new(-9e18, 9e18),
        ] {
            assert!(!kept.contains(u));
            assert!(kept.nearest_boundary(u).is_some());
        }
    }
}
