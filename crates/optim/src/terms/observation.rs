//! `observation_scale` and `observation_offset`: the priors that hold the per-frame corrections
//! of the observed 3D points at zero. A monocular point map's depth is right only up to a scale
//! that drifts from frame to frame, and its alignment to the people leaves an offset that drifts
//! too. For an object a continuous contact ties to a person (or one that stands still), the
//! fitting terms take its points of each frame as `e^σ·y + o`, which the contact with the metric
//! body (or the object's other frames) pins; these terms charge `σ²` and `|o|²` for moving away
//! from the point map as observed.
//!
//! Values: the mean over objects of the mean over the frames with observed points of `σ_{o,t}²`
//! (`observation_scale`) or of `|o_{o,t}|²` in m² (`observation_offset`).

use super::{Context, Term};
use crate::state::{ObservationCorrection, PoseGradient};

/// The per-frame observation scales' prior (no value without corrections).
#[derive(Debug, Clone, Copy)]
pub struct ObservationScalePrior;

/// The per-frame observation offsets' prior (no value without corrections).
#[derive(Debug, Clone, Copy)]
pub struct ObservationOffsetPrior;

impl Term for ObservationScalePrior {
    fn name(&self) -> &'static str {
        "observation_scale"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        over_observed_frames(
            ctx,
            |c, g, w| {
                g.log_scale += scale * w * 2.0 * c.log_scale;
                c.log_scale * c.log_scale
            },
            grad,
        )
    }
}

impl Term for ObservationOffsetPrior {
    fn name(&self) -> &'static str {
        "observation_offset"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        over_observed_frames(
            ctx,
            |c, g, w| {
                g.offset += c.offset * (scale * w * 2.0);
                c.offset.length_squared()
            },
            grad,
        )
    }
}

/// The mean over objects of the mean over the frames the object-level fitting terms average over
/// (those with observed points) of `cost(correction, gradient, weight)`, which adds its own
/// gradient given the frame's weight in the mean.
fn over_observed_frames(
    ctx: &Context,
    cost: impl Fn(ObservationCorrection, &mut ObservationCorrection, f64) -> f64,
    grad: &mut PoseGradient,
) -> f64 {
    if ctx.observation.is_none() {
        return 0.0;
    }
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
            let c = ctx.observation_correction(o, t);
            total += weight * cost(c, &mut grad.observation[o][t], weight);
        }
    }
    total
}
