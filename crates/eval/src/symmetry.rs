//! Object symmetries and the pose errors that do not punish them (BOP's conventions): a
//! symmetric object turned onto itself is not wrong, so the rotation error is taken modulo its
//! symmetry group, ADD-S compares the posed surfaces by closest points, and MSSD takes the
//! worst point distance under the best symmetry. Definitions: `docs/metrics.md`.

use geom::KdTree;
use geom::principal::PrincipalAxes;
use glam::{DMat3, DVec3};
use optim::Pose;
use serde::{Deserialize, Serialize};

/// One generator of a symmetry group, as a bundle declares it (`"symmetry"` of an object,
/// canonical axes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum SymmetryGenerator {
    /// Any turn about `revolution` (a body of revolution: a bottle, a wheel).
    Revolution {
        /// The axis.
        revolution: [f64; 3],
    },
    /// Turns by multiples of 360°/`fold` about `axis` (a box: 2 about each face normal).
    Discrete {
        /// The axis.
        axis: [f64; 3],
        /// The order: 2 for a half turn, 4 for a quarter turn.
        fold: u32,
    },
}

/// Steps a turn of revolution is sampled in: every 2°.
const REVOLUTION_STEPS: usize = 180;
/// The sampling step of a revolution, degrees.
pub const REVOLUTION_STEP_DEG: f64 = 360.0 / REVOLUTION_STEPS as f64;
/// At most this many group elements are formed (revolution × a flip: 360).
const MAX_ELEMENTS: usize = 1440;

/// The group the rotations `gens` generate (products until no new element, at most
/// MAX_ELEMENTS), identity first.
fn closure(gens: &[DMat3]) -> Vec<DMat3> {
    let mut elements = vec![DMat3::IDENTITY];
    let close = |a: &DMat3, b: &DMat3| (*a - *b).abs_diff_eq(DMat3::ZERO, 1e-6);
    let mut i = 0;
    while i < elements.len() && elements.len() < MAX_ELEMENTS {
        for g in gens {
            let e = *g * elements[i];
            if !elements.iter().any(|x| close(x, &e)) {
                elements.push(e);
                if elements.len() >= MAX_ELEMENTS {
                    break;
                }
            }
        }
        i += 1;
    }
    elements
}

/// The finite set of rotations `S` with `X·S = X` for an object's canonical points (continuous
/// symmetries sampled every 2°), identity first.
#[derive(Debug, Clone, PartialEq)]
pub struct SymmetryGroup {
    /// The elements, identity first.
    pub elements: Vec<DMat3>,
    /// The generators it was built from.
    pub generators: Vec<SymmetryGenerator>,
}

impl SymmetryGroup {
    /// The trivial group: an object without symmetry.
    pub fn trivial() -> SymmetryGroup {
        SymmetryGroup {
            elements: vec![DMat3::IDENTITY],
            generators: Vec::new(),
        }
    }

    /// The group the generators span (closed under products, revolutions sampled every 2°).
    /// An axis of zero length is an error.
    pub fn from_generators(generators: &[SymmetryGenerator]) -> Result<SymmetryGroup, String> {
        let mut gens: Vec<DMat3> = Vec::new();
        for g in generators {
            let (axis, n) = match g {
                SymmetryGenerator::Revolution { revolution } => {
                    (DVec3::from_array(*revolution), REVOLUTION_STEPS as u32)
                }
                SymmetryGenerator::Discrete { axis, fold } => (DVec3::from_array(*axis), *fold),
            };
            if !axis.is_finite() || axis.length() <= 1e-9 {
                return Err(format!(
                    "symmetry axis {axis:?}: expected a non-zero direction"
                ));
            }
            if !(1..=360).contains(&n) {
                return Err(format!("symmetry fold {n}: expected 1 to 360"));
            }
            let a = axis.normalize();
            gens.push(DMat3::from_axis_angle(a, std::f64::consts::TAU / n as f64));
        }
        // A generator the group already holds, to within half a revolution step, adds nothing
        // but rounding: a body of revolution detected with its own flips about several axes
        // across it (each one a revolution step off the group's) would otherwise multiply into
        // near-copies until MAX_ELEMENTS, before the revolution itself is complete.
        let mut elements = vec![DMat3::IDENTITY];
        // (A turn as fine as that tolerance, a declared 360-fold, is always kept.)
        let tolerance = 0.5 * REVOLUTION_STEP_DEG + 1e-9;
        let mut used: Vec<DMat3> = Vec::new();
        for g in gens {
            let fine = crate::rotation_angle_deg(DMat3::IDENTITY, g) <= tolerance;
            let held = elements
                .iter()
                .any(|x| crate::rotation_angle_deg(*x, g) <= tolerance);
            if fine || !held {
                used.push(g);
                elements = closure(&used);
            }
        }
        Ok(SymmetryGroup {
            elements,
            generators: generators.to_vec(),
        })
    }

