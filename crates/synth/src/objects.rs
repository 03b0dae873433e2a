//! Procedural objects with named parts, in their canonical frame: metres, **y up**, resting on
//! y = 0 where they stand on the floor, centred on the y axis. Part names are the PAG's.

use geom::TriMesh;
use geom::shapes::{box_mesh, cylinder, merge};
use glam::{DVec3, Vec3};

/// A procedural object kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObjectKind {
    /// Main compartment, handle on top, two wheels at the bottom.
    Suitcase,
    /// Handle (grip), shaft, canopy.
    Umbrella,
    /// A bar held with both hands and two plates.
    Dumbbell,
    /// Seat on four legs, 35.6 cm high: the sitting clip's hips come down to 4 mm over it with
    /// the stool on the floor.
    Stool,
    /// A long board on two legs.
    IroningBoard,
    /// Soleplate and handle.
    Iron,
    /// A flat tray (base and a low rim), carried on flat hands.
    Tray,
    /// A trolley pushed by a bar across its back: thin tubes, an open basket, four wheels.
    Trolley,
    /// A bicycle walked by its handlebar, the bar across its back (the person walks behind it):
    /// a thin frame of tubes, a saddle and two spoked wheels, nearly flat from the side.
    Bicycle,
    /// A chair: a square seat 35.6 cm high on four legs and a backrest behind it (the stool's
    /// seat height, for the sitting clip).
    Chair,
    /// A box with a handle cut-out on each side, `half` its half extents.
    Box {
        /// Half extents (x, y, z).
        half: [f32; 3],
    },
}

/// How far a box's side handles stand off its sides (axis to side), metres: room for a fist.
pub const BOX_HANDLE_OFFSET: f64 = 0.06;

