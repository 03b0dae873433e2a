//! The alignment objective of one frame and its analytic gradient, and the temporal smoothness
//! term. Parameters per frame: log-scale σ, rotation vector φ (R = exp φ), translation τ.
//!
//! Gradients (g = ∂L/∂y for an aligned point y = e^σ R p + τ; J_r the right Jacobian of SO(3)):
//! ∂L/∂σ = g·(y − τ), ∂L/∂φ = e^σ J_rᵀ (p × Rᵀg), ∂L/∂τ = g. For a vertex mapped back,
//! x = e^{−σ} Rᵀ (v − τ), with g = ∂L/∂x: ∂L/∂σ = −g·x, ∂L/∂φ = −J_rᵀ (x × g),
//! ∂L/∂τ = −e^{−σ} R g. Checked against finite differences in the tests.

use crate::{AlignFrame, Similarity};
use geom::KdTree;
use glam::DVec3;
use optim::so3;

/// One frame's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameParams {
    /// Log-scale σ.
    pub log_scale: f64,
    /// Rotation vector φ (axis × angle, radians).
    pub rotation: DVec3,
    /// Translation τ, metres.
    pub translation: DVec3,
}

impl FrameParams {
    /// The identity transform (where the reference starts).
    pub const IDENTITY: FrameParams = FrameParams {
        log_scale: 0.0,
        rotation: DVec3::ZERO,
        translation: DVec3::ZERO,
    };

    /// Adds a step laid out as `[σ, φx, φy, φz, τx, τy, τz]`.
    pub fn add(&mut self, step: &[f64]) {
        self.log_scale += step[0];
        self.rotation += DVec3::new(step[1], step[2], step[3]);
        self.translation += DVec3::new(step[4], step[5], step[6]);
    }

    /// The similarity these parameters stand for.
    pub fn transform(&self) -> Similarity {
        Similarity {
            scale: self.log_scale.exp(),
            rotation: so3::exp(self.rotation),
            translation: self.translation,
        }
    }
}

/// One frame's weighted loss, its gradient and diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameTerms {
    /// Weighted loss of the frame.
    pub loss: f64,
    /// Gradient `[σ, φ, τ]`.
    pub gradient: [f64; 7],
    /// RMS 3D distance over all people's points (m), 0 without points.
    pub rms_3d: f64,
    /// RMS pixel distance over all people's mask pixels, 0 without pixels.
    pub rms_2d: f64,
}

/// The Geman–McClure function ρ²r²/(r²+ρ²) and its derivative.
pub fn geman_mcclure(r: f64, rho: f64) -> (f64, f64) {
    let (r2, p2) = (r * r, rho * rho);
    let d = r2 + p2;
    (p2 * r2 / d, 2.0 * p2 * p2 * r / (d * d))
}

