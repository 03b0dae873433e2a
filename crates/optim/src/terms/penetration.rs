//! `intersect`: penetration of people into objects, from each object's signed distance at every
//! human vertex moved into the object's canonical frame.
//!
//! Per (person, object) pair: pen = relu(−sdf(Rᵀ(v − t))) over all vertices of all frames; the
//! pair's value is Σ pen / #(pen > 0), skipped when nothing penetrates; the term is the mean over
//! pairs that penetrate (as the reference). Vertices are tested in chunks: one SDF sample at a
//! chunk's centre proves the whole chunk outside when it exceeds the chunk radius times the
//! grid's Lipschitz bound.

use super::{Context, Term};
use crate::state::PoseGradient;
use glam::DVec3;

/// Lipschitz bound of a trilinearly interpolated 1-Lipschitz field (√3), plus 1 for the
/// outside extension: a chunk whose centre value exceeds this × radius has no vertex inside.
const LIPSCHITZ: f64 = 2.75;

/// The penetration term.
#[derive(Debug, Clone, Copy, Default)]
pub struct Penetration;

/// One penetrating (person, object) pair: the object, Σ pen, and each penetrating vertex as
/// (frame, world position, SDF gradient in the canonical frame).
struct PenetratingPair {
    object: usize,
    depth: f64,
    hits: Vec<(usize, DVec3, DVec3)>,
}

impl Term for Penetration {
    fn name(&self) -> &'static str {
        "intersect"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let problem = ctx.problem;
        let mode = ctx.settings.sdf_outside;
        let mut pairs: Vec<PenetratingPair> = Vec::new();
        for h in &problem.humans {
            for (o, obj) in problem.objects.iter().enumerate() {
                let mut pair = PenetratingPair {
                    object: o,
                    depth: 0.0,
                    hits: Vec::new(),
                };
                for t in 0..problem.frame_count {
                    let pose = &ctx.poses[o][t];
                    let verts = h.frame(t);
                    for (chunk, &(centre, radius)) in
                        h.chunks.members.iter().zip(&h.chunks.spheres[t])
                    {
                        let c = pose.apply_inverse(centre);
                        // Wholly outside the box: every vertex samples the border (clamped) or
                        // more (extended), which is never negative when the border is not.
                        let gap = (obj.sdf.min() - c)
                            .max(c - obj.sdf.max())
                            .max(DVec3::ZERO)
                            .length();
                        if gap > radius && obj.sdf.min_border_value() >= 0.0 {
                            continue;
                        }
                        if obj.sdf.sample_with_gradient_in(c, mode).0 > LIPSCHITZ * radius {
                            continue;
                        }
                        for &v in chunk {
                            let y = verts[v as usize];
                            let (s, g) =
                                obj.sdf.sample_with_gradient_in(pose.apply_inverse(y), mode);
                            if s < 0.0 {
                                pair.depth -= s;
                                pair.hits.push((t, y, g));
                            }
                        }
                    }
                }
                if !pair.hits.is_empty() {
                    pairs.push(pair);
                }
            }
        }
        let n_pairs = pairs.len() as f64;
        let mut total = 0.0;
        for pair in &pairs {
            let count = pair.hits.len() as f64;
            total += pair.depth / count / n_pairs;
            // ∂(−sdf)/∂q = −∇sdf, spread over the count (held fixed, as in the reference).
            let s = -scale / count / n_pairs;
            for &(t, y, g) in &pair.hits {
                grad.add_canonical_point(pair.object, t, &ctx.poses[pair.object][t], y, g, s);
            }
        }
        total
    }
}