impl ObjectKind {
    /// The default name of the object in the PAG.
    pub fn name(&self) -> &'static str {
        match self {
            ObjectKind::Suitcase => "suitcase",
            ObjectKind::Umbrella => "umbrella",
            ObjectKind::Dumbbell => "dumbbell",
            ObjectKind::Stool => "stool",
            ObjectKind::IroningBoard => "ironing board",
            ObjectKind::Iron => "iron",
            ObjectKind::Tray => "tray",
            ObjectKind::Trolley => "trolley",
            ObjectKind::Bicycle => "bicycle",
            ObjectKind::Chair => "chair",
            ObjectKind::Box { .. } => "box",
        }
    }

    /// Where a hand holding the object's handle has its centre, canonical frame: on the axis of
    /// the part the fingers close around (the straight grip of the umbrella's J, not the J's
    /// bounding-box centre, which is in the air).
    pub fn grip_point(&self) -> DVec3 {
        match self {
            ObjectKind::Umbrella => DVec3::new(0.0, -0.03, 0.0),
            // the bar's centre, where the stem meets it
            ObjectKind::Bicycle => DVec3::new(0.0, 0.9, 0.0),
            // the +x side handle's centre
            ObjectKind::Box { half } => DVec3::new(
                half[0] as f64 + BOX_HANDLE_OFFSET,
                1.5 * half[1] as f64,
                0.0,
            ),
            _ => {
                let (lo, hi) = crate::scenes::kind_part_bounds(*self, "handle");
                ((lo + hi) / 2.0).as_dvec3()
            }
        }
    }

    /// The direction (in the object's frame) of the handle a closed hand holds: the suitcase's
    /// and the dumbbell's bars, the umbrella's straight grip, the iron's handle and a box's side
    /// handles. `None`: nothing of it is gripped.
    pub fn grip_axis(&self) -> Option<DVec3> {
        match self {
            ObjectKind::Suitcase
            | ObjectKind::Dumbbell
            | ObjectKind::Trolley
            | ObjectKind::Bicycle => Some(DVec3::X),
            ObjectKind::Umbrella => Some(DVec3::Y),
            ObjectKind::Iron | ObjectKind::Box { .. } => Some(DVec3::Z),
            _ => None,
        }
    }

    /// How far the gripped handle reaches from its axis ([`Self::grip_axis`] through
    /// [`Self::grip_point`]) within 3 cm of the grip point, metres: the radius a closed hand's
    /// hole must clear. `None` where nothing is gripped.
    pub fn grip_radius(&self) -> Option<f64> {
        let axis = self.grip_axis()?;
        let centre = self.grip_point();
        let mesh = self.mesh();
        let part = self.parts().iter().position(|p| p.starts_with("handle"))? as u32;
        geom::sample::sample_surface(&mesh, 20_000, 0)
            .iter()
            .filter(|s| mesh.face_groups[s.triangle as usize] == part)
            .map(|s| s.position.as_dvec3())
            .map(|v| v - centre)
            .filter(|d| d.dot(axis).abs() < 0.03)
            .map(|d| (d - axis * d.dot(axis)).length())
            .filter(|r| *r < 0.05)
            .reduce(f64::max)
    }

    /// Part names in label order.
    pub fn parts(&self) -> &'static [&'static str] {
        match self {
            ObjectKind::Suitcase => &["main compartment", "handle", "wheels"],
            ObjectKind::Umbrella => &["handle", "shaft", "canopy"],
            ObjectKind::Dumbbell => &["handle", "plates"],
            ObjectKind::Stool => &["seat", "legs"],
            ObjectKind::IroningBoard => &["board", "legs"],
            ObjectKind::Iron => &["soleplate", "handle"],
            ObjectKind::Tray => &["base", "rim"],
            ObjectKind::Trolley => &["handle", "frame", "basket", "wheels"],
            ObjectKind::Bicycle => &["handlebar", "frame", "saddle", "wheels"],
            ObjectKind::Chair => &["seat", "legs", "backrest"],
            ObjectKind::Box { .. } => &["body", "handles"],
        }
    }

    /// The mesh, one group per part (group names = part names).
    pub fn mesh(&self) -> TriMesh {
        let v = Vec3::new;
        match *self {
            ObjectKind::Suitcase => merge(&[
                (
                    "main compartment",
                    box_mesh(v(0.0, 0.34, 0.0), v(0.2, 0.26, 0.09), 3),
                ),
                (
                    "handle",
                    box_mesh(v(0.0, 0.7, 0.0), v(0.07, 0.011, 0.011), 2),
                ),
                (
                    "wheels",
                    merge(&[
                        (
                            "w",
                            cylinder(v(0.12, 0.04, -0.04), v(0.17, 0.04, -0.04), 0.04, 16),
                        ),
                        (
                            "w",
                            cylinder(v(-0.17, 0.04, -0.04), v(-0.12, 0.04, -0.04), 0.04, 16),
                        ),
                    ]),
                ),
            ]),
            ObjectKind::Umbrella => merge(&[
                (
                    "handle",
                    // a J-shaped grip, so the umbrella's turn about its shaft is observable
                    merge(&[
                        (
                            "g",
                            cylinder(v(0.0, -0.12, 0.0), v(0.0, 0.0, 0.0), 0.013, 16),
                        ),
                        ("g", box_mesh(v(0.04, -0.13, 0.0), v(0.05, 0.012, 0.012), 1)),
                        ("g", box_mesh(v(0.085, -0.1, 0.0), v(0.012, 0.03, 0.012), 1)),
                    ]),
                ),
                (
                    "shaft",
                    cylinder(v(0.0, 0.0, 0.0), v(0.0, 1.1, 0.0), 0.012, 12),
                ),
                (
                    "canopy",
                    cylinder(v(0.0, 1.1, 0.0), v(0.0, 1.16, 0.0), 0.5, 32),
                ),
            ]),
            ObjectKind::Dumbbell => merge(&[
                (
                    "handle",
                    cylinder(v(-0.32, 0.0, 0.0), v(0.32, 0.0, 0.0), 0.016, 16),
                ),
                (
                    "plates",
                    merge(&[
                        (
                            "p",
                            cylinder(v(0.32, 0.0, 0.0), v(0.37, 0.0, 0.0), 0.11, 24),
                        ),
                        (
                            "p",
                            cylinder(v(-0.37, 0.0, 0.0), v(-0.32, 0.0, 0.0), 0.11, 24),
                        ),
                    ]),
                ),
            ]),
            ObjectKind::Stool => {
                let legs: Vec<(&str, TriMesh)> =
                    [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
                        .iter()
                        .map(|&(sx, sz)| {
                            (
                                "l",
                                cylinder(
                                    v(0.13 * sx, 0.0, 0.13 * sz),
                                    v(0.1 * sx, 0.316, 0.1 * sz),
                                    0.016,
                                    10,
                                ),
                            )
                        })
                        .collect();
                merge(&[
                    (
                        "seat",
                        cylinder(v(0.0, 0.316, 0.0), v(0.0, 0.356, 0.0), 0.18, 32),
                    ),
                    ("legs", merge(&legs)),
                ])
            }
            ObjectKind::IroningBoard => merge(&[
                ("board", box_mesh(v(0.0, 0.84, 0.0), v(0.18, 0.015, 0.6), 3)),
                (
                    "legs",
                    merge(&[
                        (
                            "l",
                            cylinder(v(0.0, 0.0, -0.35), v(0.0, 0.825, 0.3), 0.015, 10),
                        ),
                        (
                            "l",
                            cylinder(v(0.0, 0.0, 0.35), v(0.0, 0.825, -0.3), 0.015, 10),
                        ),
                    ]),
                ),
            ]),
            ObjectKind::Iron => merge(&[
                (
                    "soleplate",
                    box_mesh(v(0.0, 0.025, 0.0), v(0.06, 0.025, 0.12), 2),
                ),
                (
                    "handle",
                    box_mesh(v(0.0, 0.11, 0.0), v(0.015, 0.015, 0.08), 2),
                ),
            ]),
            ObjectKind::Tray => {
                // 50 × 36 cm, a 1.5 cm base standing on y = 0 and a 3 cm rim around it
                let (hx, hz, t) = (0.25, 0.18, 0.006);
                merge(&[
                    ("base", box_mesh(v(0.0, 0.0075, 0.0), v(hx, 0.0075, hz), 3)),
                    (
                        "rim",
                        merge(&[
                            ("r", box_mesh(v(hx - t, 0.03, 0.0), v(t, 0.015, hz), 1)),
                            ("r", box_mesh(v(-hx + t, 0.03, 0.0), v(t, 0.015, hz), 1)),
                            (
                                "r",
                                box_mesh(v(0.0, 0.03, hz - t), v(hx - 2.0 * t, 0.015, t), 1),
                            ),
                            (
                                "r",
                                box_mesh(v(0.0, 0.03, -hz + t), v(hx - 2.0 * t, 0.015, t), 1),
                            ),
                        ]),
                    ),
                ])
            }
            ObjectKind::Trolley => {
                // The bar 90 cm up across the back (z = 0), where the pushing clip's hands are at
                // their lowest; the basket and the wheels ahead (+z), so a person pushing from
                // behind stands clear of them.
                let tube = |a: Vec3, b: Vec3| ("t", cylinder(a, b, 0.012, 10));
                let mut frame = Vec::new();
                let mut wheels = Vec::new();
                for sx in [-1.0f32, 1.0] {
                    let x = 0.22 * sx;
                    frame.push(tube(v(x, 0.9, 0.0), v(x, 0.56, 0.2)));
                    for z in [0.2, 0.8] {
                        frame.push(tube(v(x, 0.33, z), v(x, 0.06, z)));
                        wheels.push((
                            "w",
                            cylinder(v(x - 0.015, 0.06, z), v(x + 0.015, 0.06, z), 0.06, 16),
                        ));
                    }
                }
                let panel = |c: Vec3, h: Vec3| ("p", box_mesh(c, h, 1));
                merge(&[
                    (
                        "handle",
                        cylinder(v(-0.25, 0.9, 0.0), v(0.25, 0.9, 0.0), 0.014, 16),
                    ),
                    ("frame", merge(&frame)),
                    (
                        "basket",
                        merge(&[
                            panel(v(0.0, 0.335, 0.5), v(0.24, 0.005, 0.3)),
                            panel(v(0.235, 0.445, 0.5), v(0.005, 0.115, 0.3)),
                            panel(v(-0.235, 0.445, 0.5), v(0.005, 0.115, 0.3)),
                            panel(v(0.0, 0.445, 0.205), v(0.23, 0.115, 0.005)),
                            panel(v(0.0, 0.445, 0.795), v(0.23, 0.115, 0.005)),
                        ]),
                    ),
                    ("wheels", merge(&wheels)),
                ])
            }
            ObjectKind::Bicycle => {
                // Walked from behind its handlebar (the bar 90 cm up at z = 0, where the pushing
                // clip's hands are), so the front wheel is the one nearest the person and the
                // frame runs ahead (+z). Fork blades and stays straddle the wheels at x = ±5 cm;
                // tyres touch the floor.
                let tube = |a: Vec3, b: Vec3, r: f32| ("t", cylinder(a, b, r, 10));
                let mut frame = vec![
                    tube(v(0.0, 0.9, 0.0), v(0.0, 0.86, 0.03), 0.014),
                    tube(v(0.0, 0.86, 0.03), v(0.0, 0.7, 0.14), 0.018),
                    tube(v(-0.05, 0.7, 0.14), v(0.05, 0.7, 0.14), 0.014),
                    tube(v(0.0, 0.78, 0.08), v(0.0, 0.76, 0.9), 0.016),
                    tube(v(0.0, 0.76, 0.9), v(0.0, 0.3, 0.85), 0.016),
                ];
                for sx in [-1.0f32, 1.0] {
                    let x = 0.05 * sx;
                    frame.push(tube(v(x, 0.7, 0.14), v(x, RIM_Y, 0.34), 0.011));
                    frame.push(tube(v(0.0, 0.3, 0.85), v(x, RIM_Y, 1.4), 0.01));
                    frame.push(tube(v(0.0, 0.76, 0.9), v(x, RIM_Y, 1.4), 0.009));
                }
                let mut wheels = Vec::new();
                for z in [0.34f32, 1.4] {
                    wheels.extend(wheel(v(0.0, RIM_Y, z)));
                }
                merge(&[
                    (
                        "handlebar",
                        cylinder(v(-0.28, 0.9, 0.0), v(0.28, 0.9, 0.0), 0.015, 16),
                    ),
                    ("frame", merge(&frame)),
                    (
                        "saddle",
                        box_mesh(v(0.0, 0.8, 0.93), v(0.07, 0.025, 0.12), 1),
                    ),
                    ("wheels", merge(&wheels)),
                ])
            }
            ObjectKind::Chair => {
                let (top, t) = (0.356f32, 0.03f32);
                let legs: Vec<(&str, TriMesh)> =
                    [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
                        .iter()
                        .map(|&(sx, sz)| {
                            let c = v(0.17 * sx, 0.0, 0.16 * sz);
                            ("l", cylinder(c, c + v(0.0, top - t, 0.0), 0.016, 10))
                        })
                        .collect();
                merge(&[
                    (
                        "seat",
                        box_mesh(v(0.0, top - t / 2.0, 0.0), v(0.2, t / 2.0, 0.19), 3),
                    ),
                    ("legs", merge(&legs)),
                    (
                        "backrest",
                        merge(&[
                            ("b", box_mesh(v(0.0, 0.72, -0.215), v(0.2, 0.09, 0.012), 2)),
                            (
                                "b",
                                cylinder(v(0.17, top, -0.215), v(0.17, 0.63, -0.215), 0.014, 10),
                            ),
                            (
                                "b",
                                cylinder(v(-0.17, top, -0.215), v(-0.17, 0.63, -0.215), 0.014, 10),
                            ),
                        ]),
                    ),
                ])
            }
            ObjectKind::Box { half } => {
                let h = Vec3::from(half);
                let off = BOX_HANDLE_OFFSET as f32;
                merge(&[
                    ("body", box_mesh(v(0.0, h.y, 0.0), h, 3)),
                    (
                        "handles",
                        merge(&[
                            // bars off the sides, where a closed hand fits between
                            (
                                "h",
                                box_mesh(v(h.x + off, 1.5 * h.y, 0.0), v(0.008, 0.008, 0.06), 1),
                            ),
                            (
                                "h",
                                box_mesh(v(-h.x - off, 1.5 * h.y, 0.0), v(0.008, 0.008, 0.06), 1),
                            ),
                        ]),
                    ),
                ])
            }
        }
    }
}

/// Height of a bicycle wheel's axle: the rim's radius plus the tyre's, so the tyre touches the floor.
const RIM_Y: f32 = WHEEL_RADIUS + TYRE_RADIUS;
/// A bicycle wheel's radius to the tyre's centre line, metres.
const WHEEL_RADIUS: f32 = 0.31;
/// A bicycle tyre's tube radius, metres.
const TYRE_RADIUS: f32 = 0.016;

/// A spoked wheel in the y–z plane around `hub`: a tyre of short tube segments, a hub along x and
/// eight spokes.
fn wheel(hub: Vec3) -> Vec<(&'static str, TriMesh)> {
    let at = |phi: f32| hub + WHEEL_RADIUS * Vec3::new(0.0, phi.cos(), phi.sin());
    let segments = 24;
    let mut out = Vec::new();
    for s in 0..segments {
        let (a, b) = (
            std::f32::consts::TAU * s as f32 / segments as f32,
            std::f32::consts::TAU * (s + 1) as f32 / segments as f32,
        );
        out.push(("w", cylinder(at(a), at(b), TYRE_RADIUS, 8)));
    }
    out.push((
        "w",
        cylinder(
            hub - Vec3::new(0.04, 0.0, 0.0),
            hub + Vec3::new(0.04, 0.0, 0.0),
            0.03,
            12,
        ),
    ));
    for s in 0..8 {
        let phi = std::f32::consts::TAU * (s as f32 + 0.5) / 8.0;
        out.push(("w", cylinder(hub, at(phi), 0.004, 4)));
    }
    out
}

/// An OBJ file of `mesh` with one `o` group per mesh group (how hoipage reads part names).
pub fn to_obj(mesh: &TriMesh) -> String {
    let mut out = String::from("# hoipage synth: procedural object, metres, y up\n");
    for p in mesh.positions() {
        out.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
    }
    for (g, name) in mesh.group_names.iter().enumerate() {
        out.push_str(&format!("o {name}\n"));
        for (tri, fg) in mesh.triangles().iter().zip(&mesh.face_groups) {
            if *fg == g as u32 {
                out.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_object_has_its_parts_as_groups_and_survives_obj() {
        for kind in [
            ObjectKind::Suitcase,
            ObjectKind::Umbrella,
            ObjectKind::Dumbbell,
            ObjectKind::Stool,
            ObjectKind::IroningBoard,
            ObjectKind::Iron,
            ObjectKind::Tray,
            ObjectKind::Trolley,
            ObjectKind::Bicycle,
            ObjectKind::Chair,
            ObjectKind::Box {
                half: [0.25, 0.2, 0.2],
            },
        ] {
            let m = kind.mesh();
            let names: Vec<&str> = m.group_names.iter().map(String::as_str).collect();
            assert_eq!(names, kind.parts(), "{}", kind.name());
            for g in 0..names.len() {
                assert!(m.face_groups.contains(&(g as u32)));
            }
            if let Some(r) = kind.grip_radius() {
                // every handle is a bar 1.5–4.5 cm across
                assert!(
                    (0.008..0.023).contains(&r),
                    "{}: grip radius {r}",
                    kind.name()
                );
            }
            let (lo, hi) = m.bounds();
            assert!(lo.y >= -0.15 && hi.y < 1.3, "{}: {lo} {hi}", kind.name());
            // Round trip through OBJ keeps the groups.
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("o.obj");
            std::fs::write(&p, to_obj(&m)).unwrap();
            let back = TriMesh::load(&p).unwrap();
            assert_eq!(back.group_names, m.group_names);
            assert_eq!(back.triangles().len(), m.triangles().len());
        }
    }
}