/// The frame's terms: per person, `w3 · GM(mean_i NN²(M p_i, V))` + `w2 · mean_j NN²(q_j,
/// π(M⁻¹ V))`; `trees[h]` indexes person h's vertices, `weights[h]` = (w3, w2).
pub fn frame_terms(
    frame: &AlignFrame,
    trees: &[Option<KdTree<3>>],
    weights: &[(f64, f64)],
    params: &FrameParams,
    rho: f64,
) -> FrameTerms {
    let x = params.transform();
    let (s, r) = (x.scale, x.rotation);
    let jr = so3::right_jacobian(params.rotation);
    let mut g_sigma = 0.0;
    let mut g_phi = DVec3::ZERO; // before J_rᵀ
    let mut g_tau = DVec3::ZERO;
    let mut loss = 0.0;
    let (mut sq3, mut n3, mut sq2, mut n2) = (0.0, 0usize, 0.0, 0usize);
    for (h, person) in frame.people.iter().enumerate() {
        let (w3, w2) = weights[h];
        if let Some(tree) = &trees[h]
            && !person.points.is_empty()
        {
            let n = person.points.len() as f64;
            let mut mean = 0.0;
            let mut acc_sigma = 0.0;
            let mut acc_phi = DVec3::ZERO;
            let mut acc_tau = DVec3::ZERO;
            for p in &person.points {
                let rp = r * *p;
                let y = rp * s + x.translation;
                let hit = tree.closest(y).expect("tree is not empty");
                mean += hit.distance_squared;
                let g = (y - hit.position()) * 2.0;
                acc_sigma += g.dot(rp * s);
                acc_phi += p.cross(r.transpose() * g) * s;
                acc_tau += g;
            }
            mean /= n;
            sq3 += mean * n;
            n3 += person.points.len();
            let (gm, dgm) = geman_mcclure(mean, rho);
            loss += w3 * gm;
            let c = w3 * dgm / n;
            g_sigma += c * acc_sigma;
            g_phi += acc_phi * c;
            g_tau += acc_tau * c;
        }
        if !person.pixels.is_empty() && !person.vertices.is_empty() {
            let inv_s = 1.0 / s;
            let rt = r.transpose();
            let mapped: Vec<(DVec3, [f64; 2], [DVec3; 2])> = person
                .vertices
                .iter()
                .filter_map(|v| {
                    let xv = rt * (*v - x.translation) * inv_s;
                    frame
                        .camera
                        .project_with_jacobian(xv)
                        .map(|(uv, j)| (xv, uv.to_array(), j))
                })
                .collect();
            if mapped.is_empty() {
                continue;
            }
            let tree = KdTree::new(&mapped.iter().map(|m| m.1).collect::<Vec<_>>());
            let n = person.pixels.len() as f64;
            let mut acc = 0.0;
            let (mut a_sigma, mut a_phi, mut a_tau) = (0.0, DVec3::ZERO, DVec3::ZERO);
            for q in &person.pixels {
                let (k, d2) = tree.nearest(&q.to_array()).expect("tree is not empty");
                acc += d2;
                let (xv, uv, [ju, jv]) = mapped[k];
                let g2 = [2.0 * (uv[0] - q.x), 2.0 * (uv[1] - q.y)];
                let gx = ju * g2[0] + jv * g2[1];
                a_sigma -= gx.dot(xv);
                a_phi -= xv.cross(gx);
                a_tau -= r * gx * inv_s;
            }
            sq2 += acc;
            n2 += person.pixels.len();
            loss += w2 * acc / n;
            let c = w2 / n;
            g_sigma += c * a_sigma;
            g_phi += a_phi * c;
            g_tau += a_tau * c;
        }
    }
    let g_phi = jr.transpose() * g_phi;
    FrameTerms {
        loss,
        gradient: [
            g_sigma, g_phi.x, g_phi.y, g_phi.z, g_tau.x, g_tau.y, g_tau.z,
        ],
        rms_3d: if n3 > 0 {
            (sq3 / n3 as f64).sqrt()
        } else {
            0.0
        },
        rms_2d: if n2 > 0 {
            (sq2 / n2 as f64).sqrt()
        } else {
            0.0
        },
    }
}