    /// The symmetries `points` show: about each of the frame's axes and each principal axis
    /// that is not one of them, a revolution or else the
    /// highest of 6-, 4-, 3- and 2-fold turns that maps the points onto themselves (mean
    /// closest-point distance within `tolerance` metres of the points' own spacing, the mean
    /// distance from a point to its nearest neighbour, and every one within three times that).
    pub fn detect(points: &[DVec3], tolerance: f64) -> SymmetryGroup {
        let Some(pa) = PrincipalAxes::of(points) else {
            return SymmetryGroup::trivial();
        };
        let sample: Vec<DVec3> = thin(points, 600);
        let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
        let spacing = sample
            .iter()
            .map(|p| {
                tree.k_nearest(&p.to_array(), 2)
                    .get(1)
                    .map_or(0.0, |h| h.1.sqrt())
            })
            .sum::<f64>()
            / sample.len().max(1) as f64;
        // Mapped onto itself: the mean closest-point distance within the tolerance of the
        // spacing, and every point within three times that, so that a small feature that
        // breaks the symmetry (an umbrella's J grip under its canopy) is not averaged away.
        let maps_onto_itself = |r: DMat3| {
            let d: Vec<f64> = sample
                .iter()
                .map(|p| {
                    let q = pa.centre + r * (*p - pa.centre);
                    tree.closest(q)
                        .map_or(f64::INFINITY, |h| h.distance_squared.sqrt())
                })
                .collect();
            if d.is_empty() {
                return false;
            }
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let worst = d.iter().copied().fold(0.0, f64::max);
            mean <= tolerance + spacing && worst <= 3.0 * (tolerance + spacing)
        };
        // Meshes are mostly authored along their frame's axes, and principal axes estimated
        // from sampled points are a degree or so off them (too much for a half turn about an
        // off-centre axis), so the frame's axes are tried first and a principal axis only
        // where it is not one of them.
        let mut axes: Vec<DVec3> = vec![DVec3::X, DVec3::Y, DVec3::Z];
        for axis in pa.axes {
            if axes
                .iter()
                .all(|a| a.dot(axis).abs() < AXIS_SNAP_DEG.to_radians().cos())
            {
                axes.push(axis);
            }
        }
        let mut generators = Vec::new();
        for axis in axes {
            let turn = |n: u32| DMat3::from_axis_angle(axis, std::f64::consts::TAU / n as f64);
            let revolution = [7u32, 5, 36].into_iter().all(|n| maps_onto_itself(turn(n)));
            if revolution {
                generators.push(SymmetryGenerator::Revolution {
                    revolution: axis.to_array(),
                });
                continue;
            }
            if let Some(fold) = [6u32, 4, 3, 2]
                .into_iter()
                .find(|&n| maps_onto_itself(turn(n)))
            {
                generators.push(SymmetryGenerator::Discrete {
                    axis: axis.to_array(),
                    fold,
                });
            }
        }
        // Symmetries about the object's centre; the group acts about the canonical origin, so
        // an off-centre object keeps only what holds there too.
        let group = SymmetryGroup::from_generators(&generators)
            .unwrap_or_else(|_| SymmetryGroup::trivial());
        if pa.centre.length() > tolerance {
            let kept: Vec<SymmetryGenerator> = generators
                .into_iter()
                .filter(|g| {
                    let one = SymmetryGroup::from_generators(std::slice::from_ref(g))
                        .unwrap_or_else(|_| SymmetryGroup::trivial());
                    one.elements.get(1).is_some_and(|&r| {
                        (r * pa.centre - pa.centre).length() <= tolerance + spacing
                    })
                })
                .collect();
            return SymmetryGroup::from_generators(&kept)
                .unwrap_or_else(|_| SymmetryGroup::trivial());
        }
        group
    }

