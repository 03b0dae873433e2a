//! Precomputed distance fields on regular grids, sampled trilinearly with the exact gradient of
//! the interpolant.
//!
//! Layout follows the reference's `<obj>_sdf.npy`: values are stored C-order as `[i][j][k]` for
//! the node at `min + (i, j, k) · (max − min) / (dims − 1)`, i.e. x-major.
//!
//! Outside the grid box the reference clamps to the border value, which makes the value flat and
//! its gradient zero there: an object that starts far from a person feels no push. hoipage's
//! default, [`Outside::Extend`], adds the distance to the box instead, so the value keeps growing
//! and the gradient points away; [`Outside::Clamp`] reproduces the reference.

use crate::query::{KdTree, MeshSdf};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::time::Instant;

/// What a grid returns outside its box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outside {
    /// The value at the nearest box point plus the distance to the box (continuous, growing).
    #[default]
    Extend,
    /// The value at the nearest box point (the reference's `padding_mode="border"`).
    Clamp,
}

/// Why a grid cannot be built from given values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// Fewer than 2 nodes along an axis.
    #[error("grid dimensions {0:?}: need at least 2 nodes along each axis")]
    TooSmall([usize; 3]),
    /// `max` is not above `min` on every axis, or a bound is not finite.
    #[error("grid bounds min {min:?} max {max:?}: max must exceed min on every axis")]
    BadBounds {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
    /// The number of values is not the product of the dimensions.
    #[error("grid has {got} values, expected {expected} for dimensions {dims:?}")]
    WrongLength {
        /// Values given.
        got: usize,
        /// Values needed.
        expected: usize,
        /// Dimensions.
        dims: [usize; 3],
    },
    /// A value is NaN or infinite.
    #[error("grid value {index} is not finite")]
    NonFinite {
        /// Flat index.
        index: usize,
    },
}

/// A distance field on a regular grid: signed (negative inside an object) or unsigned (distance
/// to a point set).
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceGrid {
    min: DVec3,
    max: DVec3,
    dims: [usize; 3],
    inv_spacing: DVec3,
    /// `dims − 1` per axis: the largest grid coordinate.
    last: DVec3,
    /// Smallest value on the box's faces.
    min_border: f64,
    values: Vec<f32>,
    /// Behaviour outside the box.
    pub outside: Outside,
}

/// How long a grid took to build and how much memory it holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridBuildReport {
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Bytes of the value array.
    pub bytes: usize,
    /// Nodes per axis.
    pub dims: [usize; 3],
}

impl DistanceGrid {
    /// A grid from values in the reference layout.
    pub fn from_values(
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
        values: Vec<f32>,
    ) -> Result<DistanceGrid, GridError> {
        if dims.iter().any(|&d| d < 2) {
            return Err(GridError::TooSmall(dims));
        }
        if !(min.is_finite() && max.is_finite() && max.cmpgt(min).all()) {
            return Err(GridError::BadBounds {
                min: min.to_array(),
                max: max.to_array(),
            });
        }
        let expected = dims[0] * dims[1] * dims[2];
        if values.len() != expected {
            return Err(GridError::WrongLength {
                got: values.len(),
                expected,
                dims,
            });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(GridError::NonFinite { index });
        }
        let n = DVec3::new(
            dims[0] as f64 - 1.0,
            dims[1] as f64 - 1.0,
            dims[2] as f64 - 1.0,
        );
        let mut grid = DistanceGrid {
            min,
            max,
            dims,
            inv_spacing: n / (max - min),
            last: n,
            min_border: 0.0,
            values,
            outside: Outside::Extend,
        };
        grid.min_border = grid.compute_min_border();
        Ok(grid)
    }

    /// Fills a grid by evaluating `f` at every node, in parallel.
    pub fn from_fn(
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
        f: impl Fn(DVec3) -> f32 + Sync,
    ) -> Result<(DistanceGrid, GridBuildReport), GridError> {
        let start = Instant::now();
        // Validate the geometry first with a dummy array of the right length.
        let probe = DistanceGrid::from_values(min, max, dims, vec![0.0; dims.iter().product()])?;
        let [_, ny, nz] = dims;
        let mut values = vec![0.0f32; dims.iter().product()];
        values
            .par_chunks_mut(ny * nz)
            .enumerate()
            .for_each(|(i, slab)| {
                for j in 0..ny {
                    for k in 0..nz {
                        slab[j * nz + k] = f(probe.node(i, j, k));
                    }
                }
            });
        let grid = DistanceGrid::from_values(min, max, dims, values)?;
        let report = GridBuildReport {
            seconds: start.elapsed().as_secs_f64(),
            bytes: grid.values.len() * 4,
            dims,
        };
        Ok((grid, report))
    }

