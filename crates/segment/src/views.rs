//! The reference's 8 views of an object and, per view, which sampled surface point each pixel
//! sees.
//!
//! Cameras use OpenCV axes (x right, y down, z forward) and pixel coordinates with (0, 0) at the
//! centre of the top-left pixel, like the rest of hoipage (docs/bundle.md §5).

use geom::query::ray::MeshRayCaster;
use geom::{KdTree, PinholeCamera, TriMesh};
use glam::{DMat3, DVec3, Mat4, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// One view of the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObjectView {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Intrinsics.
    #[serde(skip)]
    pub camera: PinholeCamera,
    /// Camera-from-object rotation (rows: right, down, forward).
    #[serde(skip)]
    pub rotation: DMat3,
    /// Camera centre in object coordinates.
    #[serde(skip)]
    pub eye: DVec3,
    /// Azimuth about the object's up axis, degrees.
    pub azimuth_deg: f64,
    /// Elevation above the plane perpendicular to up, degrees.
    pub elevation_deg: f64,
    /// Distance from the look-at point.
    pub distance: f64,
}

impl ObjectView {
    /// An object point in camera coordinates.
    pub fn to_camera(&self, p: DVec3) -> DVec3 {
        self.rotation * (p - self.eye)
    }

    /// Camera-from-object as a row-major 4×4.
    pub fn camera_from_object(&self) -> [[f64; 4]; 4] {
        geom::Pose {
            rotation: self.rotation,
            translation: -(self.rotation * self.eye),
        }
        .to_rows()
    }

    /// The clip-from-object matrix a wgpu rasteriser needs so that its pixels are this pinhole
    /// camera's (depth 0..1 between `near` and `far`).
    pub fn view_proj(&self, near: f64, far: f64) -> Mat4 {
        let c = &self.camera;
        let (w, h) = (self.width as f64, self.height as f64);
        // NDC x = 2(u + ½)/W − 1, NDC y = 1 − 2(v + ½)/H, with u = fx·X/Z + cx, v = fy·Y/Z + cy
        let a = far / (far - near);
        let proj = glam::DMat4::from_cols_array(&[
            2.0 * c.fx / w,
            0.0,
            0.0,
            0.0,
            0.0,
            -2.0 * c.fy / h,
            0.0,
            0.0,
            2.0 * (c.cx + 0.5) / w - 1.0,
            1.0 - 2.0 * (c.cy + 0.5) / h,
            a,
            1.0,
            0.0,
            0.0,
            -a * near,
            0.0,
        ]);
        let m = self.camera_from_object();
        let view = glam::DMat4::from_cols_array_2d(&m).transpose();
        (proj * view).as_mat4()
    }
}

/// A right-handed basis (side, up, front) for an up direction.
fn basis(up: DVec3) -> (DVec3, DVec3, DVec3) {
    let up = up.normalize();
    let helper = if up.z.abs() < 0.9 { DVec3::Z } else { DVec3::X };
    let front = (helper - up * helper.dot(up)).normalize();
    let side = up.cross(front);
    (side, up, front)
}

/// The reference's views: elevations +15° and −15°, azimuths 225°, 315°, 45°, 135° about `up`,
/// at 4 × the largest distance of a point from the points' mean, looking at that mean, with a
/// focal length of √(W² + H²) pixels.
pub fn reference_views(
    points: &[DVec3],
    up: DVec3,
    width: usize,
    height: usize,
) -> Vec<ObjectView> {
    let n = points.len().max(1) as f64;
    let centre = points.iter().copied().sum::<DVec3>() / n;
    let radius = points
        .iter()
        .map(|p| p.distance(centre))
        .fold(0.0, f64::max)
        .max(1e-6);
    let distance = 4.0 * radius;
    let f = ((width * width + height * height) as f64).sqrt();
    let camera = PinholeCamera {
        fx: f,
        fy: f,
        cx: (width as f64 - 1.0) / 2.0,
        cy: (height as f64 - 1.0) / 2.0,
    };
    let (side, upv, front) = basis(up);
    let mut views = Vec::with_capacity(8);
    for elevation in [15.0f64, -15.0] {
        for azimuth in [225.0f64, 315.0, 45.0, 135.0] {
            let (sa, ca) = azimuth.to_radians().sin_cos();
            let (se, ce) = elevation.to_radians().sin_cos();
            let dir = side * (ce * sa) + upv * se + front * (ce * ca);
            let eye = centre + dir * distance;
            let forward = (centre - eye).normalize();
            let right = forward.cross(upv).normalize();
            let down = forward.cross(right);
            views.push(ObjectView {
                width,
                height,
                camera,
                rotation: DMat3::from_cols(right, down, forward).transpose(),
                eye,
                azimuth_deg: azimuth,
                elevation_deg: elevation,
                distance,
            });
        }
    }
    views
}

