//! What the two-sided 2D term tests a projected model point against: each (object, frame) mask
//! as an inside bitmap with its boundary pixels, and each frame's occluders (the people's nearest
//! depth and the other objects' masks on a coarse grid), so that a model point the video cannot
//! show is not asked to lie inside the object's mask.
//!
//! Built from the problem on the 2D term's first evaluation and kept with it
//! ([`SilhouetteCache`]).

use crate::problem::Problem;
use geom::query::PointBuckets2;
use glam::DVec2;
use std::sync::OnceLock;

/// Occluders within this depth (metres) behind a model point still hide it: a hand on a handle
/// is at the handle's depth, in front of it or behind, and the grid does not know which.
pub(crate) const OCCLUSION_MARGIN: f64 = 0.05;

/// Side of an occluder cell in pixels (grown for very large images, see [`OccluderGrid`]).
const OCCLUDER_CELL_PX: f64 = 4.0;

/// A mask's bounding box may hold at most this many pixels (8K video is 35 M).
const MAX_MASK_BOX: usize = 1 << 26;

/// Projected points beyond this many pixels from the image's origin are not occluders when the
/// image's size is unknown.
const FAR_PX: f64 = 1e5;

/// At most this many occluder cells per frame.
const MAX_OCCLUDER_CELLS: usize = 1 << 20;

/// The two-sided 2D term's static data, built on first use from the problem it belongs to.
/// `Default` (empty) is what a new problem starts with; a clone starts empty too, so that a
/// cloned problem whose observations or people are then changed never sees the old ones.
#[derive(Debug, Default)]
pub struct SilhouetteCache(OnceLock<Silhouettes>);

impl Clone for SilhouetteCache {
    fn clone(&self) -> Self {
        SilhouetteCache::default()
    }
}

impl SilhouetteCache {
    /// The data for `problem`, built on the first call.
    pub(crate) fn get(&self, problem: &Problem) -> &Silhouettes {
        self.0.get_or_init(|| Silhouettes::build(problem))
    }
}

/// Masks and occluders of every frame.
#[derive(Debug, Clone, Default)]
pub(crate) struct Silhouettes {
    /// `[object][frame]`: the object's mask, `None` where it has no pixels.
    masks: Vec<Vec<Option<MaskShape>>>,
    /// Per frame.
    occluders: Vec<OccluderGrid>,
}

impl Silhouettes {
    fn build(problem: &Problem) -> Silhouettes {
        let masks = problem
            .objects
            .iter()
            .map(|o| {
                o.frames
                    .iter()
                    .map(|f| MaskShape::new(&f.pixels, problem.image_size))
                    .collect()
            })
            .collect();
        let occluders = (0..problem.frame_count)
            .map(|t| OccluderGrid::build(problem, t))
            .collect();
        Silhouettes { masks, occluders }
    }

    /// Object `o`'s mask in frame `t`.
    pub(crate) fn mask(&self, o: usize, t: usize) -> Option<&MaskShape> {
        self.masks.get(o)?.get(t)?.as_ref()
    }

    /// Frame `t`'s occluders.
    pub(crate) fn occluders(&self, t: usize) -> Option<&OccluderGrid> {
        self.occluders.get(t)
    }
}

/// One frame's object mask: which pixels are in it, and its boundary pixels, from which a point
/// outside is measured.
#[derive(Debug, Clone, Default)]
pub(crate) struct MaskShape {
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
    pub(crate) closing_px: f64,
}

