//! Closest point on a triangle, with barycentric coordinates and the feature (vertex, edge or
//! face interior) it lies on: the region classification of Ericson, *Real-Time Collision
//! Detection*, §5.1.5.

use glam::Vec3A;

/// Which part of a triangle a closest point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// Corner `k` (0, 1 or 2).
    Vertex(u8),
    /// Edge `k`, from corner `k` to corner `(k + 1) % 3`.
    Edge(u8),
    /// The interior.
    Face,
}

/// Ericson's region test for one precision: `$name` over vectors `$v` of scalars `$s`, with
/// `$edges` its fallback for degenerate triangles. Written once, generated for f32 (the queries)
/// and f64 (evaluation, where distances must agree with other implementations to 1e-12).
macro_rules! closest_point_fns {
    ($(#[$doc:meta])* $name:ident, $edges:ident, $v:ty, $s:ty) => {
        $(#[$doc])*
        #[inline]
        pub fn $name(p: $v, a: $v, b: $v, c: $v) -> ($v, [$s; 3], Feature) {
            let ab = b - a;
            let ac = c - a;
            let ap = p - a;
            let d1 = ab.dot(ap);
            let d2 = ac.dot(ap);
            if d1 <= 0.0 && d2 <= 0.0 {
                return (a, [1.0, 0.0, 0.0], Feature::Vertex(0));
            }
            let bp = p - b;
            let d3 = ab.dot(bp);
            let d4 = ac.dot(bp);
            if d3 >= 0.0 && d4 <= d3 {
                return (b, [0.0, 1.0, 0.0], Feature::Vertex(1));
            }
            let vc = d1 * d4 - d3 * d2;
            // (each edge branch needs a non-zero edge: zero-length edges of degenerate
            // triangles fall through to the edge fallback below instead of dividing 0 by 0)
            if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 && d1 - d3 > 0.0 {
                let v = d1 / (d1 - d3);
                return (a + ab * v, [1.0 - v, v, 0.0], Feature::Edge(0));
            }
            let cp = p - c;
            let d5 = ab.dot(cp);
            let d6 = ac.dot(cp);
            if d6 >= 0.0 && d5 <= d6 {
                return (c, [0.0, 0.0, 1.0], Feature::Vertex(2));
            }
            let vb = d5 * d2 - d1 * d6;
            if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 && d2 - d6 > 0.0 {
                let w = d2 / (d2 - d6);
                return (a + ac * w, [1.0 - w, 0.0, w], Feature::Edge(2));
            }
            let va = d3 * d6 - d5 * d4;
            if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 && (d4 - d3) + (d5 - d6) > 0.0
            {
                let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
                return (b + (c - b) * w, [0.0, 1.0 - w, w], Feature::Edge(1));
            }
            let denom = va + vb + vc;
            if denom.abs() <= <$s>::MIN_POSITIVE || !denom.is_finite() {
                // A degenerate (zero-area) triangle that slipped through: its edges.
                return $edges(p, a, b, c);
            }
            let inv = 1.0 / denom;
            let v = vb * inv;
            let w = vc * inv;
            (a + ab * v + ac * w, [1.0 - v - w, v, w], Feature::Face)
        }

        fn $edges(p: $v, a: $v, b: $v, c: $v) -> ($v, [$s; 3], Feature) {
            let corners = [a, b, c];
            let mut best = (a, [1.0, 0.0, 0.0], Feature::Vertex(0));
            let mut best_d = <$s>::INFINITY;
            for k in 0..3 {
                let (s, e) = (corners[k], corners[(k + 1) % 3]);
                let d = e - s;
                let len2 = d.length_squared();
                let t = if len2 > 0.0 {
                    ((p - s).dot(d) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = s + d * t;
                let dist = (p - q).length_squared();
                if dist < best_d {
                    best_d = dist;
                    let mut bary = [0.0; 3];
                    bary[k] = 1.0 - t;
                    bary[(k + 1) % 3] = t;
                    best = (q, bary, Feature::Edge(k as u8));
                }
            }
            best
        }
    };
}

closest_point_fns!(
    /// Closest point of triangle `(a, b, c)` to `p`: the point, its barycentric coordinates
    /// `(u, v, w)` with `point = u·a + v·b + w·c`, and the feature.
    closest_point_on_triangle,
    closest_on_edges,
    Vec3A,
    f32
);

closest_point_fns!(
    /// [`closest_point_on_triangle`] in double precision: for evaluation, where a distance of a
    /// few millimetres must come out the same to 1e-12 in any implementation, not to single
    /// precision's 1e-7 m.
    closest_point_on_triangle_f64,
    closest_on_edges_f64,
    glam::DVec3,
    f64
);

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v3() -> impl Strategy<Value = Vec3A> {
        (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0).prop_map(|(x, y, z)| Vec3A::new(x, y, z))
    }

    proptest! {
        #[test]
        fn closest_point_beats_a_dense_sampling_of_the_triangle(p in v3(), a in v3(), b in v3(), c in v3()) {
            prop_assume!((b - a).cross(c - a).length() > 1e-3);
            let (q, bary, _) = closest_point_on_triangle(p, a, b, c);
            let from_bary = a * bary[0] + b * bary[1] + c * bary[2];
            prop_assert!((from_bary - q).length() < 1e-4);
            prop_assert!(bary.iter().all(|&x| (-1e-5..=1.0 + 1e-5).contains(&x)));
            let d = (p - q).length();
            let n = 60;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                    let s = a + (b - a) * u + (c - a) * v;
                    prop_assert!(d <= (p - s).length() + 1e-4, "sample closer: {} < {}", (p - s).length(), d);
                }
            }
        }
    }

    #[test]
    fn features_are_classified() {
        let (a, b, c) = (Vec3A::ZERO, Vec3A::X, Vec3A::Y);
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(-1.0, -1.0, 0.5), a, b, c).2,
            Feature::Vertex(0)
        );
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(0.5, -1.0, 0.5), a, b, c).2,
            Feature::Edge(0)
        );
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(0.6, 0.6, 0.5), a, b, c).2,
            Feature::Edge(1)
        );
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(-1.0, 0.5, 0.5), a, b, c).2,
            Feature::Edge(2)
        );
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(0.2, 0.2, 0.5), a, b, c).2,
            Feature::Face
        );
        assert_eq!(
            closest_point_on_triangle(Vec3A::new(2.0, -0.1, 0.0), a, b, c).2,
            Feature::Vertex(1)
        );
        // Degenerate: a segment.
        let (q, _, f) = closest_point_on_triangle(Vec3A::new(0.5, 1.0, 0.0), a, b, b * 0.5);
        assert!((q - Vec3A::new(0.5, 0.0, 0.0)).length() < 1e-6);
        assert!(matches!(f, Feature::Edge(_) | Feature::Vertex(_)));
    }
}