    /// The signed distance grid of a mesh (negative inside).
    pub fn signed_from_mesh(
        sdf: &MeshSdf,
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
    ) -> Result<(DistanceGrid, GridBuildReport), GridError> {
        DistanceGrid::from_fn(min, max, dims, |p| sdf.signed_distance(p.as_vec3()))
    }

    /// The unsigned distance grid of a point set (distance to the nearest point).
    pub fn unsigned_from_points(
        points: &[Vec3],
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
    ) -> Result<(DistanceGrid, GridBuildReport), GridError> {
        let pts: Vec<[f64; 3]> = points.iter().map(|p| p.as_dvec3().to_array()).collect();
        DistanceGrid::from_nearest(&pts, min, max, dims, f64::sqrt)
    }

    /// The grid of *squared* distances to a point set: smooth at the points, where the
    /// distance itself has a cone, so its interpolated gradient behaves near contact.
    pub fn squared_from_points(
        points: &[DVec3],
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
    ) -> Result<(DistanceGrid, GridBuildReport), GridError> {
        let pts: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
        DistanceGrid::from_nearest(&pts, min, max, dims, |d2| d2)
    }

    fn from_nearest(
        points: &[[f64; 3]],
        min: DVec3,
        max: DVec3,
        dims: [usize; 3],
        map: impl Fn(f64) -> f64 + Sync,
    ) -> Result<(DistanceGrid, GridBuildReport), GridError> {
        let tree = KdTree::new(points);
        DistanceGrid::from_fn(min, max, dims, |p| {
            tree.nearest(&p.to_array())
                .map_or(f32::MAX, |(_, d2)| map(d2) as f32)
        })
    }

    /// Lower corner.
    pub fn min(&self) -> DVec3 {
        self.min
    }

    /// Upper corner.
    pub fn max(&self) -> DVec3 {
        self.max
    }

    /// Nodes per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The values in the reference layout.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The smallest value on the box's faces (what clamping can return outside).
    pub fn min_border_value(&self) -> f64 {
        self.min_border
    }

    fn compute_min_border(&self) -> f64 {
        let [nx, ny, nz] = self.dims;
        let mut m = f64::INFINITY;
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    if i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1 {
                        m = m.min(self.at(i, j, k));
                    }
                }
            }
        }
        m
    }

    /// Bytes held by the values.
    pub fn memory_bytes(&self) -> usize {
        self.values.len() * 4
    }

    /// Position of node `(i, j, k)`.
    pub fn node(&self, i: usize, j: usize, k: usize) -> DVec3 {
        self.min + DVec3::new(i as f64, j as f64, k as f64) / self.inv_spacing
    }

    /// The stored value of node `(i, j, k)`.
    #[inline(always)]
    pub fn at(&self, i: usize, j: usize, k: usize) -> f64 {
        self.values[(i * self.dims[1] + j) * self.dims[2] + k] as f64
    }

    /// The interpolated value at `p`.
    #[inline]
    pub fn sample(&self, p: DVec3) -> f64 {
        self.sample_with_gradient(p).0
    }

    /// The interpolated value at `p` and its exact gradient (piecewise: within a cell, the
    /// gradient of the trilinear interpolant; outside the box, as [`Outside`] says).
    #[inline(always)]
    pub fn sample_with_gradient(&self, p: DVec3) -> (f64, DVec3) {
        self.sample_with_gradient_in(p, self.outside)
    }

    /// Like [`DistanceGrid::sample_with_gradient`], with the outside behaviour given.
    #[inline(always)]
    pub fn sample_with_gradient_in(&self, p: DVec3, outside: Outside) -> (f64, DVec3) {
        let raw = (p - self.min) * self.inv_spacing;
        let u = raw.clamp(DVec3::ZERO, self.last);
        let (i, fx) = cell(u.x, self.dims[0]);
        let (j, fy) = cell(u.y, self.dims[1]);
        let (k, fz) = cell(u.z, self.dims[2]);
        let sj = self.dims[2];
        let si = self.dims[1] * sj;
        let base = i * si + j * sj + k;
        // One bounds check for the whole 2×2×2 block (cell() keeps i, j, k below n − 1).
        let block = &self.values[base..base + si + sj + 2];
        let v = |o: usize| block[o] as f64;
        let (c000, c001, c010, c011) = (v(0), v(1), v(sj), v(sj + 1));
        let (c100, c101, c110, c111) = (v(si), v(si + 1), v(si + sj), v(si + sj + 1));
        // Interpolate along z, then y, then x, keeping the partial derivatives.
        let c00 = c000 + (c001 - c000) * fz;
        let c01 = c010 + (c011 - c010) * fz;
        let c10 = c100 + (c101 - c100) * fz;
        let c11 = c110 + (c111 - c110) * fz;
        let c0 = c00 + (c01 - c00) * fy;
        let c1 = c10 + (c11 - c10) * fy;
        let value = c0 + (c1 - c0) * fx;
        let dx = c1 - c0;
        let dy = (c01 - c00) + ((c11 - c10) - (c01 - c00)) * fx;
        let dz0 = (c001 - c000) + ((c011 - c010) - (c001 - c000)) * fy;
        let dz1 = (c101 - c100) + ((c111 - c110) - (c101 - c100)) * fy;
        let dz = dz0 + (dz1 - dz0) * fx;
        let grad = DVec3::new(dx, dy, dz) * self.inv_spacing;
        if u == raw {
            return (value, grad);
        }
        outside_sample(outside, p, p.clamp(self.min, self.max), value, grad)
    }
}

