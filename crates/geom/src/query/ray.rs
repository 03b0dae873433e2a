//! Ray casting against a mesh through obvhs (its BVH and traversal are made for rays), for
//! visibility: which surface points a camera sees, and picking in the viewer.

use crate::mesh::TriMesh;
use glam::Vec3;
use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use std::time::Duration;

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHitInfo {
    /// Distance along the (unit) ray direction.
    pub t: f32,
    /// Triangle index in the mesh.
    pub triangle: u32,
}

/// A ray-casting structure over a mesh.
pub struct MeshRayCaster {
    bvh: Bvh2,
    triangles: Vec<Triangle>,
}

impl std::fmt::Debug for MeshRayCaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshRayCaster")
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

impl MeshRayCaster {
    /// Builds the BVH over the mesh's triangles.
    pub fn new(mesh: &TriMesh) -> MeshRayCaster {
        let triangles: Vec<Triangle> = mesh
            .triangles()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.positions()[i as usize].into());
                Triangle {
                    v0: a,
                    v1: b,
                    v2: c,
                }
            })
            .collect();
        let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        MeshRayCaster { bvh, triangles }
    }

    /// The nearest hit of the ray `origin + t·direction` with `t_min < t < t_max`, if any;
    /// `direction` need not be unit length (t is then in its units).
    pub fn first_hit(
        &self,
        origin: Vec3,
        direction: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<RayHitInfo> {
        let ray = Ray::new(origin.into(), direction.into(), t_min, t_max);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
            let t = self.triangles[self.bvh.primitive_indices[slot] as usize].intersect(r);
            if t > r.tmin { t } else { f32::INFINITY }
        });
        found.then(|| RayHitInfo {
            t: hit.t,
            triangle: self.bvh.primitive_indices[hit.primitive_id as usize],
        })
    }

    /// Whether `point` is visible from `eye`: nothing lies between them (a relative `tolerance`
    /// of the distance is allowed at the far end, so a surface point sees itself).
    pub fn is_visible(&self, eye: Vec3, point: Vec3, tolerance: f32) -> bool {
        let d = point - eye;
        self.first_hit(eye, d, 1e-6, 1.0 - tolerance).is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rng;
    use crate::shapes::{box_mesh, uv_sphere};

    fn brute(mesh: &TriMesh, o: Vec3, d: Vec3) -> Option<f32> {
        let ray = Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
        (0..mesh.triangles().len())
            .map(|t| {
                let [a, b, c] = mesh.triangle(t).map(Into::into);
                Triangle {
                    v0: a,
                    v1: b,
                    v2: c,
                }
                .intersect(&ray)
            })
            .filter(|t| *t > 0.0 && t.is_finite())
            .fold(None, |m: Option<f32>, t| Some(m.map_or(t, |m| m.min(t))))
    }

    #[test]
    fn first_hits_match_brute_force() {
        let mesh = crate::shapes::merge(&[
            ("b", box_mesh(Vec3::ZERO, Vec3::splat(0.3), 3)),
            ("s", uv_sphere(Vec3::new(1.0, 0.0, 0.0), 0.4, 8, 12)),
        ]);
        let caster = MeshRayCaster::new(&mesh);
        let mut r = Rng::new(5);
        for _ in 0..500 {
            let o = Vec3::new(
                r.uniform(-2.0, 2.0) as f32,
                r.uniform(-2.0, 2.0) as f32,
                3.0,
            );
            let d = (Vec3::new(
                r.uniform(-0.5, 1.5) as f32,
                r.uniform(-0.5, 0.5) as f32,
                0.0,
            ) - o)
                .normalize();
            let got = caster.first_hit(o, d, 0.0, f32::INFINITY).map(|h| h.t);
            match (got, brute(&mesh, o, d)) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-4, "{a} vs {b}"),
                (a, b) => assert_eq!(a.is_some(), b.is_some(), "{o} {d} {a:?} {b:?}"),
            }
        }
        assert!(caster.is_visible(Vec3::new(0.0, 0.0, 3.0), Vec3::new(0.0, 0.0, 0.3), 1e-4));
        assert!(!caster.is_visible(Vec3::new(0.0, 0.0, 3.0), Vec3::new(0.0, 0.0, -0.3), 1e-4));
    }
}
