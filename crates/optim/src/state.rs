//! Optimisation variables and their gradients: one pose per object per frame, and the two ways a
//! pose enters a loss (a canonical point carried to the world, or a world point carried into the
//! canonical frame), with their gradients for the left tangent update `R ← exp(δ)·R`.

use crate::so3::Pose;
pub use geom::Poses;
use glam::DVec3;

/// Gradient of a loss with respect to every pose: the rotation tangent δ and the translation.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseGradient {
    /// ∂L/∂δ per object per frame.
    pub rotation: Vec<Vec<DVec3>>,
    /// ∂L/∂t per object per frame.
    pub translation: Vec<Vec<DVec3>>,
    /// ∂L/∂σ and ∂L/∂o per object per frame: the correction that frame's observed 3D points of
    /// the object are taken with ([`ObservationCorrections`]).
    pub observation: Vec<Vec<ObservationCorrection>>,
}

/// How one frame's observed 3D points of one object are taken: `e^σ·y + o`, scaled by `e^σ`
/// about the camera centre and then shifted by `o` (metres, camera frame). A monocular point map
/// is right only up to a per-frame scale, and its alignment to the people leaves a per-frame
/// offset (docs/objective.md, "Observation offset"). Zero: the points as observed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ObservationCorrection {
    /// σ, the log of the scale.
    pub log_scale: f64,
    /// o, the shift after the scale.
    pub offset: DVec3,
}

/// Per object per frame, the correction its observed 3D points are taken with (all zero: as
/// observed).
pub type ObservationCorrections = Vec<Vec<ObservationCorrection>>;

/// Zero corrections shaped like `poses`: the points as observed.
pub fn zero_corrections(poses: &Poses) -> ObservationCorrections {
    poses
        .iter()
        .map(|p| vec![ObservationCorrection::default(); p.len()])
        .collect()
}

impl PoseGradient {
    /// Zeros shaped like `poses`.
    pub fn zeros_like(poses: &Poses) -> PoseGradient {
        PoseGradient {
            rotation: poses.iter().map(|p| vec![DVec3::ZERO; p.len()]).collect(),
            translation: poses.iter().map(|p| vec![DVec3::ZERO; p.len()]).collect(),
            observation: zero_corrections(poses),
        }
    }

    /// Sets every entry to zero.
    pub fn clear(&mut self) {
        for v in self.rotation.iter_mut().chain(self.translation.iter_mut()) {
            v.fill(DVec3::ZERO);
        }
        for v in &mut self.observation {
            v.fill(ObservationCorrection::default());
        }
    }

    /// Adds `scale × other`.
    pub fn add_scaled(&mut self, other: &PoseGradient, scale: f64) {
        for (a, b) in self
            .rotation
            .iter_mut()
            .zip(&other.rotation)
            .chain(self.translation.iter_mut().zip(&other.translation))
        {
            for (x, y) in a.iter_mut().zip(b) {
                *x += *y * scale;
            }
        }
        for (a, b) in self.observation.iter_mut().zip(&other.observation) {
            for (x, y) in a.iter_mut().zip(b) {
                x.log_scale += y.log_scale * scale;
                x.offset += y.offset * scale;
            }
        }
    }

    /// Euclidean norm over all entries.
    pub fn norm(&self) -> f64 {
        self.rotation
            .iter()
            .chain(&self.translation)
            .flatten()
            .map(|v| v.length_squared())
            .chain(
                self.observation
                    .iter()
                    .flatten()
                    .map(|c| c.log_scale * c.log_scale + c.offset.length_squared()),
            )
            .sum::<f64>()
            .sqrt()
    }

    /// Adds the gradient of a loss term `f(y)` at the world point `y = R·x + t` of a canonical
    /// point `x`, given `g = ∂f/∂y` (scaled by `s`).
    #[inline]
    pub fn add_world_point(
        &mut self,
        object: usize,
        frame: usize,
        pose: &Pose,
        x: DVec3,
        g: DVec3,
        s: f64,
    ) {
        let rx = pose.rotation * x;
        self.rotation[object][frame] += rx.cross(g) * s;
        self.translation[object][frame] += g * s;
    }