#[cfg(test)]
mod degenerate_tests {
    use super::*;

    #[test]
    fn a_triangle_with_two_equal_corners_acts_as_its_segment() {
        // Found by the triangle-soup property test: corners a = b, query beyond c on the line.
        let (a, c) = (Vec3A::ZERO, Vec3A::new(0.0, 0.0, -0.121_393_17));
        let p = Vec3A::new(0.0, 0.0, -1.763_887_8);
        let (q, bary, _) = closest_point_on_triangle(p, a, a, c);
        assert!(q.is_finite() && bary.iter().all(|x| x.is_finite()));
        assert!((q - c).length() < 1e-6, "{q:?}");
        // and a query beside the segment's middle
        let (q, _, _) = closest_point_on_triangle(Vec3A::new(0.3, 0.0, -0.06), a, a, c);
        assert!((q - Vec3A::new(0.0, 0.0, -0.06)).length() < 1e-6, "{q:?}");
    }
}

#[cfg(test)]
mod f64_tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn double_precision_agrees_with_single_and_with_brute_force_on_the_plane() {
        let mut rng = crate::Rng::new(11);
        let mut r = |s: f64| rng.uniform(-s, s);
        for _ in 0..2000 {
            let [a, b, c, p] = [0; 4].map(|_| DVec3::new(r(1.0), r(1.0), r(1.0)));
            let (q, _, _) = closest_point_on_triangle_f64(p, a, b, c);
            let (q32, _, _) = closest_point_on_triangle(
                p.as_vec3().into(),
                a.as_vec3().into(),
                b.as_vec3().into(),
                c.as_vec3().into(),
            );
            assert!((q - glam::Vec3::from(q32).as_dvec3()).length() < 1e-5);
            // No point of the triangle (a dense barycentric grid) is closer.
            let d = (q - p).length();
            for i in 0..=20 {
                for j in 0..=(20 - i) {
                    let (u, v) = (i as f64 / 20.0, j as f64 / 20.0);
                    let x = a + (b - a) * u + (c - a) * v;
                    assert!((x - p).length() >= d - 1e-12);
                }
            }
        }
    }
}
