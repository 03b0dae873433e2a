//! A small CPU z-buffer: which surface every pixel sees and at what depth, for the simulated
//! masks and point maps. Triangles are in the camera's OpenCV frame; the depth of a pixel is the
//! exact intersection of its ray with the triangle's plane.

use geom::PinholeCamera;
use glam::{DVec2, DVec3};

/// What a pixel sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hit {
    /// Nothing (sky).
    None,
    /// The floor.
    Floor,
    /// Person `i`.
    Person(u16),
    /// Object `o`, part label `part` (−1 unlabeled).
    Object(u16, i16),
}

/// A rendered frame: per pixel, the hit and its camera-frame depth (z).
#[derive(Debug, Clone)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major hits.
    pub hits: Vec<Hit>,
    /// Row-major depth, `f64::INFINITY` where nothing was hit.
    pub depth: Vec<f64>,
}

impl Frame {
    /// An empty frame.
    pub fn new(width: usize, height: usize) -> Frame {
        Frame {
            width,
            height,
            hits: vec![Hit::None; width * height],
            depth: vec![f64::INFINITY; width * height],
        }
    }

    /// Draws one triangle (camera frame) as `hit`.
    pub fn triangle(&mut self, cam: &PinholeCamera, tri: [DVec3; 3], hit: Hit) {
        const NEAR: f64 = 0.05;
        if tri.iter().any(|p| p.z < NEAR) {
            return;
        }
        let uv: Vec<DVec2> = tri
            .iter()
            .map(|&p| DVec2::new(cam.fx * p.x / p.z + cam.cx, cam.fy * p.y / p.z + cam.cy))
            .collect();
        let lo = uv[0].min(uv[1]).min(uv[2]);
        let hi = uv[0].max(uv[1]).max(uv[2]);
        let x0 = (lo.x.floor().max(0.0)) as usize;
        let y0 = (lo.y.floor().max(0.0)) as usize;
        let x1 = (hi.x.ceil().min(self.width as f64 - 1.0)).max(-1.0);
        let y1 = (hi.y.ceil().min(self.height as f64 - 1.0)).max(-1.0);
        if x1 < 0.0 || y1 < 0.0 {
            return;
        }
        let (x1, y1) = (x1 as usize, y1 as usize);
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let nd = n.dot(tri[0]);
        let edge =
            |a: DVec2, b: DVec2, p: DVec2| (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
        let area = edge(uv[0], uv[1], uv[2]);
        if area.abs() < 1e-12 {
            return;
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                // pixel centres at integer coordinates, as hoipage's pixel sets use
                let p = DVec2::new(x as f64, y as f64);
                let w0 = edge(uv[1], uv[2], p) / area;
                let w1 = edge(uv[2], uv[0], p) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let ray = DVec3::new((p.x - cam.cx) / cam.fx, (p.y - cam.cy) / cam.fy, 1.0);
                let denom = n.dot(ray);
                if denom.abs() < 1e-15 {
                    continue;
                }
                let z = nd / denom;
                let i = y * self.width + x;
                if z > NEAR && z < self.depth[i] {
                    self.depth[i] = z;
                    self.hits[i] = hit;
                }
            }
        }
    }

    /// Draws the floor plane `{p : p·normal = offset}` (camera frame) where it is in front.
    pub fn floor(&mut self, cam: &PinholeCamera, normal: DVec3, offset: f64) {
        for y in 0..self.height {
            for x in 0..self.width {
                let ray = DVec3::new(
                    (x as f64 - cam.cx) / cam.fx,
                    (y as f64 - cam.cy) / cam.fy,
                    1.0,
                );
                let d = normal.dot(ray);
                if d.abs() < 1e-12 {
                    continue;
                }
                let z = offset / d;
                let i = y * self.width + x;
                if z > 0.05 && z < 30.0 && z < self.depth[i] {
                    self.depth[i] = z;
                    self.hits[i] = Hit::Floor;
                }
            }
        }
    }
}

