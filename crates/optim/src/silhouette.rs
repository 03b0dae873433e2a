//! What the two-sided 2D term tests a projected model point against: each (object, frame) mask
//! as a [`PixelMask`], and each frame's occluders (the people's nearest depth and the other
//! objects' masks on a coarse grid), so that a model point the video cannot show is not asked to
//! lie inside the object's mask.
//!
//! Built from the problem on the 2D term's first evaluation and kept with it
//! ([`SilhouetteCache`]).

use crate::problem::Problem;
use geom::query::PixelMask;
use glam::DVec2;
use std::sync::OnceLock;

/// Occluders within this depth (metres) behind a model point still hide it: a hand on a handle
/// is at the handle's depth, in front of it or behind, and the grid does not know which.
pub(crate) const OCCLUSION_MARGIN: f64 = 0.05;

/// Side of an occluder cell in pixels (grown for very large images, see [`OccluderGrid`]).
const OCCLUDER_CELL_PX: f64 = 4.0;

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
    masks: Vec<Vec<Option<PixelMask>>>,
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
                    .map(|f| PixelMask::new(&f.pixels, problem.image_size))
                    .collect()
            })
            .collect();
        let occluders = (0..problem.frame_count)
            .map(|t| OccluderGrid::build(problem, t))
            .collect();
        Silhouettes { masks, occluders }
    }

    /// Object `o`'s mask in frame `t`.
    pub(crate) fn mask(&self, o: usize, t: usize) -> Option<&PixelMask> {
        self.masks.get(o)?.get(t)?.as_ref()
    }

    /// Frame `t`'s occluders.
    pub(crate) fn occluders(&self, t: usize) -> Option<&OccluderGrid> {
        self.occluders.get(t)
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
}