/// Per pixel (row-major), the index of the sampled point seen there: the first surface hit of
/// the pixel's ray, matched to the nearest sample within `threshold`. `-1`: the ray misses the
/// object; `-2`: it hits a surface with no sample that close.
pub fn visible_points(
    caster: &MeshRayCaster,
    samples: &KdTree<3>,
    view: &ObjectView,
    threshold: f64,
) -> Vec<i32> {
    let (w, h) = (view.width, view.height);
    let rt = view.rotation.transpose();
    let t2 = threshold * threshold;
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let c = &view.camera;
            let dir = rt * DVec3::new((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0);
            let Some(hit) =
                caster.first_hit(view.eye.as_vec3(), dir.as_vec3(), 1e-6, f32::INFINITY)
            else {
                return -1;
            };
            let p = view.eye + dir * hit.t as f64;
            match samples.nearest(&p.to_array()) {
                Some((j, d2)) if d2 <= t2 => j as i32,
                _ => -2,
            }
        })
        .collect()
}

/// A mesh's triangle soup with flat normals, for rendering a view (position, normal).
pub fn flat_triangles(mesh: &TriMesh) -> Vec<(Vec3, Vec3)> {
    let mut out = Vec::with_capacity(mesh.triangles().len() * 3);
    for t in 0..mesh.triangles().len() {
        let v = mesh.triangle(t);
        let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or(Vec3::Y);
        for p in v {
            out.push((p, n));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_look_at_the_centre_from_the_reference_angles_and_their_matrix_matches_the_camera() {
        let pts = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(-1.0, 0.5, 0.0),
            DVec3::new(0.0, -0.5, 2.0),
        ];
        let views = reference_views(&pts, DVec3::Y, 720, 480);
        assert_eq!(views.len(), 8);
        let centre = pts.iter().copied().sum::<DVec3>() / 3.0;
        for v in &views {
            let c = v.to_camera(centre);
            assert!(c.x.abs() < 1e-9 && c.y.abs() < 1e-9 && c.z > 0.0, "{c}");
            let r = v.rotation;
            assert!(
                (r * r.transpose() - DMat3::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .all(|e| e.abs() < 1e-12)
            );
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            // up is up: a point above the centre is higher in the image (smaller row)
            let above = v
                .camera
                .project(v.to_camera(centre + DVec3::Y * 0.1))
                .unwrap();
            assert!(above.y < v.camera.cy);
            // the wgpu matrix puts every point where the pinhole camera does
            let m = v.view_proj(0.01, 100.0);
            for p in &pts {
                let ndc = m.project_point3(p.as_vec3());
                let uv = v.camera.project(v.to_camera(*p)).unwrap();
                let (px, py) = (
                    (ndc.x as f64 + 1.0) / 2.0 * 720.0 - 0.5,
                    (1.0 - ndc.y as f64) / 2.0 * 480.0 - 0.5,
                );
                assert!(
                    (px - uv.x).abs() < 1e-2 && (py - uv.y).abs() < 1e-2,
                    "{px},{py} vs {uv}"
                );
                assert!(ndc.z > 0.0 && ndc.z < 1.0);
            }
        }
        let el: Vec<f64> = views.iter().map(|v| v.elevation_deg).collect();
        assert_eq!(el, [15.0, 15.0, 15.0, 15.0, -15.0, -15.0, -15.0, -15.0]);
        // seen from above at +15°: the eye is above the centre
        assert!(views[0].eye.y > centre.y && views[4].eye.y < centre.y);
    }
}
