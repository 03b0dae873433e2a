//! Timeline state: play, pause, step, scrub, speed and loop over a fixed number of frames.
//!
//! Time is kept in seconds so that playback speed and frame rate are independent of how often
//! the window redraws; the shown frame is the one whose interval contains the current time.

/// Playback position and settings for a sequence of `frame_count` frames at `fps`.
#[derive(Debug, Clone, PartialEq)]
pub struct Playback {
    frame_count: usize,
    fps: f64,
    time: f64,
    /// Whether time advances with [`Playback::advance`].
    pub playing: bool,
    /// Playback speed factor (1 = real time; negative plays backwards).
    pub speed: f64,
    /// Whether playback wraps around at the ends instead of stopping there.
    pub looping: bool,
}

impl Playback {
    /// A paused timeline at frame 0, looping, at normal speed. `frame_count` is at least 1 and
    /// `fps` must be positive (both are checked when the bundle is loaded).
    pub fn new(frame_count: usize, fps: f64) -> Playback {
        Playback {
            frame_count: frame_count.max(1),
            fps: if fps > 0.0 { fps } else { 1.0 },
            time: 0.0,
            playing: false,
            speed: 1.0,
            looping: true,
        }
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// Frames per second of the sequence.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Duration of the whole sequence in seconds (the last frame lasts 1/fps too).
    pub fn duration(&self) -> f64 {
        self.frame_count as f64 / self.fps
    }

    /// The frame shown now.
    pub fn frame(&self) -> usize {
        ((self.time * self.fps).floor() as usize).min(self.frame_count - 1)
    }

    /// Current time in seconds.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Advances time by `dt` wall-clock seconds when playing; wraps or stops at the ends.
    pub fn advance(&mut self, dt: f64) {
        if !self.playing || !dt.is_finite() {
            return;
        }
        let d = self.duration();
        let t = self.time + dt * self.speed;
        if self.looping {
            self.time = t.rem_euclid(d);
        } else if t >= d {
            self.time = (self.frame_count - 1) as f64 / self.fps;
            self.playing = false;
        } else if t < 0.0 {
            self.time = 0.0;
            self.playing = false;
        } else {
            self.time = t;
        }
    }

    /// Jumps to the start of a frame (clamped to the sequence).
    pub fn seek(&mut self, frame: usize) {
        self.time = frame.min(self.frame_count - 1) as f64 / self.fps;
    }

    /// Steps by whole frames (negative steps back), wrapping when looping, pausing playback.
    pub fn step(&mut self, frames: i64) {
        self.playing = false;
        let n = self.frame_count as i64;
        let f = self.frame() as i64 + frames;
        let f = if self.looping {
            f.rem_euclid(n)
        } else {
            f.clamp(0, n - 1)
        };
        self.seek(f as usize);
    }

    /// Toggles play and pause; at the end of a non-looping sequence, playing restarts it.
    pub fn toggle(&mut self) {
        if !self.playing
            && !self.looping
            && self.frame() == self.frame_count - 1
            && self.speed > 0.0
        {
            self.time = 0.0;
        }
        self.playing = !self.playing;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advancing_moves_through_frames_at_the_frame_rate() {
        let mut p = Playback::new(49, 8.0);
        p.toggle();
        p.advance(0.5);
        assert_eq!(p.frame(), 4);
        p.speed = 2.0;
        p.advance(0.5);
        assert_eq!(p.frame(), 12);
    }

    #[test]
    fn looping_wraps_and_non_looping_stops_at_the_last_frame() {
        let mut p = Playback::new(10, 10.0);
        p.toggle();
        p.advance(1.25);
        assert_eq!(p.frame(), 2);
        p.looping = false;
        p.advance(5.0);
        assert_eq!(p.frame(), 9);
        assert!(!p.playing);
        p.toggle();
        assert_eq!(p.frame(), 0, "play at the end restarts");
        p.speed = -1.0;
        p.advance(0.05);
        assert_eq!(p.frame(), 0);
        assert!(!p.playing);
    }

    #[test]
    fn stepping_and_seeking_clamp_or_wrap() {
        let mut p = Playback::new(5, 8.0);
        p.step(-1);
        assert_eq!(p.frame(), 4);
        p.looping = false;
        p.step(3);
        assert_eq!(p.frame(), 4);
        p.seek(100);
        assert_eq!(p.frame(), 4);
        p.seek(2);
        assert_eq!(p.frame(), 2);
        p.advance(f64::NAN);
        assert_eq!(p.frame(), 2);
    }
}