    /// The geodesic angle from `estimate` to the nearest rotation `truth·S`, degrees.
    pub fn rotation_error_deg(&self, truth: DMat3, estimate: DMat3) -> f64 {
        self.elements
            .iter()
            .map(|s| crate::rotation_angle_deg(truth * *s, estimate))
            .fold(f64::INFINITY, f64::min)
    }

    /// MSSD (BOP): the largest distance between a model point posed by `estimate` and the same
    /// point posed by `truth·S`, minimised over the symmetries S; metres.
    pub fn mssd(&self, points: &[DVec3], truth: &Pose, estimate: &Pose) -> f64 {
        self.elements
            .iter()
            .map(|s| {
                points
                    .iter()
                    .map(|x| {
                        (estimate.apply(*x) - (truth.rotation * (*s * *x) + truth.translation))
                            .length()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

impl SymmetryGroup {
    /// MSPD (BOP): the smallest over the symmetries of the largest image distance between a
    /// point projected under `estimate` and under `truth` composed with the symmetry, pixels.
    /// Points behind the camera in either pose are left out; `NaN` when none is in front.
    pub fn mspd(
        &self,
        points: &[DVec3],
        camera: &geom::PinholeCamera,
        truth: &Pose,
        estimate: &Pose,
    ) -> f64 {
        let projected: Vec<Option<glam::DVec2>> = points
            .iter()
            .map(|x| camera.project(estimate.apply(*x)))
            .collect();
        let mut best = f64::NAN;
        for s in &self.elements {
            let mut worst = f64::NAN;
            for (x, e) in points.iter().zip(&projected) {
                let (Some(e), Some(t)) = (
                    e,
                    camera.project(truth.rotation * (*s * *x) + truth.translation),
                ) else {
                    continue;
                };
                worst = worst.max((*e - t).length());
            }
            best = best.min(worst);
        }
        best
    }
}

/// ADD (no symmetry): the mean over model points of the distance between the point posed by
/// `estimate` and the same point posed by `truth`; metres.
pub fn add(points: &[DVec3], truth: &Pose, estimate: &Pose) -> f64 {
    if points.is_empty() {
        return f64::NAN;
    }
    points
        .iter()
        .map(|x| (estimate.apply(*x) - truth.apply(*x)).length())
        .sum::<f64>()
        / points.len() as f64
}

/// The largest distance between two of `points` (the object's diameter, BOP's normaliser).
pub fn diameter(points: &[DVec3]) -> f64 {
    let mut d2 = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            d2 = d2.max(a.distance_squared(*b));
        }
    }
    d2.sqrt()
}

/// ADD-S: the mean over model points of the distance from the point posed by `estimate` to the
/// nearest point of the model posed by `truth`; metres. `tree` holds the canonical points.
pub fn add_s(points: &[DVec3], tree: &KdTree<3>, truth: &Pose, estimate: &Pose) -> f64 {
    if points.is_empty() {
        return f64::NAN;
    }
    points
        .iter()
        .map(|x| {
            let q = truth.apply_inverse(estimate.apply(*x));
            tree.closest(q)
                .map_or(f64::NAN, |h| h.distance_squared.sqrt())
        })
        .sum::<f64>()
        / points.len() as f64
}

/// Every `len / n`-th point.
/// A principal axis within this angle of one of the frame's axes is taken to be that axis.
const AXIS_SNAP_DEG: f64 = 5.0;

pub(crate) fn thin(v: &[DVec3], n: usize) -> Vec<DVec3> {
    if v.len() <= n {
        return v.to_vec();
    }
    (0..n).map(|i| v[i * v.len() / n]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use geom::shapes::box_mesh;
    use glam::Vec3;

    fn surface(mesh: &geom::TriMesh, n: usize) -> Vec<DVec3> {
        geom::sample_surface_even(mesh, n, 1)
            .iter()
            .map(|p| p.position.as_dvec3())
            .collect()
    }

    #[test]
    fn a_box_has_three_half_turns_and_a_cylinder_a_revolution() {
        let b = surface(&box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.2, 0.1), 8), 4000);
        let g = SymmetryGroup::detect(&b, 0.004);
        assert_eq!(g.elements.len(), 4, "{:?}", g.generators);
        let c = surface(
            &geom::shapes::cylinder(
                Vec3::new(0.0, -0.2, 0.0),
                Vec3::new(0.0, 0.2, 0.0),
                0.05,
                48,
            ),
            4000,
        );
        let g = SymmetryGroup::detect(&c, 0.004);
        assert!(
            g.generators
                .iter()
                .any(|x| matches!(x, SymmetryGenerator::Revolution { .. })),
            "{:?}",
            g.generators
        );
        // A box with a knob on one face keeps only the half turn about that face's normal.
        let mut knob = b.clone();
        knob.extend(surface(
            &box_mesh(Vec3::new(0.0, 0.0, 0.13), Vec3::splat(0.03), 4),
            600,
        ));
        let g = SymmetryGroup::detect(&knob, 0.004);
        assert!(g.elements.len() <= 2, "{:?}", g.generators);
        // An umbrella: shaft and canopy turn onto themselves about up, but a small hook at the
        // grip (a few per cent of the points) does not, and neither does the whole.
        let mut umbrella = surface(
            &geom::shapes::cylinder(Vec3::ZERO, Vec3::new(0.0, 1.1, 0.0), 0.012, 12),
            1500,
        );
        umbrella.extend(surface(
            &geom::shapes::cylinder(Vec3::new(0.0, 1.1, 0.0), Vec3::new(0.0, 1.16, 0.0), 0.5, 32),
            4000,
        ));
        umbrella.extend(surface(
            &box_mesh(
                Vec3::new(0.05, -0.02, 0.0),
                Vec3::new(0.05, 0.012, 0.012),
                2,
            ),
            150,
        ));
        let g = SymmetryGroup::detect(&umbrella, 0.002);
        assert_eq!(g.elements.len(), 1, "{:?}", g.generators);
        // A box standing on its frame's origin, with a handle on either side: only the half
        // turn about up maps it onto itself about the origin.
        let mut standing = surface(
            &box_mesh(Vec3::new(0.0, 0.17, 0.0), Vec3::new(0.22, 0.17, 0.12), 8),
            5000,
        );
        for x in [-0.23f32, 0.23] {
            standing.extend(surface(
                &box_mesh(Vec3::new(x, 0.25, 0.0), Vec3::new(0.01, 0.01, 0.06), 4),
                300,
            ));
        }
        let g = SymmetryGroup::detect(&standing, 0.002);
        assert_eq!(g.elements.len(), 2, "{:?}", g.generators);
        assert!(
            g.elements[1].mul_vec3(DVec3::Y).abs_diff_eq(DVec3::Y, 1e-9),
            "{:?}",
            g.elements
        );
    }

    #[test]
    fn a_body_of_revolution_with_redundant_flips_forgives_every_turn_about_its_axis() {
        // What `detect` reported for the synthetic dumbbell: its revolution about the bar and
        // half turns about four axes across it, two of them a little off the frame's.
        let g = SymmetryGroup::from_generators(&[
            SymmetryGenerator::Revolution {
                revolution: [1.0, 0.0, 0.0],
            },
            SymmetryGenerator::Discrete {
                axis: [0.0, 1.0, 0.0],
                fold: 2,
            },
            SymmetryGenerator::Discrete {
                axis: [0.0, 0.0, 1.0],
                fold: 2,
            },
            SymmetryGenerator::Discrete {
                axis: [
                    -0.0002989844705328354,
                    -0.6417153698672752,
                    0.7669428236083787,
                ],
                fold: 2,
            },
            SymmetryGenerator::Discrete {
                axis: [
                    -0.00033662710704907554,
                    0.7669428790196692,
                    0.6417152850004526,
                ],
                fold: 2,
            },
        ])
        .expect("valid");
        // the revolution and the flips across it: 2 × 180 rotations
        assert_eq!(
            g.elements.len(),
            2 * REVOLUTION_STEPS,
            "{}",
            g.elements.len()
        );
        let truth = DMat3::from_rotation_y(0.7) * DMat3::from_rotation_z(0.2);
        for deg in [1.0f64, 21.6, 45.9, 90.0, 133.0, 179.0] {
            let about_bar = truth * DMat3::from_rotation_x(deg.to_radians());
            let e = g.rotation_error_deg(truth, about_bar);
            assert!(
                e <= 0.5 * REVOLUTION_STEP_DEG + 1e-9,
                "{deg}° about the bar: {e}°"
            );
            // the bar flipped end for end as well
            let flipped = about_bar * DMat3::from_rotation_z(std::f64::consts::PI);
            assert!(g.rotation_error_deg(truth, flipped) <= 0.5 * REVOLUTION_STEP_DEG + 1e-9);
        }
        // a tilt of the bar itself is not forgiven
        let tilted = truth * DMat3::from_rotation_y(10f64.to_radians());
        assert!((g.rotation_error_deg(truth, tilted) - 10.0).abs() < 1e-6);
        // a declared turn finer than the revolution's step is still a generator
        let fine = SymmetryGroup::from_generators(&[SymmetryGenerator::Discrete {
            axis: [0.0, 1.0, 0.0],
            fold: 360,
        }])
        .expect("valid");
        assert_eq!(fine.elements.len(), 360);
    }

    #[test]
    fn errors_modulo_symmetry_forgive_the_symmetry_and_nothing_else() {
        let pts = surface(&box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.2, 0.1), 8), 3000);
        let tree = KdTree::new(&pts.iter().map(|p| p.to_array()).collect::<Vec<_>>());
        let g = SymmetryGroup::from_generators(&[
            SymmetryGenerator::Discrete {
                axis: [1.0, 0.0, 0.0],
                fold: 2,
            },
            SymmetryGenerator::Discrete {
                axis: [0.0, 1.0, 0.0],
                fold: 2,
            },
        ])
        .expect("valid");
        assert_eq!(g.elements.len(), 4);
        let truth = Pose {
            rotation: DMat3::from_rotation_y(0.4),
            translation: DVec3::new(0.1, 0.2, 2.0),
        };
        let flipped = Pose {
            rotation: truth.rotation * DMat3::from_rotation_x(std::f64::consts::PI),
            ..truth
        };
        assert!(g.rotation_error_deg(truth.rotation, flipped.rotation) < 1e-6);
        assert!(g.mssd(&pts, &truth, &flipped) < 1e-9);
        assert!(add_s(&pts, &tree, &truth, &flipped) < 0.01);
        // A 10° turn is 10° and moves the far corner by about 2·0.36·sin 5° ≈ 6 cm.
        let turned = Pose {
            rotation: truth.rotation * DMat3::from_rotation_z(10f64.to_radians()),
            ..truth
        };
        assert!((g.rotation_error_deg(truth.rotation, turned.rotation) - 10.0).abs() < 1e-6);
        let m = g.mssd(&pts, &truth, &turned);
        assert!(
            (m - 2.0 * (0.3f64.hypot(0.2)) * 5f64.to_radians().sin()).abs() < 0.01,
            "{m}"
        );
        assert!(add_s(&pts, &tree, &truth, &turned) > 0.003);
        assert!(
            SymmetryGroup::from_generators(&[SymmetryGenerator::Revolution {
                revolution: [0.0; 3]
            }])
            .is_err()
        );
        let rev = SymmetryGroup::from_generators(&[SymmetryGenerator::Revolution {
            revolution: [0.0, 1.0, 0.0],
        }])
        .expect("valid");
        assert_eq!(rev.elements.len(), REVOLUTION_STEPS);
    }
}
