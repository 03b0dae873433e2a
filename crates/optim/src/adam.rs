//! Adam (Kingma & Ba), written out, with PyTorch's defaults so that runs compare with the
//! reference: β₁ = 0.9, β₂ = 0.999, ε = 1e-8, bias-corrected, no weight decay.
//!
//! Adam here only computes the step; callers apply it, which lets rotation entries be applied on
//! the manifold ([`crate::so3::Pose::retract`]) and translation entries be added.

/// Adam's constants.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamSettings {
    /// Step size (the reference uses 1e-2).
    pub learning_rate: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub epsilon: f64,
}

impl Default for AdamSettings {
    fn default() -> Self {
        AdamSettings {
            learning_rate: 1e-2,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// Adam's state for a flat vector of parameters.
#[derive(Debug, Clone)]
pub struct Adam {
    settings: AdamSettings,
    m: Vec<f64>,
    v: Vec<f64>,
    steps: u32,
}

impl Adam {
    /// Fresh state for `len` parameters.
    pub fn new(len: usize, settings: AdamSettings) -> Adam {
        Adam {
            settings,
            m: vec![0.0; len],
            v: vec![0.0; len],
            steps: 0,
        }
    }

    /// Changes the step size (for a schedule); the moments are kept.
    pub fn set_learning_rate(&mut self, learning_rate: f64) {
        self.settings.learning_rate = learning_rate;
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Takes one step: updates the moments from `grad` and writes the parameter change
    /// (to be added, or retracted) into `step`.
    pub fn step(&mut self, grad: &[f64], step: &mut [f64]) {
        assert_eq!(grad.len(), self.m.len(), "gradient length");
        assert_eq!(step.len(), self.m.len(), "step length");
        self.steps += 1;
        let s = self.settings;
        let c1 = 1.0 - s.beta1.powi(self.steps as i32);
        let c2 = 1.0 - s.beta2.powi(self.steps as i32);
        for i in 0..grad.len() {
            let g = grad[i];
            self.m[i] = s.beta1 * self.m[i] + (1.0 - s.beta1) * g;
            self.v[i] = s.beta2 * self.v[i] + (1.0 - s.beta2) * g * g;
            // PyTorch's form: lr/c1 · m / (sqrt(v)/sqrt(c2) + ε).
            step[i] = -s.learning_rate / c1 * self.m[i] / ((self.v[i] / c2).sqrt() + s.epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3::{Pose, angle_between, exp, rotation_gradient};
    use glam::DVec3;

    #[test]
    fn first_step_is_learning_rate_times_sign() {
        let mut adam = Adam::new(3, AdamSettings::default());
        let mut step = [0.0; 3];
        adam.step(&[2.0, -0.5, 0.0], &mut step);
        assert!((step[0] + 1e-2).abs() < 1e-9);
        assert!((step[1] - 1e-2).abs() < 1e-9);
        assert_eq!(step[2], 0.0);
    }

    #[test]
    fn second_step_matches_the_hand_computed_value() {
        let mut adam = Adam::new(1, AdamSettings::default());
        let mut step = [0.0];
        adam.step(&[1.0], &mut step);
        adam.step(&[3.0], &mut step);
        let m = 0.9 * 0.1 + 0.1 * 3.0;
        let v = 0.999 * 0.001 + 0.001 * 9.0;
        let want = -1e-2 / (1.0 - 0.81) * m / ((v / (1.0 - 0.999f64.powi(2))).sqrt() + 1e-8);
        assert!((step[0] - want).abs() < 1e-15);
    }

    #[test]
    fn recovers_a_rotation_and_translation_from_point_pairs() {
        // Fit exp(δ)·R·x + t to targets; Adam over the left tangent must reach the truth.
        let truth = Pose {
            rotation: exp(DVec3::new(0.4, -1.1, 0.7)),
            translation: DVec3::new(0.3, -0.2, 1.5),
        };
        let xs: Vec<DVec3> = (0..20)
            .map(|i| {
                let f = i as f64;
                DVec3::new((f * 0.37).sin(), (f * 0.71).cos(), (f * 0.13).sin() * 0.5)
            })
            .collect();
        let ys: Vec<DVec3> = xs.iter().map(|&x| truth.apply(x)).collect();
        let mut pose = Pose::IDENTITY;
        let mut adam = Adam::new(
            6,
            AdamSettings {
                learning_rate: 2e-2,
                ..Default::default()
            },
        );
        let mut step = [0.0; 6];
        for _ in 0..1500 {
            let mut g = [0.0; 6];
            for (&x, &y) in xs.iter().zip(&ys) {
                let rx = pose.rotation * x;
                let r = rx + pose.translation - y;
                let gr = rotation_gradient(rx, r);
                for k in 0..3 {
                    g[k] += gr[k] / xs.len() as f64;
                    g[3 + k] += r[k] / xs.len() as f64;
                }
            }
            adam.step(&g, &mut step);
            pose = pose.retract(DVec3::from_slice(&step[..3]), DVec3::from_slice(&step[3..]));
        }
        assert!(
            angle_between(pose.rotation, truth.rotation) < 1e-3,
            "{}",
            angle_between(pose.rotation, truth.rotation)
        );
        assert!((pose.translation - truth.translation).length() < 1e-3);
    }
}