/// Temporal smoothness `w · mean_t (Δσ² + |Δφ|² + |Δτ|²)` over consecutive frames; adds its
/// gradient into `grad` (layout 7 per frame) and returns its value.
pub fn smoothness(params: &[FrameParams], weight: f64, grad: &mut [f64]) -> f64 {
    let n = params.len().saturating_sub(1);
    if n == 0 {
        return 0.0;
    }
    let c = weight / n as f64;
    let mut loss = 0.0;
    for t in 0..n {
        let (a, b) = (&params[t], &params[t + 1]);
        let d = [
            b.log_scale - a.log_scale,
            b.rotation.x - a.rotation.x,
            b.rotation.y - a.rotation.y,
            b.rotation.z - a.rotation.z,
            b.translation.x - a.translation.x,
            b.translation.y - a.translation.y,
            b.translation.z - a.translation.z,
        ];
        for (k, dk) in d.iter().enumerate() {
            loss += c * dk * dk;
            grad[7 * t + k] -= 2.0 * c * dk;
            grad[7 * (t + 1) + k] += 2.0 * c * dk;
        }
    }
    loss
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AlignFrame, PersonFrame};
    use geom::{PinholeCamera, Rng};
    use glam::DVec2;

    fn scene(rng: &mut Rng) -> (AlignFrame, Vec<Option<KdTree<3>>>) {
        let camera = PinholeCamera {
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
        };
        let people: Vec<PersonFrame> = (0..2)
            .map(|h| {
                let centre = DVec3::new(-0.4 + 0.8 * h as f64, 0.1, 3.0);
                let vertices: Vec<DVec3> = (0..300)
                    .map(|_| {
                        centre
                            + DVec3::new(
                                rng.uniform(-0.2, 0.2),
                                rng.uniform(-0.8, 0.8),
                                rng.uniform(-0.1, 0.1),
                            )
                    })
                    .collect();
                let points = (0..120)
                    .map(|_| {
                        vertices[rng.below(vertices.len())] * 1.05 + DVec3::new(0.03, -0.02, 0.05)
                    })
                    .collect();
                let pixels = (0..150)
                    .map(|_| DVec2::new(rng.uniform(200.0, 440.0), rng.uniform(60.0, 420.0)))
                    .collect();
                PersonFrame {
                    points,
                    pixels,
                    vertices,
                }
            })
            .collect();
        let trees = people
            .iter()
            .map(|p| {
                Some(KdTree::new(
                    &p.vertices.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
                ))
            })
            .collect();
        (AlignFrame { camera, people }, trees)
    }

    #[test]
    fn frame_gradient_matches_finite_differences() {
        let mut rng = Rng::new(7);
        let (frame, trees) = scene(&mut rng);
        let weights = [(1e3, 1e-3), (5e2, 2e-3)];
        for trial in 0..5 {
            let p = FrameParams {
                log_scale: rng.uniform(-0.2, 0.2),
                rotation: DVec3::new(
                    rng.uniform(-0.3, 0.3),
                    rng.uniform(-0.3, 0.3),
                    rng.uniform(-0.3, 0.3),
                ),
                translation: DVec3::new(
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                ),
            };
            let g = frame_terms(&frame, &trees, &weights, &p, 0.2).gradient;
            for k in 0..7 {
                let h = 1e-6;
                let mut step = [0.0; 7];
                step[k] = h;
                let (mut a, mut b) = (p, p);
                a.add(&step);
                step[k] = -h;
                b.add(&step);
                let fd = (frame_terms(&frame, &trees, &weights, &a, 0.2).loss
                    - frame_terms(&frame, &trees, &weights, &b, 0.2).loss)
                    / (2.0 * h);
                // Nearest neighbours are piecewise constant; at h = 1e-6 none switches here.
                let tol = 1e-5 * (1.0 + fd.abs());
                assert!(
                    (fd - g[k]).abs() < tol,
                    "trial {trial}, parameter {k}: analytic {} vs finite differences {fd}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn geman_mcclure_derivative_and_limits() {
        for r in [0.0, 1e-4, 0.05, 0.2, 3.0] {
            let (f, d) = geman_mcclure(r, 0.2);
            let h = 1e-7;
            let fd = (geman_mcclure(r + h, 0.2).0 - geman_mcclure((r - h).max(0.0), 0.2).0)
                / (r + h - (r - h).max(0.0));
            assert!((fd - d).abs() < 1e-5, "r {r}: {d} vs {fd}");
            assert!(f <= 0.04 + 1e-12, "bounded by ρ²");
        }
    }

    #[test]
    fn smoothness_gradient_matches_finite_differences() {
        let mut rng = Rng::new(3);
        let params: Vec<FrameParams> = (0..6)
            .map(|_| FrameParams {
                log_scale: rng.uniform(-0.1, 0.1),
                rotation: DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.1,
                translation: DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.05,
            })
            .collect();
        let mut g = vec![0.0; 42];
        smoothness(&params, 3.0, &mut g);
        for i in 0..42 {
            let h = 1e-6;
            let bump = |d: f64| {
                let mut p = params.clone();
                let mut s = [0.0; 7];
                s[i % 7] = d;
                p[i / 7].add(&s);
                smoothness(&p, 3.0, &mut vec![0.0; 42])
            };
            let fd = (bump(h) - bump(-h)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6, "entry {i}: {} vs {fd}", g[i]);
        }
    }
}