/// Where a ray leaves the inside of a signed field: the distance along the ray and the field's
/// gradient there ([`RayPass::Exit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayExit {
    /// Distance from the ray's start to the exit.
    pub distance: f64,
    /// The field's gradient at the exit (pointing out of the object).
    pub gradient: DVec3,
}

/// How much steeper than 1 the trilinear interpolant of a distance field may be (√3 at worst).
const SLOPE_BOUND: f64 = 1.75;

/// What a ray does in a signed field ([`DistanceGrid::exit_along`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RayPass {
    /// It leaves the inside here.
    Exit(RayExit),
    /// It is inside at the distance given and has not left.
    Inside,
    /// It never reaches the inside.
    Missed,
    /// It leaves the inside nearer than the distance a caller asked for
    /// ([`DistanceGrid::exit_beyond`]), where the exit is not refined.
    Before,
}

impl DistanceGrid {
    /// What the ray from `start` along the unit vector `dir` does in this signed field
    /// (negative inside) within `max_distance`: leaves the inside (after starting there or
    /// reaching it) at a distance, with the field's gradient there; is still inside at
    /// `max_distance`; or never reaches the inside (it misses the object, or the field has no
    /// inside, as an unsigned one). A ray that starts outside and passes its closest approach to
    /// the surface without entering counts as a miss, even where a concave object would let it
    /// enter further on. Steps by the field's value (sphere tracing), at least half the
    /// smallest grid spacing, and refines the crossing to the interpolant's own
    /// root, so that the distance is a smooth function of `start` and `dir` away from grazing
    /// exits.
    pub fn exit_along(
        &self,
        start: DVec3,
        dir: DVec3,
        max_distance: f64,
        outside: Outside,
    ) -> RayPass {
        let at_start = self.sample_with_gradient_in(start, outside);
        self.exit_beyond(start, at_start, dir, 0.0, max_distance, outside)
    }

    /// [`DistanceGrid::exit_along`] for a caller that needs only exits at least `min_distance`
    /// along the ray and has sampled the field at `start` already (`at_start`, as
    /// [`DistanceGrid::sample_with_gradient_in`] gives it). An exit nearer is reported as
    /// [`RayPass::Before`] without being refined: once inside, the march probes `min_distance`
    /// itself first, and the refinement stops when it brackets the exit nearer. The probe can
    /// pass over a gap in the object thinner than the march's step before `min_distance` (the
    /// exit found is then the one after the gap, as a march may too); exits the march finds
    /// agree with `exit_along`'s to the refinement's tolerance.
    pub fn exit_beyond(
        &self,
        start: DVec3,
        at_start: (f64, DVec3),
        dir: DVec3,
        min_distance: f64,
        max_distance: f64,
        outside: Outside,
    ) -> RayPass {
        let min_step = 0.5 / self.inv_spacing.max_element();
        let field = |s: f64| self.sample_with_gradient_in(start + dir * s, outside);
        let (mut s, mut inside, mut last_inside) = (0.0, false, 0.0);
        let (mut value, mut gradient) = at_start;
        for _ in 0..256 {
            if value < 0.0 {
                inside = true;
                last_inside = s;
            } else if inside {
                if s <= min_distance {
                    return RayPass::Before;
                }
                return self.refine_exit(start, dir, last_inside, s, min_distance, outside);
            }
            // Not yet inside, and either moving away from the nearest surface (past the ray's
            // closest approach to it) or farther from every surface than what is left of the
            // range (with the slope bound of an interpolated distance field): taken as a miss.
            let receding = s > 0.0 && gradient.dot(dir) >= 0.0;
            let beyond = value > SLOPE_BOUND * (max_distance - s);
            if s >= max_distance || (!inside && (receding || beyond)) {
                break;
            }
            // 0.9: the interpolant of a distance field can be slightly steeper than 1; a step
            // past the exit is bracketed and refined. Inside short of `min_distance`, the next
            // sample is there: outside it, the exit is nearer.
            let mut next = s + (0.9 * value.abs()).max(min_step);
            if inside && next < min_distance {
                next = min_distance;
            }
            s = next.min(max_distance);
            (value, gradient) = field(s);
        }
        match inside {
            true => RayPass::Inside,
            false => RayPass::Missed,
        }
    }

