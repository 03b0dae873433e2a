//! An orbit camera in the display frame (y up, OpenGL-style: the video camera sits at the origin
//! looking down −z), and the fixed views of headless rendering.

use glam::{Mat4, Vec3};

/// The eight corners of the box `lo..hi`.
pub fn box_corners(lo: Vec3, hi: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// Orbit, pan and zoom around a target point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at.
    pub target: Vec3,
    /// Distance from the target, metres.
    pub distance: f32,
    /// Turn about +y, radians (0: looking down −z, like the video camera).
    pub yaw: f32,
    /// Elevation, radians (positive: from above).
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera that frames the box `lo..hi` from the direction of the video camera, as close
    /// as a 4:3 picture allows ([`OrbitCamera::fit_distance`]).
    pub fn framing(lo: Vec3, hi: Vec3) -> OrbitCamera {
        let mut c = OrbitCamera {
            target: (lo + hi) * 0.5,
            distance: 1.0,
            yaw: 0.0,
            pitch: 12f32.to_radians(),
            fov_y: 45f32.to_radians(),
        };
        c.fit_distance(lo, hi, 4.0 / 3.0);
        c
    }

    /// Moves along the view direction to the nearest distance at which every corner of the box
    /// `lo..hi` is in front and inside the middle 90 % of a picture of `aspect` (width / height):
    /// the box fills the picture in its tighter direction instead of a sphere around it.
    pub fn fit_distance(&mut self, lo: Vec3, hi: Vec3, aspect: f32) {
        let corners = box_corners(lo, hi);
        let fits = |d: f32| {
            let c = OrbitCamera {
                distance: d,
                ..*self
            };
            let vp = c.view_proj(aspect);
            let forward = (c.target - c.eye()).normalize();
            corners.iter().all(|&p| {
                let q = vp.project_point3(p);
                (p - c.eye()).dot(forward) > 0.1 && q.x.abs() <= 0.9 && q.y.abs() <= 0.9
            })
        };
        let (mut near, mut far) = (0.3f32, 0.6f32);
        while !fits(far) && far < 500.0 {
            far *= 2.0;
        }
        // The smallest distance that fits, to a centimetre.
        while far - near > 0.01 {
            let mid = 0.5 * (near + far);
            if fits(mid) {
                far = mid;
            } else {
                near = mid;
            }
        }
        self.distance = far.min(500.0);
    }

    /// The eye position.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vec3::new(sy * cp, sp, cy * cp) * self.distance
    }

    /// View-projection matrix for an aspect ratio (width / height); depth in 0..1 as wgpu wants.
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Y);
        let proj =
            glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), 0.05, 200.0);
        proj * view
    }

    /// Turns by mouse motion (radians).
    pub fn orbit(&mut self, dyaw: f32, dpitch: f32) {
        self.yaw += dyaw;
        self.pitch = (self.pitch + dpitch).clamp(-1.5, 1.5);
    }

    /// Moves the target in the view plane by a fraction of the distance.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let forward = (self.target - self.eye()).normalize_or_zero();
        let right = forward.cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(forward);
        self.target += (right * -dx + up * dy) * self.distance;
    }

    /// Zooms by a factor (< 1 closer).
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).clamp(0.1, 500.0);
    }

    /// Fixed view `k` of `n` for headless rendering: view 0 from the video camera's side, the
    /// others turned evenly about the target, all from slightly above.
    pub fn fixed_view(base: &OrbitCamera, k: usize, n: usize) -> OrbitCamera {
        let mut c = *base;
        c.yaw = base.yaw + std::f32::consts::TAU * k as f32 / n.max(1) as f32;
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_fits_the_box_tightly() {
        // A walk 4 m deep, 0.6 m wide and 1.7 m tall, and a wide flat box.
        for (lo, hi, aspect) in [
            (
                Vec3::new(-0.3, -0.9, -6.0),
                Vec3::new(0.3, 0.8, -2.0),
                4.0 / 3.0,
            ),
            (
                Vec3::new(-3.0, -1.0, -5.0),
                Vec3::new(3.0, -0.8, -4.0),
                16.0 / 9.0,
            ),
        ] {
            let mut c = OrbitCamera::framing(lo, hi);
            c.fit_distance(lo, hi, aspect);
            let vp = c.view_proj(aspect);
            let mut extent = Vec3::ZERO;
            for p in box_corners(lo, hi) {
                let q = vp.project_point3(p);
                assert!(q.x.abs() <= 0.9 + 1e-4 && q.y.abs() <= 0.9 + 1e-4, "{q}");
                extent = extent.max(q.abs());
            }
            // Tight: some corner reaches the margin (within the centimetre search step).
            assert!(extent.x.max(extent.y) > 0.85, "{extent}");
        }
    }

    #[test]
    fn the_target_projects_to_the_image_centre_and_orbiting_keeps_the_distance() {
        let mut c = OrbitCamera::framing(Vec3::new(-1.0, 0.0, -5.0), Vec3::new(1.0, 2.0, -3.0));
        let p = c.view_proj(1.5).project_point3(c.target);
        assert!(p.x.abs() < 1e-5 && p.y.abs() < 1e-5 && p.z > 0.0 && p.z < 1.0);
        let d = (c.eye() - c.target).length();
        c.orbit(1.0, 0.3);
        assert!(((c.eye() - c.target).length() - d).abs() < 1e-4);
        // yaw 0 looks down −z like the video camera
        let c0 = OrbitCamera { pitch: 0.0, ..c };
        let c0 = OrbitCamera { yaw: 0.0, ..c0 };
        assert!((c0.target - c0.eye()).normalize().dot(-Vec3::Z) > 0.999);
    }
}
