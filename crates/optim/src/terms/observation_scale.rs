//! `observation_scale`: the prior that holds the per-frame scales of the observed 3D points at
//! one. A monocular point map's depth is right only up to a scale that drifts from frame to
//! frame. For an object a continuous contact ties to a person, the fitting terms take its points
//! of each frame at a scale `e^σ` about the camera centre, which the contact with the metric
//! body pins; this term charges `σ²` for moving away from the observed scale.
//!
//! Value: the mean over objects of the mean over the frames with observed points of `σ_{o,t}²`.

use super::{Context, Term};
use crate::state::PoseGradient;

/// The per-frame observation scales' prior (no value without scales).
#[derive(Debug, Clone, Copy)]
pub struct ObservationScalePrior;

impl Term for ObservationScalePrior {
    fn name(&self) -> &'static str {
        "observation_scale"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        if ctx.observation_scales.is_none() {
            return 0.0;
        }
        // The frames the object-level fitting terms average over: those with observed points.
        let observed: Vec<Vec<usize>> = (0..ctx.problem.objects.len())
            .map(|o| {
                super::fit3d::fit_groups(ctx.problem, o, super::Level::Object, false)
                    .into_iter()
                    .map(|(t, _)| t)
                    .collect()
            })
            .collect();
        let objects = observed.iter().filter(|f| !f.is_empty()).count();
        if objects == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for (o, frames) in observed.iter().enumerate() {
            let weight = 1.0 / (objects * frames.len().max(1)) as f64;
            for &t in frames {
                let sigma = ctx.observation_log_scale(o, t);
                total += weight * sigma * sigma;
                grad.observation_scale[o][t] += scale * weight * 2.0 * sigma;
            }
        }
        total
    }
}