    /// The root of the field on the ray between `a` (inside) and `b` (outside): Newton's
    /// method along the ray, kept inside the bracket (bisection where a step would leave it);
    /// [`RayPass::Before`] once the bracket's outside end is nearer than `min_distance`.
    fn refine_exit(
        &self,
        start: DVec3,
        dir: DVec3,
        a: f64,
        b: f64,
        min_distance: f64,
        outside: Outside,
    ) -> RayPass {
        let (mut a, mut b) = (a, b);
        let mut s = b;
        for _ in 0..60 {
            let (value, gradient) = self.sample_with_gradient_in(start + dir * s, outside);
            if value == 0.0 {
                return RayPass::Exit(RayExit {
                    distance: s,
                    gradient,
                });
            }
            if value < 0.0 {
                a = s;
            } else {
                b = s;
                if b <= min_distance {
                    return RayPass::Before;
                }
            }
            let slope = gradient.dot(dir);
            let newton = s - value / slope;
            let next = if slope > 0.0 && newton > a && newton < b {
                newton
            } else {
                0.5 * (a + b)
            };
            if (next - s).abs() <= 1e-13 * (1.0 + s) || b - a <= 1e-13 * (1.0 + b) {
                return RayPass::Exit(RayExit {
                    distance: s,
                    gradient,
                });
            }
            s = next;
        }
        // Not converged (a kink of the interpolant at the root): the outside end.
        let (_, gradient) = self.sample_with_gradient_in(start + dir * b, outside);
        RayPass::Exit(RayExit {
            distance: b,
            gradient,
        })
    }
}

/// The part of [`DistanceGrid::sample_with_gradient`] for points outside the box.
#[cold]
fn outside_sample(mode: Outside, p: DVec3, c: DVec3, value: f64, grad: DVec3) -> (f64, DVec3) {
    // The clamped axes do not move the sampled point.
    let outside = p - c;
    let grad = DVec3::select(outside.cmpne(DVec3::ZERO), DVec3::ZERO, grad);
    match mode {
        Outside::Clamp => (value, grad),
        Outside::Extend => {
            let d = outside.length();
            (value + d, grad + outside / d)
        }
    }
}

