//! Temporal smoothness of point tracks: the paper's per-frame midpoint deviation, and the same
//! motion as acceleration and jerk in seconds, which do not change with the frame rate
//! (docs/metrics.md, "Temporal smoothness").

/// Smoothness of tracks `series[t][k]` (frame `t`, point `k`) at `fps` frames per second.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Smoothness {
    /// Mean of ‖x_t − ½(x_{t−1} + x_{t+1})‖ over points and t ∈ [1, T−2], metres (per frame:
    /// the paper's measure, which depends on the frame rate).
    pub midpoint_m: f64,
    /// Mean of ‖x_{t−1} − 2x_t + x_{t+1}‖·fps² over the same samples, m/s².
    pub acceleration: f64,
    /// Mean of ‖x_{t+2} − 3x_{t+1} + 3x_t − x_{t−1}‖·fps³ over points and t ∈ [1, T−3], m/s³.
    pub jerk: f64,
}

/// Sums and counts of the three measures, to pool several track sets (people, objects).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SmoothnessSums {
    midpoint: f64,
    second: f64,
    n2: usize,
    third: f64,
    n3: usize,
}

impl SmoothnessSums {
    /// Adds the tracks `series[t][k]`.
    pub(crate) fn add(&mut self, series: &[Vec<glam::DVec3>]) {
        for t in 1..series.len().saturating_sub(1) {
            for ((a, b), c) in series[t - 1].iter().zip(&series[t]).zip(&series[t + 1]) {
                self.midpoint += (*b - (*a + *c) * 0.5).length();
                self.second += (*a - 2.0 * *b + *c).length();
                self.n2 += 1;
            }
        }
        for t in 1..series.len().saturating_sub(2) {
            for (((a, b), c), d) in series[t - 1]
                .iter()
                .zip(&series[t])
                .zip(&series[t + 1])
                .zip(&series[t + 2])
            {
                self.third += (*d - 3.0 * *c + 3.0 * *b - *a).length();
                self.n3 += 1;
            }
        }
    }

    /// The means at `fps`.
    pub(crate) fn at(&self, fps: f64) -> Smoothness {
        let n2 = self.n2.max(1) as f64;
        Smoothness {
            midpoint_m: self.midpoint / n2,
            acceleration: self.second / n2 * fps * fps,
            jerk: self.third / self.n3.max(1) as f64 * fps * fps * fps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// x(t) = ½·a·t² + j·t³/6 sampled at `fps`: acceleration a + j·t, jerk j.
    fn track(fps: f64, a: f64, j: f64, frames: usize) -> Vec<Vec<DVec3>> {
        (0..frames)
            .map(|i| {
                let t = i as f64 / fps;
                vec![DVec3::new(0.5 * a * t * t + j * t * t * t / 6.0, 0.0, 0.0)]
            })
            .collect()
    }

    #[test]
    fn constant_acceleration_reads_the_same_at_every_frame_rate() {
        for fps in [10.0, 30.0, 120.0] {
            let mut s = SmoothnessSums::default();
            s.add(&track(fps, 2.0, 0.0, 40));
            let m = s.at(fps);
            assert!(
                (m.acceleration - 2.0).abs() < 1e-6,
                "{fps}: {}",
                m.acceleration
            );
            assert!(m.jerk.abs() < 1e-4, "{fps}: {}", m.jerk);
            // The paper's per-frame measure halves the second difference and depends on fps.
            assert!((m.midpoint_m - 1.0 / (fps * fps)).abs() < 1e-9);
        }
    }

    #[test]
    fn constant_jerk_is_measured_in_metres_per_second_cubed() {
        let fps = 30.0;
        let mut s = SmoothnessSums::default();
        s.add(&track(fps, 0.0, 6.0, 50));
        let m = s.at(fps);
        assert!((m.jerk - 6.0).abs() < 1e-6, "{}", m.jerk);
    }

    #[test]
    fn short_clips_have_no_samples_and_read_zero() {
        let mut s = SmoothnessSums::default();
        s.add(&track(30.0, 1.0, 0.0, 2));
        assert_eq!(s.at(30.0), Smoothness::default());
    }
}