impl MaskShape {
    /// The mask of `pixels` (`[column, row]`, rounded to whole pixels) within an image of
    /// `image_size` where known; `None` when none is left, or when they spread over more than
    /// [`MAX_MASK_BOX`] pixels (not a mask: nothing to compare with).
    pub(crate) fn new(pixels: &[DVec2], image_size: Option<[u32; 2]>) -> Option<MaskShape> {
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
            let mut shape = MaskShape {
                x0: x0 - r,
                y0: y0 - r,
                width: (x1 - x0 + 1 + 2 * r) as usize,
                height: (y1 - y0 + 1 + 2 * r) as usize,
                ..MaskShape::default()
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
        let on_boundary = |shape: &MaskShape, x: i64, y: i64| {
            shape.is_set(x, y)
                && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(dx, dy)| !shape.is_set(x + dx, y + dy))
        };
        let mut boundary = Vec::new();
        if r == 0 {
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
    pub(crate) fn contains(&self, u: DVec2) -> bool {
        self.is_set(u.x.round() as i64, u.y.round() as i64)
    }

    /// The boundary pixel nearest `u` and its squared distance.
    pub(crate) fn nearest_boundary(&self, u: DVec2) -> Option<(DVec2, f64)> {
        self.buckets.nearest(u).map(|(j, d)| (self.boundary[j], d))
    }
}

/// One frame's occluders on a grid of coarse cells: the nearest depth of any person's vertex
/// (each vertex marks its cell and the 8 around it, so a body's surface has no holes between
/// vertices) and which objects' masks cover each cell.
#[derive(Debug, Clone, Default)]
pub(crate) struct OccluderGrid {
    cell: f64,
    x0: i64,
    y0: i64,
    nx: usize,
    ny: usize,
    /// Nearest person depth per cell, metres (infinite where no one is).
    depth: Vec<f32>,
    /// Per cell, bit `o` set where object `o`'s mask covers it (objects beyond 64 are not
    /// occluders).
    objects: Vec<u64>,
}

impl OccluderGrid {
    fn build(problem: &Problem, t: usize) -> OccluderGrid {
        let camera = &problem.cameras[t];
        let mut people: Vec<(DVec2, f64)> = Vec::new();
        for h in &problem.humans {
            if t < h.frame_count() {
                for v in h.frame(t) {
                    if let Some(u) = camera.project(*v) {
                        people.push((u, v.z));
                    }
                }
            }
        }
        let masks = problem
            .objects
            .iter()
            .enumerate()
            .take(64)
            .flat_map(|(o, obj)| {
                obj.frames
                    .get(t)
                    .into_iter()
                    .flat_map(move |f| f.pixels.iter().map(move |p| (o, *p)))
            });
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for u in people.iter().map(|p| p.0).chain(masks.clone().map(|m| m.1)) {
            if u.is_finite() {
                lo = lo.min(u);
                hi = hi.max(u);
            }
        }
        let (min, max) = match problem.image_size {
            Some([w, h]) => (DVec2::splat(-1.0), DVec2::new(w as f64, h as f64)),
            None => (DVec2::splat(-FAR_PX), DVec2::splat(FAR_PX)),
        };
        lo = lo.max(min);
        hi = hi.min(max);
        if !(lo.x <= hi.x && lo.y <= hi.y) {
            return OccluderGrid::default();
        }
        let extent = hi - lo + DVec2::splat(2.0 * OCCLUDER_CELL_PX);
        let mut cell = OCCLUDER_CELL_PX;
        while (extent.x / cell).ceil() * (extent.y / cell).ceil() > MAX_OCCLUDER_CELLS as f64 {
            cell *= 2.0;
        }
        let mut grid = OccluderGrid {
            cell,
            x0: ((lo.x - cell) / cell).floor() as i64,
            y0: ((lo.y - cell) / cell).floor() as i64,
            nx: (extent.x / cell).ceil() as usize + 2,
            ny: (extent.y / cell).ceil() as usize + 2,
            ..OccluderGrid::default()
        };
        grid.depth = vec![f32::INFINITY; grid.nx * grid.ny];
        grid.objects = vec![0; grid.nx * grid.ny];
        for (u, z) in people {
            let Some((cx, cy)) = grid.cell_of(u) else {
                continue;
            };
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(i) = grid.index(cx + dx, cy + dy) {
                        grid.depth[i] = grid.depth[i].min(z as f32);
                    }
                }
            }
        }
        for (o, u) in masks {
            if let Some(i) = grid.cell_of(u).and_then(|(x, y)| grid.index(x, y)) {
                grid.objects[i] |= 1 << o;
            }
        }
        grid
    }

    fn cell_of(&self, u: DVec2) -> Option<(i64, i64)> {
        u.is_finite().then(|| {
            (
                (u.x / self.cell).floor() as i64,
                (u.y / self.cell).floor() as i64,
            )
        })
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        let (dx, dy) = (x.saturating_sub(self.x0), y.saturating_sub(self.y0));
        (dx >= 0 && dy >= 0 && (dx as usize) < self.nx && (dy as usize) < self.ny)
            .then(|| dy as usize * self.nx + dx as usize)
    }