/// Cell index and fraction of a grid coordinate `u` in [0, n − 1].
#[inline(always)]
fn cell(u: f64, n: usize) -> (usize, f64) {
    // u ≥ 0 here, so truncation is floor.
    let i = (u as usize).min(n - 2);
    (i, u - i as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn random_grid(seed: u64) -> DistanceGrid {
        let dims = [5, 6, 7];
        let mut s = seed;
        let values = (0..dims.iter().product::<usize>())
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 33) as f32 / (1u64 << 31) as f32) - 0.5
            })
            .collect();
        DistanceGrid::from_values(
            DVec3::new(-1.0, -0.5, 0.0),
            DVec3::new(1.0, 0.5, 2.0),
            dims,
            values,
        )
        .unwrap()
    }

    proptest! {
        #[test]
        fn gradient_matches_finite_differences_inside_and_outside(seed in 0u64..1000, p in prop::array::uniform3(-2.0f64..3.0), clamp in any::<bool>()) {
            let mut g = random_grid(seed);
            g.outside = if clamp { Outside::Clamp } else { Outside::Extend };
            let p = DVec3::from_array(p);
            // Stay away from cell faces and the box faces, where the gradient jumps.
            let u = (p.clamp(g.min, g.max) - g.min) * g.inv_spacing;
            let inside = p.cmpgt(g.min) & p.cmplt(g.max);
            prop_assume!((0..3).all(|a| !inside.test(a) || (u[a] - u[a].round()).abs() > 1e-3));
            prop_assume!((p - g.min).abs().min_element() > 1e-3 && (p - g.max).abs().min_element() > 1e-3);
            let (_, grad) = g.sample_with_gradient(p);
            let h = 1e-6;
            for a in 0..3 {
                let mut e = DVec3::ZERO;
                e[a] = h;
                let fd = (g.sample(p + e) - g.sample(p - e)) / (2.0 * h);
                prop_assert!((fd - grad[a]).abs() < 1e-6 * (1.0 + grad.length()), "axis {a}: fd {fd} vs {}", grad[a]);
            }
        }
    }

    #[test]
    fn nodes_return_their_values_and_outside_grows() {
        let g = random_grid(7);
        for (i, j, k) in [(0, 0, 0), (4, 5, 6), (2, 3, 1)] {
            assert!((g.sample(g.node(i, j, k)) - g.at(i, j, k)).abs() < 1e-12);
        }
        let edge = g.sample(DVec3::new(1.0, 0.0, 1.0));
        let far = g.sample(DVec3::new(3.0, 0.0, 1.0));
        assert!((far - edge - 2.0).abs() < 1e-12);
        let mut clamped = g.clone();
        clamped.outside = Outside::Clamp;
        assert_eq!(clamped.sample(DVec3::new(3.0, 0.0, 1.0)), edge);
        assert_eq!(
            clamped.sample_with_gradient(DVec3::new(3.0, 0.0, 1.0)).1.x,
            0.0
        );
    }

    #[test]
    fn linear_fields_are_reproduced_exactly() {
        let f = |p: DVec3| (0.3 * p.x - 0.7 * p.y + 0.2 * p.z + 0.1) as f32;
        let (g, report) = DistanceGrid::from_fn(DVec3::ZERO, DVec3::ONE, [4, 4, 4], f).unwrap();
        assert_eq!(report.bytes, 64 * 4);
        let (v, grad) = g.sample_with_gradient(DVec3::new(0.37, 0.61, 0.12));
        assert!((v - f(DVec3::new(0.37, 0.61, 0.12)) as f64).abs() < 1e-6);
        assert!((grad - DVec3::new(0.3, -0.7, 0.2)).length() < 1e-5);
    }

    #[test]
    fn point_set_grids_hold_distances_and_squared_distances_at_nodes() {
        let pts = [DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.8, 0.5, 0.4)];
        let (sq, _) =
            DistanceGrid::squared_from_points(&pts, DVec3::ZERO, DVec3::ONE, [5, 5, 5]).unwrap();
        let f32s: Vec<Vec3> = pts.iter().map(|p| p.as_vec3()).collect();
        let (un, _) =
            DistanceGrid::unsigned_from_points(&f32s, DVec3::ZERO, DVec3::ONE, [5, 5, 5]).unwrap();
        for (i, j, k) in [(0, 0, 0), (2, 3, 1), (4, 4, 4)] {
            let n = sq.node(i, j, k);
            let want = pts
                .iter()
                .map(|p| (*p - n).length_squared())
                .fold(f64::INFINITY, f64::min);
            assert!((sq.at(i, j, k) - want).abs() < 1e-6);
            assert!((un.at(i, j, k) - want.sqrt()).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_grids_are_rejected() {
        assert!(matches!(
            DistanceGrid::from_values(DVec3::ZERO, DVec3::ONE, [1, 2, 2], vec![0.0; 4]),
            Err(GridError::TooSmall(_))
        ));
        assert!(matches!(
            DistanceGrid::from_values(DVec3::ONE, DVec3::ZERO, [2, 2, 2], vec![0.0; 8]),
            Err(GridError::BadBounds { .. })
        ));
        assert!(matches!(
            DistanceGrid::from_values(DVec3::ZERO, DVec3::ONE, [2, 2, 2], vec![0.0; 7]),
            Err(GridError::WrongLength { .. })
        ));
        let mut v = vec![0.0; 8];
        v[3] = f32::NAN;
        assert_eq!(
            DistanceGrid::from_values(DVec3::ZERO, DVec3::ONE, [2, 2, 2], v),
            Err(GridError::NonFinite { index: 3 })
        );
    }
}