    /// Adds the gradient of `f(q)` at the canonical point `q = Rᵀ·(y − t)` of a fixed world
    /// point `y`, given `g = ∂f/∂q` (scaled by `s`).
    #[inline]
    pub fn add_canonical_point(
        &mut self,
        object: usize,
        frame: usize,
        pose: &Pose,
        y: DVec3,
        g: DVec3,
        s: f64,
    ) {
        let rg = pose.rotation * g;
        self.rotation[object][frame] += rg.cross(y - pose.translation) * s;
        self.translation[object][frame] -= rg * s;
    }
}

impl PoseGradient {
    /// Adds the gradient of Σᵢ f(qᵢ) over canonical points `qᵢ = Rᵀ(yᵢ − t)` from the sums
    /// `Σ gᵢ` and `Σ gᵢ × qᵢ` (with `gᵢ = ∂f/∂qᵢ`), scaled by `s`: the same as calling
    /// [`PoseGradient::add_canonical_point`] for every point, with two matrix products in all.
    #[inline]
    pub fn add_canonical_sums(
        &mut self,
        object: usize,
        frame: usize,
        pose: &Pose,
        sum_g: DVec3,
        sum_g_cross_q: DVec3,
        s: f64,
    ) {
        self.rotation[object][frame] += pose.rotation * sum_g_cross_q * s;
        self.translation[object][frame] -= pose.rotation * sum_g * s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3::exp;

    #[test]
    fn point_helpers_match_finite_differences() {
        let pose = Pose {
            rotation: exp(DVec3::new(0.3, -0.8, 0.5)),
            translation: DVec3::new(0.2, -0.1, 1.3),
        };
        let x = DVec3::new(0.4, 0.1, -0.2);
        let y = DVec3::new(-0.3, 0.6, 0.9);
        let f = |v: DVec3| v.x * v.x + 2.0 * v.y * v.z + v.z.sin();
        let df = |v: DVec3| DVec3::new(2.0 * v.x, 2.0 * v.z, 2.0 * v.y + v.z.cos());
        let mut g = PoseGradient::zeros_like(&vec![vec![pose]]);
        g.add_world_point(0, 0, &pose, x, df(pose.apply(x)), 1.0);
        let mut h = PoseGradient::zeros_like(&vec![vec![pose]]);
        h.add_canonical_point(0, 0, &pose, y, df(pose.apply_inverse(y)), 1.0);
        let mut sums = PoseGradient::zeros_like(&vec![vec![pose]]);
        let q = pose.apply_inverse(y);
        sums.add_canonical_sums(0, 0, &pose, df(q), df(q).cross(q), 1.0);
        assert!((sums.rotation[0][0] - h.rotation[0][0]).length() < 1e-12);
        assert!((sums.translation[0][0] - h.translation[0][0]).length() < 1e-12);
        let e = 1e-6;
        for k in 0..3 {
            let mut d = DVec3::ZERO;
            d[k] = e;
            let fd_r = (f(pose.retract(d, DVec3::ZERO).apply(x))
                - f(pose.retract(-d, DVec3::ZERO).apply(x)))
                / (2.0 * e);
            let fd_t = (f(pose.retract(DVec3::ZERO, d).apply(x))
                - f(pose.retract(DVec3::ZERO, -d).apply(x)))
                / (2.0 * e);
            assert!(
                (fd_r - g.rotation[0][0][k]).abs() < 1e-7
                    && (fd_t - g.translation[0][0][k]).abs() < 1e-7
            );
            let fd_r = (f(pose.retract(d, DVec3::ZERO).apply_inverse(y))
                - f(pose.retract(-d, DVec3::ZERO).apply_inverse(y)))
                / (2.0 * e);
            let fd_t = (f(pose.retract(DVec3::ZERO, d).apply_inverse(y))
                - f(pose.retract(DVec3::ZERO, -d).apply_inverse(y)))
                / (2.0 * e);
            assert!(
                (fd_r - h.rotation[0][0][k]).abs() < 1e-7
                    && (fd_t - h.translation[0][0][k]).abs() < 1e-7
            );
        }
    }
}