impl Frame {
    /// An RGB picture of the frame, as a video would show it: each surface in its own colour
    /// (the floor a checkerboard of 50 cm tiles measured along `floor_axes`, people a skin tone,
    /// objects a colour per part), lit by a light from the camera, with the shading of each
    /// pixel's surface normal (from the depths of its neighbours).
    pub fn shaded(&self, cam: &PinholeCamera, floor_axes: [DVec3; 2]) -> Vec<u8> {
        let (w, h) = (self.width, self.height);
        let point = |x: usize, y: usize| {
            let z = self.depth[y * w + x];
            DVec3::new(
                (x as f64 - cam.cx) / cam.fx * z,
                (y as f64 - cam.cy) / cam.fy * z,
                z,
            )
        };
        let mut rgb = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let base: [f64; 3] = match self.hits[i] {
                    Hit::None => [0.62, 0.74, 0.86],
                    Hit::Floor => {
                        let p = point(x, y);
                        let (a, b) = (p.dot(floor_axes[0]), p.dot(floor_axes[1]));
                        if ((a / 0.5).floor() + (b / 0.5).floor()) as i64 % 2 == 0 {
                            [0.55, 0.52, 0.48]
                        } else {
                            [0.42, 0.4, 0.37]
                        }
                    }
                    Hit::Person(_) => [0.85, 0.68, 0.56],
                    Hit::Object(_, part) => {
                        const PARTS: [[f64; 3]; 4] = [
                            [0.2, 0.35, 0.7],
                            [0.75, 0.3, 0.2],
                            [0.25, 0.6, 0.3],
                            [0.7, 0.6, 0.2],
                        ];
                        PARTS[(part.max(0) as usize) % PARTS.len()]
                    }
                };
                let light = if matches!(self.hits[i], Hit::None) {
                    1.0
                } else {
                    // The normal from the neighbours' depths (one-sided at edges and where a
                    // neighbour sees something else).
                    let same = |xx: usize, yy: usize| {
                        self.hits[yy * w + xx] == self.hits[i]
                            && self.depth[yy * w + xx].is_finite()
                    };
                    let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
                    let (yu, yd) = (y.saturating_sub(1), (y + 1).min(h - 1));
                    let (xl, xr) = (
                        if same(xl, y) { xl } else { x },
                        if same(xr, y) { xr } else { x },
                    );
                    let (yu, yd) = (
                        if same(x, yu) { yu } else { y },
                        if same(x, yd) { yd } else { y },
                    );
                    let n = (point(xr, y) - point(xl, y)).cross(point(x, yd) - point(x, yu));
                    if n.length_squared() > 0.0 {
                        let n = n.normalize();
                        let view = -point(x, y).normalize();
                        0.35 + 0.65 * n.dot(view).abs()
                    } else {
                        1.0
                    }
                };
                for c in 0..3 {
                    rgb[i * 3 + c] = (base[c] * light * 255.0).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        rgb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_is_exact_and_nearer_surfaces_win() {
        let cam = PinholeCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 32.0,
            cy: 32.0,
        };
        let mut f = Frame::new(64, 64);
        // a tilted square at z ≈ 2, and a smaller one in front at z = 1
        let quad = |z0: f64, z1: f64, s: f64, hit: Hit, f: &mut Frame| {
            let a = DVec3::new(-s, -s, z0);
            let b = DVec3::new(s, -s, z1);
            let c = DVec3::new(s, s, z1);
            let d = DVec3::new(-s, s, z0);
            f.triangle(&cam, [a, b, c], hit);
            f.triangle(&cam, [a, c, d], hit);
        };
        quad(1.8, 2.2, 0.5, Hit::Object(0, 1), &mut f);
        quad(1.0, 1.0, 0.05, Hit::Person(0), &mut f);
        let at = |f: &Frame, x: usize, y: usize| (f.hits[y * 64 + x], f.depth[y * 64 + x]);
        assert_eq!(at(&f, 32, 32).0, Hit::Person(0));
        assert!((at(&f, 32, 32).1 - 1.0).abs() < 1e-12);
        // brute force: at pixel (45, 32) the ray (0.13, 0, 1) meets the plane z = 2 + 0.4x
        let (h, z) = at(&f, 45, 32);
        assert_eq!(h, Hit::Object(0, 1));
        let expect = 2.0 / (1.0 - 0.4 * 0.13);
        assert!((z - expect).abs() < 1e-9, "{z} vs {expect}");
        assert_eq!(at(&f, 0, 0).0, Hit::None);
        f.floor(&cam, DVec3::Y, 0.5);
        assert_eq!(at(&f, 32, 63).0, Hit::Floor, "the floor below the horizon");
        assert_eq!(at(&f, 32, 0).0, Hit::None, "no floor above it");
    }
}