    /// Whether a point of object `object` at pixel `u` and camera depth `z` may be hidden: a
    /// person within [`OCCLUSION_MARGIN`] behind it or nearer, or another object's mask, covers
    /// its cell.
    pub(crate) fn hides(&self, object: usize, u: DVec2, z: f64) -> bool {
        let Some(i) = self.cell_of(u).and_then(|(x, y)| self.index(x, y)) else {
            return false;
        };
        let others = self.objects[i] & !(1u64.checked_shl(object as u32).unwrap_or(0));
        others != 0 || (self.depth[i] as f64) < z + OCCLUSION_MARGIN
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
        let shape = MaskShape::new(&pixels, None).expect("mask");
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
        assert!(MaskShape::new(&[], None).is_none());
        let full = MaskShape::new(&disc(30.0, 1), None).expect("mask");
        assert_eq!(full.closing_px, 0.0);
        // A random tenth of the disc's pixels.
        let mut rng = geom::Rng::new(3);
        let tenth: Vec<DVec2> = disc(30.0, 1)
            .into_iter()
            .filter(|_| rng.uniform(0.0, 1.0) < 0.1)
            .collect();
        let sparse = MaskShape::new(&tenth, None).expect("mask");
        assert!(
            (3.0..=4.0).contains(&sparse.closing_px),
            "{}",
            sparse.closing_px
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
            assert!(!sparse.contains(centre + d * (31.0 + sparse.closing_px)));
        }
    }

    #[test]
    fn people_hide_what_is_behind_them_or_level_and_other_objects_masks_hide_everything() {
        use crate::problem::{HumanTrack, IndexSettings};
        let (mut problem, _) =
            crate::terms::testing::random_problem(1, 2, 1, IndexSettings::default());
        let block: Vec<DVec2> = (40..60)
            .flat_map(|y| (200..220).map(move |x| DVec2::new(x as f64, y as f64)))
            .collect();
        problem.objects[0].frames[0].pixels.clear();
        problem.objects[1].frames[0].pixels = block;
        let camera = problem.cameras[0];
        let vertices = vec![camera.back_project(100.0, 100.0, 2.0)];
        problem.humans = vec![HumanTrack::new("p".into(), vertices, 1, vec![0]).expect("person")];
        let grid = OccluderGrid::build(&problem, 0);
        let (behind, level, nearer) = (2.5, 2.0 - 0.5 * OCCLUSION_MARGIN, 1.9);
        let at_person = DVec2::new(101.0, 99.0);
        assert!(grid.hides(0, at_person, behind));
        assert!(grid.hides(0, at_person, level));
        assert!(!grid.hides(0, at_person, nearer));
        // A vertex covers its cell and the 8 around it, and nothing beyond.
        assert!(grid.hides(0, at_person + DVec2::new(6.0, 0.0), behind));
        assert!(!grid.hides(0, at_person + DVec2::new(16.0, 0.0), behind));
        // Another object's mask hides at any depth; an object's own does not.
        assert!(grid.hides(0, DVec2::new(210.0, 50.0), nearer));
        assert!(!grid.hides(1, DVec2::new(210.0, 50.0), behind));
        assert!(!grid.hides(0, DVec2::new(150.0, 50.0), behind));
        assert!(!grid.hides(0, DVec2::splat(-1e300), behind));
        assert!(!grid.hides(0, DVec2::splat(1e300), behind));
    }

    #[test]
    fn pixels_beyond_the_image_or_spread_over_an_absurd_box_make_no_mask() {
        let far = [DVec2::new(1.0, 1.0), DVec2::new(1e9, 1e9)];
        assert!(MaskShape::new(&far, None).is_none());
        let huge = [DVec2::new(-1e300, 0.0), DVec2::new(1e300, 0.0)];
        assert!(MaskShape::new(&huge, None).is_none());
        let kept = MaskShape::new(&far, Some([64, 48])).expect("the pixel in the image");
        assert!(kept.contains(DVec2::new(1.2, 0.9)));
        assert!(MaskShape::new(&[DVec2::new(70.0, 3.0)], Some([64, 48])).is_none());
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
