//! Procedural closed meshes (boxes, spheres, cylinders) with outward faces, for procedural
//! objects, tests and benchmarks. Sizes in metres.

use crate::mesh::TriMesh;
use glam::Vec3;
use std::path::Path;

/// An axis-aligned box with each face split into `n × n` quads (2n² triangles per face).
pub fn box_mesh(centre: Vec3, half_extents: Vec3, n: usize) -> TriMesh {
    let n = n.max(1);
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    // Each face: a normal axis, a sign, and two in-plane axes ordered so that u × v = outward.
    let faces = [
        (0, 1.0, 1, 2),
        (0, -1.0, 2, 1),
        (1, 1.0, 2, 0),
        (1, -1.0, 0, 2),
        (2, 1.0, 0, 1),
        (2, -1.0, 1, 0),
    ];
    for (axis, sign, ua, va) in faces {
        let base = positions.len() as u32;
        for i in 0..=n {
            for j in 0..=n {
                let mut p = Vec3::ZERO;
                p[axis] = sign;
                p[ua] = -1.0 + 2.0 * i as f32 / n as f32;
                p[va] = -1.0 + 2.0 * j as f32 / n as f32;
                positions.push(centre + p * half_extents);
            }
        }
        let idx = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
        for i in 0..n {
            for j in 0..n {
                triangles.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
                triangles.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
            }
        }
    }
    weld_exact(TriMesh::new(Path::new("box"), positions, triangles).expect("a box is a valid mesh"))
}

/// A UV sphere with `rings` latitude bands and `segments` longitude bands.
pub fn uv_sphere(centre: Vec3, radius: f32, rings: usize, segments: usize) -> TriMesh {
    let (rings, segments) = (rings.max(2), segments.max(3));
    let mut positions = vec![centre + Vec3::Y * radius];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            positions.push(
                centre
                    + radius
                        * Vec3::new(
                            theta.sin() * phi.cos(),
                            theta.cos(),
                            -theta.sin() * phi.sin(),
                        ),
            );
        }
    }
    positions.push(centre - Vec3::Y * radius);
    let bottom = positions.len() as u32 - 1;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, ring(1, s), ring(1, s + 1)]);
        triangles.push([bottom, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            triangles.push([ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)]);
            triangles.push([ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)]);
        }
    }
    TriMesh::new(Path::new("sphere"), positions, triangles).expect("a sphere is a valid mesh")
}

/// A closed cylinder between `a` and `b` with `segments` sides.
pub fn cylinder(a: Vec3, b: Vec3, radius: f32, segments: usize) -> TriMesh {
    let segments = segments.max(3);
    let axis = (b - a).normalize_or(Vec3::Y);
    let u = axis.any_orthonormal_vector();
    let v = axis.cross(u);
    let mut positions = vec![a, b];
    for end in [a, b] {
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            positions.push(end + radius * (u * phi.cos() + v * phi.sin()));
        }
    }
    let lo = |s: usize| (2 + s % segments) as u32;
    let hi = |s: usize| (2 + segments + s % segments) as u32;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, lo(s + 1), lo(s)]);
        triangles.push([1, hi(s), hi(s + 1)]);
        triangles.push([lo(s), lo(s + 1), hi(s + 1)]);
        triangles.push([lo(s), hi(s + 1), hi(s)]);
    }
    TriMesh::new(Path::new("cylinder"), positions, triangles).expect("a cylinder is a valid mesh")
}

/// Several meshes as one, each becoming a named face group.
pub fn merge(parts: &[(&str, TriMesh)]) -> TriMesh {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut face_groups = Vec::new();
    let mut names = Vec::new();
    for (g, (name, m)) in parts.iter().enumerate() {
        let base = positions.len() as u32;
        positions.extend_from_slice(m.positions());
        triangles.extend(m.triangles().iter().map(|t| t.map(|i| i + base)));
        face_groups.extend(std::iter::repeat_n(g as u32, m.triangles().len()));
        names.push(name.to_string());
    }
    let mut out =
        TriMesh::new(Path::new("merged"), positions, triangles).expect("merging valid meshes");
    out.group_names = names;
    out.face_groups = face_groups;
    out
}

/// Merges vertices with identical positions (the box faces share their border vertices).
fn weld_exact(mesh: TriMesh) -> TriMesh {
    let (welded, _, _) = crate::mesh::topology::weld(&mesh);
    TriMesh::new(Path::new("box"), welded.positions, welded.triangles)
        .expect("welding keeps a valid mesh")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::topology::check_mesh;

    #[test]
    fn shapes_are_closed_outward_and_have_the_right_volume() {
        let b = box_mesh(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.5, 0.25, 1.0), 3);
        let c = check_mesh(&b);
        assert!(c.is_closed_and_oriented(), "{c}");
        assert_eq!(c.shells, 1);
        assert!((c.volume - 1.0).abs() < 1e-5, "{}", c.volume);
        let s = uv_sphere(Vec3::ZERO, 1.0, 24, 48);
        let c = check_mesh(&s);
        assert!(c.is_closed_and_oriented(), "{c}");
        assert!(
            (c.volume - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.05,
            "{}",
            c.volume
        );
        let y = cylinder(Vec3::ZERO, Vec3::new(0.0, 0.0, 2.0), 0.5, 64);
        let c = check_mesh(&y);
        assert!(c.is_closed_and_oriented(), "{c}");
        assert!(
            (c.volume - std::f64::consts::PI * 0.25 * 2.0).abs() < 0.01,
            "{}",
            c.volume
        );
        let m = merge(&[("a", b), ("b", y)]);
        assert_eq!(check_mesh(&m).shells, 2);
        assert_eq!(m.group_names, vec!["a", "b"]);
    }
}
