//! The synthetic scenes: people playing clips, objects placed from the people's posed hands so
//! that the planned contacts hold (3 mm gaps, nothing inside a body), the PAG, and the camera.
//!
//! Everything here is in the scene's **y-up world** (metres, ground at y = 0); `crate::bundle`
//! turns it into the camera's OpenCV frame that bundles use.

use crate::grip::{self, FistHole, Side, fist_pose};
use crate::objects::ObjectKind;
use body::clips::{CLIP_FRAMES, Clip, grounded};
use body::parts::code;
use body::{BodyModel, Skeleton, SmplxMotion};
use glam::{DMat3, DVec3, Vec3};

/// Gap left between a hand and the part it holds, metres.
pub const GRIP_GAP: f64 = 0.003;

/// A person in a scene.
#[derive(Debug, Clone)]
pub struct PersonSpec {
    /// PAG name ("person 1").
    pub name: String,
    /// The clip played.
    pub clip: Clip,
    /// Start position on the ground (y ignored).
    pub position: DVec3,
    /// Heading: degrees about +y from facing +z.
    pub heading_deg: f64,
    /// How far the person turns (about +y, evenly over the clip) by its last frame, degrees;
    /// what they carry turns with them.
    pub turn_deg: f64,
    /// Seconds ahead in the clip's periodic movements (sway, gait): 0 for everyone but a person
    /// who must move in step with another (two people facing each other and holding one box
    /// sway the same way in the world when one is half a sway period ahead).
    pub clip_start_s: f64,
}

/// How an object moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// Hangs upright below one hand (code), the top of part `grip` just under the hand;
    /// turned by `yaw_deg` from the person's heading.
    BelowHand {
        /// Person index.
        person: usize,
        /// Hand part code.
        hand: u8,
        /// Extra yaw.
        yaw_deg: f64,
    },
    /// Upright beside one hand, on the outer side, the grip centred on the hand.
    BesideHand {
        /// Person index.
        person: usize,
        /// Hand part code.
        hand: u8,
    },
    /// A bar through both hands of a person, from the right hand's centre to the left's.
    UnderBothHands {
        /// Person index.
        person: usize,
    },
    /// A box held at its side handles by both hands of each listed person; before frame
    /// `grab` it rests on the floor where it is picked up.
    BetweenHands {
        /// People holding it.
        people: [Option<usize>; 2],
        /// First frame in the hands.
        grab: usize,
    },
    /// A box on the floor just in front of a person's hands, sliding as they push.
    PushedBy {
        /// Person index.
        person: usize,
    },
    /// Resting on the tops of both hands of a person (a tray on flat hands): the bottom through
    /// each hand's highest point, `GRIP_GAP` above it, level along the person's heading.
    OnHands {
        /// Person index.
        person: usize,
    },
    /// Fixed under where a person sits at the end of their clip.
    SeatFor {
        /// Person index.
        person: usize,
    },
    /// Fixed under a person's right hand at frame 0, along their heading (an ironing board).
    UnderRightHand {
        /// Person index.
        person: usize,
    },
    /// Resting on the top of object `board`, following the person's right hand (an iron).
    OnTopFollowingRightHand {
        /// Person index.
        person: usize,
        /// Index of the object it rests on.
        board: usize,
    },
}

/// An object in a scene.
#[derive(Debug, Clone)]
pub struct ObjectSpec {
    /// Its kind (and, for boxes, a size that placement may refine).
    pub kind: ObjectKind,
    /// How it moves.
    pub placement: Placement,
}

/// A PAG contact edge: object part ↔ a person's body part or another object's part.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeSpec {
    /// Object index and part name.
    pub object: (usize, &'static str),
    /// The other node: `Ok((person, body part code))` or `Err((object, part))`.
    pub other: Result<(usize, u8), (usize, &'static str)>,
    /// The contact holds in every frame.
    pub continuous: bool,
    /// The two parts keep their relative pose while in contact.
    pub relatively_static: bool,
}

/// A scene's settings.
#[derive(Debug, Clone)]
pub struct SceneSpec {
    /// Name on the command line.
    pub name: &'static str,
    /// The interaction in words (the PAG's "interaction").
    pub description: &'static str,
    /// People.
    pub people: Vec<PersonSpec>,
    /// Objects.
    pub objects: Vec<ObjectSpec>,
    /// Contact edges.
    pub edges: Vec<EdgeSpec>,
    /// Camera: distance from the action (m), azimuth from person 1's facing direction (deg).
    pub camera: (f64, f64),
    /// Frames over the clips' duration (`CLIP_FRAMES` at `CLIP_FPS`; more frames, a higher
    /// frame rate: [`body::clips::sampled_fps`]).
    pub frames: usize,
}

impl SceneSpec {
    /// The frame rate.
    pub fn fps(&self) -> f64 {
        body::clips::sampled_fps(self.frames)
    }
}

/// A person with their motion and posed vertices, in the scene world.
#[derive(Debug, Clone)]
pub struct ScenePerson {
    /// PAG name.
    pub name: String,
    /// Motion in the scene world.
    pub motion: SmplxMotion,
    /// Vertices per frame.
    pub vertices: Vec<Vec<Vec3>>,
    /// Left and right hands' fist holes per frame where the hand is closed around a handle
    /// (empty for an open hand).
    pub fist_holes: [Vec<Option<FistHole>>; 2],
}

/// An object with its mesh and world poses per frame.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// PAG name.
    pub name: String,
    /// Kind (with its final size).
    pub kind: ObjectKind,
    /// Rotation and translation per frame (world from object).
    pub poses: Vec<(DMat3, DVec3)>,
}

/// A posed scene in its y-up world.
#[derive(Debug, Clone)]
pub struct PosedScene {
    /// The settings it came from.
    pub spec: SceneSpec,
    /// People.
    pub people: Vec<ScenePerson>,
    /// Objects.
    pub objects: Vec<SceneObject>,
}

fn yaw(deg: f64) -> DMat3 {
    DMat3::from_rotation_y(deg.to_radians())
}

/// The suite's scene names.
pub const SUITE: [&str; 16] = [
    "suitcase-carry",
    "umbrella-walk",
    "suitcase-umbrella",
    "box-lift",
    "dumbbell-hold",
    "stool-sit",
    "ironing",
    "box-carry-two",
    "box-push",
    "suitcase-turn",
    "two-people-apart",
    "tray-carry",
    "suitcase-turn-long",
    "trolley-turn",
    "bicycle-turn",
    "bicycle-chair",
];

fn person(name: &str, clip: Clip, x: f64, z: f64, heading_deg: f64) -> PersonSpec {
    PersonSpec {
        name: name.into(),
        clip,
        position: DVec3::new(x, 0.0, z),
        heading_deg,
        turn_deg: 0.0,
        clip_start_s: 0.0,
    }
}

fn hand_edge(object: usize, part: &'static str, person: usize, hand: u8, cont: bool) -> EdgeSpec {
    EdgeSpec {
        object: (object, part),
        other: Ok((person, hand)),
        continuous: cont,
        relatively_static: true,
    }
}

/// The scene called `name`.
pub fn scene(name: &str) -> Option<SceneSpec> {
    // A long clip: the turning suitcase filmed at about 50 fps, 300 frames over the same 6 s.
    if name == "suitcase-turn-long" {
        let base = base_scene("suitcase-turn")?;
        return Some(SceneSpec {
            name: "suitcase-turn-long",
            description: base.description,
            frames: 300,
            ..base
        });
    }
    base_scene(name)
}

fn base_scene(name: &str) -> Option<SceneSpec> {
    let p1 = "person 1";
    let bx = ObjectKind::Box {
        half: [0.2, 0.12, 0.1],
    };
    Some(match name {
        "suitcase-carry" => SceneSpec {
            name: "suitcase-carry",
            description: "A person walks while carrying a suitcase by its handle in the right hand.",
            people: vec![person(p1, Clip::Walk, 0.0, 0.0, 90.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Suitcase,
                placement: Placement::BelowHand {
                    person: 0,
                    hand: code::RIGHT_HAND,
                    yaw_deg: 90.0,
                },
            }],
            edges: vec![hand_edge(0, "handle", 0, code::RIGHT_HAND, true)],
            camera: (5.5, -70.0),
            frames: CLIP_FRAMES,
        },
        "umbrella-walk" => SceneSpec {
            name: "umbrella-walk",
            description: "A person walks holding an umbrella by its handle in the left hand.",
            people: vec![person(p1, Clip::Walk, 0.0, 0.0, -90.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Umbrella,
                placement: Placement::BesideHand {
                    person: 0,
                    hand: code::LEFT_HAND,
                },
            }],
            edges: vec![hand_edge(0, "handle", 0, code::LEFT_HAND, true)],
            camera: (5.5, 70.0),
            frames: CLIP_FRAMES,
        },
        "suitcase-umbrella" => SceneSpec {
            name: "suitcase-umbrella",
            description: "A person walks with a suitcase in the right hand and an umbrella in the left.",
            people: vec![person(p1, Clip::Walk, 0.0, 0.0, 90.0)],
            objects: vec![
                ObjectSpec {
                    kind: ObjectKind::Suitcase,
                    placement: Placement::BelowHand {
                        person: 0,
                        hand: code::RIGHT_HAND,
                        yaw_deg: 90.0,
                    },
                },
                ObjectSpec {
                    kind: ObjectKind::Umbrella,
                    placement: Placement::BesideHand {
                        person: 0,
                        hand: code::LEFT_HAND,
                    },
                },
            ],
            edges: vec![
                hand_edge(0, "handle", 0, code::RIGHT_HAND, true),
                hand_edge(1, "handle", 0, code::LEFT_HAND, true),
            ],
            camera: (6.0, -60.0),
            frames: CLIP_FRAMES,
        },
        "box-lift" => SceneSpec {
            name: "box-lift",
            description: "A person squats, lifts a box from the floor by its side handles and stands up holding it.",
            people: vec![person(p1, Clip::Lift, 0.0, 0.0, 0.0)],
            objects: vec![ObjectSpec {
                kind: bx,
                placement: Placement::BetweenHands {
                    people: [Some(0), None],
                    grab: 22,
                },
            }],
            edges: vec![
                hand_edge(0, "handles", 0, code::LEFT_HAND, false),
                hand_edge(0, "handles", 0, code::RIGHT_HAND, false),
            ],
            camera: (3.5, 40.0),
            frames: CLIP_FRAMES,
        },
        "dumbbell-hold" => SceneSpec {
            name: "dumbbell-hold",
            description: "A person stands holding a dumbbell bar with both hands.",
            people: vec![person(p1, Clip::StandHold, 0.0, 0.0, 0.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Dumbbell,
                placement: Placement::UnderBothHands { person: 0 },
            }],
            edges: vec![
                hand_edge(0, "handle", 0, code::LEFT_HAND, true),
                hand_edge(0, "handle", 0, code::RIGHT_HAND, true),
            ],
            camera: (3.2, 30.0),
            frames: CLIP_FRAMES,
        },
        "stool-sit" => SceneSpec {
            name: "stool-sit",
            description: "A person sits down on a stool.",
            people: vec![person(p1, Clip::Sit, 0.0, 0.0, 0.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Stool,
                placement: Placement::SeatFor { person: 0 },
            }],
            edges: vec![EdgeSpec {
                object: (0, "seat"),
                other: Ok((0, code::HIPS)),
                continuous: false,
                relatively_static: true,
            }],
            camera: (3.5, 60.0),
            frames: CLIP_FRAMES,
        },
        "ironing" => SceneSpec {
            name: "ironing",
            description: "A person irons on an ironing board, moving the iron by its handle with the right hand.",
            people: vec![person(p1, Clip::StandHold, 0.0, 0.0, 0.0)],
            objects: vec![
                ObjectSpec {
                    kind: ObjectKind::IroningBoard,
                    placement: Placement::UnderRightHand { person: 0 },
                },
                ObjectSpec {
                    kind: ObjectKind::Iron,
                    placement: Placement::OnTopFollowingRightHand {
                        person: 0,
                        board: 0,
                    },
                },
            ],
            edges: vec![
                hand_edge(1, "handle", 0, code::RIGHT_HAND, true),
                EdgeSpec {
                    object: (1, "soleplate"),
                    other: Err((0, "board")),
                    continuous: true,
                    relatively_static: false,
                },
            ],
            camera: (3.5, 35.0),
            frames: CLIP_FRAMES,
        },
        "box-carry-two" => SceneSpec {
            name: "box-carry-two",
            description: "Two people face each other and hold a box between them by its sides.",
            people: vec![
                person(p1, Clip::StandHold, 0.0, -0.5, 0.0),
                // Half the 4 s sway ahead: facing each other, both sway the same way in the
                // world, so the box between their palms can follow all four.
                PersonSpec {
                    clip_start_s: 2.0,
                    ..person("person 2", Clip::StandHold, 0.0, 0.5, 180.0)
                },
            ],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Box {
                    half: [0.22, 0.17, 0.12],
                },
                placement: Placement::BetweenHands {
                    people: [Some(0), Some(1)],
                    grab: 0,
                },
            }],
            edges: vec![
                hand_edge(0, "body", 0, code::LEFT_HAND, true),
                hand_edge(0, "body", 0, code::RIGHT_HAND, true),
                hand_edge(0, "body", 1, code::LEFT_HAND, true),
                hand_edge(0, "body", 1, code::RIGHT_HAND, true),
            ],
            camera: (3.8, 90.0),
            frames: CLIP_FRAMES,
        },
        "box-push" => SceneSpec {
            name: "box-push",
            description: "A person pushes a box forward across the floor with both hands.",
            people: vec![person(p1, Clip::Push, 0.0, 0.0, 90.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Box {
                    half: [0.3, 0.5, 0.25],
                },
                placement: Placement::PushedBy { person: 0 },
            }],
            edges: vec![
                hand_edge(0, "body", 0, code::LEFT_HAND, true),
                hand_edge(0, "body", 0, code::RIGHT_HAND, true),
            ],
            camera: (4.5, -70.0),
            frames: CLIP_FRAMES,
        },
        "trolley-turn" => SceneSpec {
            name: "trolley-turn",
            description: "A person pushes a trolley by its bar with both hands and turns a corner.",
            people: vec![PersonSpec {
                turn_deg: 90.0,
                ..person(p1, Clip::Push, 0.0, 0.0, 90.0)
            }],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Trolley,
                placement: Placement::UnderBothHands { person: 0 },
            }],
            edges: vec![
                hand_edge(0, "handle", 0, code::LEFT_HAND, true),
                hand_edge(0, "handle", 0, code::RIGHT_HAND, true),
            ],
            camera: (5.5, -60.0),
            frames: CLIP_FRAMES,
        },
        "bicycle-turn" => SceneSpec {
            name: "bicycle-turn",
            description: "A person walks a bicycle by its handlebar with both hands and turns a corner.",
            people: vec![PersonSpec {
                turn_deg: 60.0,
                ..person(p1, Clip::Push, 0.0, 0.0, 90.0)
            }],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Bicycle,
                placement: Placement::UnderBothHands { person: 0 },
            }],
            edges: vec![
                hand_edge(0, "handlebar", 0, code::LEFT_HAND, true),
                hand_edge(0, "handlebar", 0, code::RIGHT_HAND, true),
            ],
            camera: (5.5, -70.0),
            frames: CLIP_FRAMES,
        },
        "bicycle-chair" => SceneSpec {
            name: "bicycle-chair",
            description: "One person walks a bicycle by its handlebar and turns while another, a few metres away, sits down on a chair.",
            people: vec![
                PersonSpec {
                    turn_deg: 35.0,
                    ..person(p1, Clip::Push, -1.0, 0.0, 90.0)
                },
                person("person 2", Clip::Sit, 2.0, 2.0, 240.0),
            ],
            objects: vec![
                ObjectSpec {
                    kind: ObjectKind::Bicycle,
                    placement: Placement::UnderBothHands { person: 0 },
                },
                ObjectSpec {
                    kind: ObjectKind::Chair,
                    placement: Placement::SeatFor { person: 1 },
                },
            ],
            edges: vec![
                hand_edge(0, "handlebar", 0, code::LEFT_HAND, true),
                hand_edge(0, "handlebar", 0, code::RIGHT_HAND, true),
                EdgeSpec {
                    object: (1, "seat"),
                    other: Ok((1, code::HIPS)),
                    continuous: false,
                    relatively_static: true,
                },
            ],
            camera: (6.5, -60.0),
            frames: CLIP_FRAMES,
        },
        "suitcase-turn" => SceneSpec {
            name: "suitcase-turn",
            description: "A person carries a suitcase by its handle in the right hand and turns a corner while walking.",
            people: vec![PersonSpec {
                turn_deg: 110.0,
                ..person(p1, Clip::Walk, 0.0, 0.0, 90.0)
            }],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Suitcase,
                placement: Placement::BelowHand {
                    person: 0,
                    hand: code::RIGHT_HAND,
                    yaw_deg: 90.0,
                },
            }],
            edges: vec![hand_edge(0, "handle", 0, code::RIGHT_HAND, true)],
            camera: (6.0, -70.0),
            frames: CLIP_FRAMES,
        },
        "two-people-apart" => SceneSpec {
            name: "two-people-apart",
            description: "One person walks carrying a suitcase in the right hand while another, a few metres away, holds a dumbbell with both hands.",
            people: vec![
                person(p1, Clip::Walk, -0.8, 0.0, 90.0),
                person("person 2", Clip::StandHold, 1.2, 0.9, -30.0),
            ],
            objects: vec![
                ObjectSpec {
                    kind: ObjectKind::Suitcase,
                    placement: Placement::BelowHand {
                        person: 0,
                        hand: code::RIGHT_HAND,
                        yaw_deg: 90.0,
                    },
                },
                ObjectSpec {
                    kind: ObjectKind::Dumbbell,
                    placement: Placement::UnderBothHands { person: 1 },
                },
            ],
            edges: vec![
                hand_edge(0, "handle", 0, code::RIGHT_HAND, true),
                hand_edge(1, "handle", 1, code::LEFT_HAND, true),
                hand_edge(1, "handle", 1, code::RIGHT_HAND, true),
            ],
            camera: (6.5, -60.0),
            frames: CLIP_FRAMES,
        },
        "tray-carry" => SceneSpec {
            name: "tray-carry",
            description: "A person stands holding a tray level on the flat of both hands.",
            people: vec![person(p1, Clip::StandHold, 0.0, 0.0, 20.0)],
            objects: vec![ObjectSpec {
                kind: ObjectKind::Tray,
                placement: Placement::OnHands { person: 0 },
            }],
            edges: vec![
                hand_edge(0, "base", 0, code::LEFT_HAND, true),
                hand_edge(0, "base", 0, code::RIGHT_HAND, true),
            ],
            camera: (3.0, 35.0),
            frames: CLIP_FRAMES,
        },
        _ => return None,
    })
}

/// Plays the people's clips and places the objects.
pub fn pose_scene(spec: &SceneSpec, body: &BodyModel, labels: &[u8]) -> PosedScene {
    let mut people: Vec<ScenePerson> = spec
        .people
        .iter()
        .map(|p| {
            let m = grounded(
                body,
                Skeleton::HoipageBody,
                &p.clip.motion_sampled_from(spec.frames, p.clip_start_s),
            );
            let r = yaw(p.heading_deg);
            let j0 = body.shape(&[]).joints[Skeleton::HoipageBody.smplx_root()];
            let motion = m
                .transformed(r, p.position, j0)
                .turned_about_start(p.turn_deg, j0);
            let vertices = body::pose_motion(body, Skeleton::HoipageBody, &motion);
            ScenePerson {
                name: p.name.clone(),
                motion,
                vertices,
                fist_holes: [Vec::new(), Vec::new()],
            }
        })
        .collect();
    let frames = people.first().map_or(0, |p| p.vertices.len());
    // A suitcase hangs beside the leg, not through it.
    for o in &spec.objects {
        if let Placement::BelowHand { person, hand, .. } = o.placement {
            let p = &mut people[person];
            grip::abduct_shoulder(&mut p.motion, grip_side(hand), CARRY_ABDUCTION_DEG);
            p.vertices = body::pose_motion(body, Skeleton::HoipageBody, &p.motion);
        }
    }
    close_gripping_hands(spec, body, labels, &mut people, frames);
    let ctx = Ctx {
        spec,
        people: &people,
        labels,
    };
    let mut objects: Vec<SceneObject> = Vec::new();
    for o in &spec.objects {
        let (kind, poses) = ctx.place(o, frames, &objects);
        objects.push(SceneObject {
            name: kind.name().to_string(),
            kind,
            poses,
        });
    }
    PosedScene {
        spec: spec.clone(),
        people,
        objects,
    }
}

/// A hand holding a handle.
struct Grip {
    person: usize,
    /// Hand part code.
    hand: u8,
    /// The handle's direction in the world per frame.
    axes: Vec<DVec3>,
    /// How far the handle reaches from its axis ([`ObjectKind::grip_radius`]).
    radius: f64,
    /// Per frame, the side of the handle the hand stays on (away from the object's body; empty:
    /// either side).
    outward: Vec<DVec3>,
    /// A bar held in both hands (its direction follows the hands).
    bar: bool,
    /// The object's rotation per frame, when it does not follow the hands (not a bar): the
    /// fist keeps one orientation in the object's frame, as a hand that holds it rigidly does.
    rotations: Vec<DMat3>,
}

/// The hands that hold a handle (`ObjectKind::grip_axis`), with the handle's direction in the
/// world in every frame: fixed by the placement's heading, or (a bar in both hands) running from
/// the right hand to the left.
fn grips(spec: &SceneSpec, people: &[ScenePerson], labels: &[u8]) -> Vec<Grip> {
    let ctx = Ctx {
        spec,
        people,
        labels,
    };
    let frames = people.first().map_or(0, |p| p.vertices.len());
    let mut out = Vec::new();
    for o in &spec.objects {
        let (Some(axis), Some(radius)) = (o.kind.grip_axis(), o.kind.grip_radius()) else {
            continue;
        };
        // `rigid`: the hand holds the object in every frame, so the fist keeps its orientation.
        let mut push =
            |person: usize, hand: u8, rotations: Vec<DMat3>, outward: Vec<DVec3>, rigid: bool| {
                out.push(Grip {
                    person,
                    hand,
                    axes: rotations.iter().map(|r| *r * axis).collect(),
                    radius,
                    outward,
                    bar: false,
                    rotations: if rigid { rotations } else { Vec::new() },
                })
            };
        let up = vec![DVec3::Y; frames];
        let along = |person: usize, turn: Option<f64>| -> Vec<DMat3> {
            (0..frames)
                .map(|t| match turn {
                    Some(y) => ctx.heading_at(person, t) * yaw(y),
                    None => ctx.heading(person),
                })
                .collect()
        };
        match o.placement {
            Placement::BelowHand {
                person,
                hand,
                yaw_deg,
            } => push(person, hand, along(person, Some(yaw_deg)), up.clone(), true),
            Placement::BesideHand { person, hand } => {
                push(person, hand, along(person, None), Vec::new(), true)
            }
            Placement::OnTopFollowingRightHand { person, .. } => push(
                person,
                code::RIGHT_HAND,
                along(person, None),
                up.clone(),
                true,
            ),
            Placement::BetweenHands {
                people: [Some(person), None],
                ..
            } => {
                // each hand outside its side of the box
                for hand in [code::LEFT_HAND, code::RIGHT_HAND] {
                    let outward = (0..frames)
                        .map(|t| {
                            let mid = (ctx.centroid(person, t, code::LEFT_HAND)
                                + ctx.centroid(person, t, code::RIGHT_HAND))
                                / 2.0;
                            ctx.centroid(person, t, hand) - mid
                        })
                        .collect();
                    // Its hands take hold only at the grab: their wrists just turn.
                    push(person, hand, along(person, None), outward, false);
                }
            }
            Placement::UnderBothHands { person } => {
                let bar: Vec<DVec3> = (0..frames)
                    .map(|t| {
                        (ctx.centroid(person, t, code::LEFT_HAND)
                            - ctx.centroid(person, t, code::RIGHT_HAND))
                        .normalize_or(ctx.heading_at(person, t) * DVec3::X)
                    })
                    .collect();
                for hand in [code::LEFT_HAND, code::RIGHT_HAND] {
                    out.push(Grip {
                        person,
                        hand,
                        axes: bar.clone(),
                        radius,
                        outward: Vec::new(),
                        bar: true,
                        rotations: Vec::new(),
                    });
                }
            }
            _ => {}
        }
    }
    out
}

/// Closes every gripping hand into a fist ([`crate::grip`]) that clears its handle by
/// `GRIP_GAP`, turns its wrist in every frame so that the fist's hole runs along the handle,
/// poses the people again and records where the handles sit.
fn close_gripping_hands(
    spec: &SceneSpec,
    body: &BodyModel,
    labels: &[u8],
    people: &mut [ScenePerson],
    frames: usize,
) {
    let mut bars = Vec::new();
    for g in grips(spec, people, labels) {
        let side = grip_side(g.hand);
        let p = &mut people[g.person];
        let mut hands = p
            .motion
            .hand_pose
            .first()
            .copied()
            .unwrap_or([DVec3::ZERO; 30]);
        let range = match side {
            Side::Left => 0..15,
            Side::Right => 15..30,
        };
        // The closure whose hole is nearest the handle (bisection on the first frame: more
        // closure, a smaller hole), within a natural power grip's range.
        let clear = g.radius + GRIP_GAP;
        let (mut open, mut shut) = (FIST_CLOSURE.0, FIST_CLOSURE.1);
        for _ in 0..10 {
            let mid = (open + shut) / 2.0;
            hands[range.clone()].copy_from_slice(&fist_pose(side, mid));
            let first = SmplxMotion {
                hand_pose: vec![hands],
                ..p.motion.clone()
            };
            let hole = fist_hole_at(body, labels, &first, g.hand, clear);
            if hole.is_some_and(|h| h.radius > clear) {
                open = mid;
            } else {
                shut = mid;
            }
        }
        hands[range].copy_from_slice(&fist_pose(side, open));
        p.motion.hand_pose = vec![hands; frames];
        // Where the hole points with the wrist as the clip has it, then the turn to the handle.
        let holes = fist_holes(body, labels, &p.motion, g.hand, clear);
        // One choice of turn for the whole clip: the larger where most frames need it.
        let wrong = holes
            .iter()
            .zip(&g.axes)
            .zip(&g.outward)
            .filter(|((h, axis), out)| {
                h.is_some_and(|h| grip::needs_larger_turn(&h, **axis, **out))
            })
            .count();
        let larger = 2 * wrong > frames;
        // A rigid hold: the fist's orientation in the object's frame is the one the turn gives
        // it in the clip's middle frame (a bar's follows the hands, so its wrists only turn).
        let middle = frames / 2;
        let held = match (g.rotations.get(middle), holes.get(middle)) {
            (Some(r), Some(Some(h))) => {
                Some(r.transpose() * grip::wrist_turn(h, g.axes[middle], larger) * h.frame())
            }
            _ => None,
        };
        // Which way along the handle the hole then points, the same in every frame: which of
        // the two turns is the smaller swaps where the clip's hole crosses perpendicular to the
        // handle, and a per-frame choice would flip the wrist there.
        let along_handle = |h: &FistHole, axis: DVec3| h.axis.dot(axis) >= 0.0;
        let (forward, counted) = holes
            .iter()
            .zip(&g.axes)
            .filter_map(|(h, axis)| h.map(|h| along_handle(&h, *axis) != larger))
            .fold((0, 0), |(f, n), forward| (f + usize::from(forward), n + 1));
        let forward = 2 * forward >= counted;
        for (t, (hole, axis)) in holes.iter().zip(&g.axes).enumerate() {
            if let Some(h) = hole {
                match held {
                    Some(in_object) => {
                        grip::orient_wrist(&mut p.motion, t, side, h, g.rotations[t] * in_object)
                    }
                    None => {
                        let larger = along_handle(h, *axis) != forward;
                        grip::turn_wrist(&mut p.motion, t, side, h, *axis, larger)
                    }
                }
            }
        }
        p.vertices = body::pose_motion(body, Skeleton::HoipageBody, &p.motion);
        p.fist_holes[usize::from(side == Side::Right)] =
            fist_holes(body, labels, &p.motion, g.hand, clear);
        if g.bar {
            bars.push((g.person, clear));
        }
    }
    // A bar in both hands runs from one fist's hole to the other's, which the turns above moved:
    // turn both wrists onto the new line, twice.
    bars.dedup_by_key(|b| b.0);
    for (person, clear) in bars {
        for _ in 0..2 {
            let p = &mut people[person];
            let [l, r] = p.fist_holes.clone();
            for (side, holes) in [(Side::Left, &l), (Side::Right, &r)] {
                for t in 0..frames {
                    if let (Some(Some(a)), Some(Some(b)), Some(Some(h))) =
                        (l.get(t), r.get(t), holes.get(t))
                    {
                        let axis = (a.centre - b.centre).normalize_or(h.axis);
                        grip::turn_wrist(&mut p.motion, t, side, h, axis, false);
                    }
                }
            }
            p.vertices = body::pose_motion(body, Skeleton::HoipageBody, &p.motion);
            p.fist_holes = [
                fist_holes(body, labels, &p.motion, code::LEFT_HAND, clear),
                fist_holes(body, labels, &p.motion, code::RIGHT_HAND, clear),
            ];
        }
    }
}

/// How far a person carrying something hanging from one hand raises that arm sideways,
/// degrees.
const CARRY_ABDUCTION_DEG: f64 = 16.0;

/// The range of [`fist_pose`]'s closure a synthetic grip takes.
const FIST_CLOSURE: (f64, f64) = (0.8, 1.3);

fn grip_side(hand: u8) -> Side {
    if hand == code::LEFT_HAND {
        Side::Left
    } else {
        Side::Right
    }
}

/// The fist's hole in the first frame of `motion`.
fn fist_hole_at(
    body: &BodyModel,
    labels: &[u8],
    motion: &SmplxMotion,
    hand: u8,
    clear: f64,
) -> Option<FistHole> {
    let one = SmplxMotion {
        global_orient: motion.global_orient[..1].to_vec(),
        body_pose: motion.body_pose[..1].to_vec(),
        betas: motion.betas.iter().take(1).cloned().collect(),
        transl: motion.transl[..1].to_vec(),
        hand_pose: motion.hand_pose.iter().take(1).copied().collect(),
    };
    fist_holes(body, labels, &one, hand, clear).pop().flatten()
}

/// The fist's hole in every frame of `motion` for a handle `clear` from the hand.
fn fist_holes(
    body: &BodyModel,
    labels: &[u8],
    motion: &SmplxMotion,
    hand: u8,
    clear: f64,
) -> Vec<Option<FistHole>> {
    let vertices = body::pose_motion(body, Skeleton::HoipageBody, motion);
    (0..motion.frame_count())
        .map(|t| {
            let joints = body::motion::posed_joints(body, Skeleton::HoipageBody, motion, t);
            let pts: Vec<DVec3> = vertices[t]
                .iter()
                .zip(labels)
                .filter(|(_, l)| **l == hand)
                .map(|(v, _)| v.as_dvec3())
                .collect();
            grip::fist_hole(&joints, &pts, grip_side(hand), clear)
        })
        .collect()
}

/// Bounds of part `name` of a kind's mesh (its first part when it has no such part).
pub(crate) fn kind_part_bounds(kind: ObjectKind, name: &str) -> (Vec3, Vec3) {
    let mesh = kind.mesh();
    let g = kind.parts().iter().position(|p| *p == name).unwrap_or(0) as u32;
    let pts: Vec<Vec3> = mesh
        .triangles()
        .iter()
        .zip(&mesh.face_groups)
        .filter(|(_, fg)| **fg == g)
        .flat_map(|(t, _)| t.map(|i| mesh.positions()[i as usize]))
        .collect();
    geom::mesh::bounds(&pts)
}

struct Ctx<'a> {
    spec: &'a SceneSpec,
    people: &'a [ScenePerson],
    labels: &'a [u8],
}

impl Ctx<'_> {
    fn part(&self, person: usize, t: usize, code: u8) -> impl Iterator<Item = DVec3> + '_ {
        self.people[person].vertices[t]
            .iter()
            .zip(self.labels)
            .filter(move |(_, l)| **l == code)
            .map(|(v, _)| v.as_dvec3())
    }

    fn centroid(&self, person: usize, t: usize, code: u8) -> DVec3 {
        let (s, n) = self
            .part(person, t, code)
            .fold((DVec3::ZERO, 0.0), |(s, n), p| (s + p, n + 1.0));
        s / n
    }

    /// Where a hand holds: the centre of its fist's hole when it is closed around a handle,
    /// else its vertices' centroid.
    fn grip_centre(&self, person: usize, t: usize, hand: u8) -> DVec3 {
        let side = usize::from(hand != code::LEFT_HAND);
        match self.people[person].fist_holes[side].get(t) {
            Some(Some(h)) => h.centre,
            _ => self.centroid(person, t, hand),
        }
    }

    fn heading(&self, person: usize) -> DMat3 {
        yaw(self.spec.people[person].heading_deg)
    }

    /// The heading in frame `t`, with the person's turn so far.
    fn heading_at(&self, person: usize, t: usize) -> DMat3 {
        let p = &self.spec.people[person];
        let n = self.people[person].vertices.len().max(2);
        yaw(p.heading_deg + p.turn_deg * t as f64 / (n - 1) as f64)
    }

    /// The iron's handle centre in its canonical frame (it stands on its soleplate at y = 0).
    fn iron_grip() -> DVec3 {
        ObjectKind::Iron.grip_point()
    }

    fn place(
        &self,
        o: &ObjectSpec,
        frames: usize,
        placed: &[SceneObject],
    ) -> (ObjectKind, Vec<(DMat3, DVec3)>) {
        let part_bounds = |name: &str| kind_part_bounds(o.kind, name);
        match o.placement {
            Placement::BelowHand {
                person,
                hand,
                yaw_deg,
            } => {
                let grip = o.kind.grip_point();
                let poses = (0..frames)
                    .map(|t| {
                        let r = self.heading_at(person, t) * yaw(yaw_deg);
                        (r, self.grip_centre(person, t, hand) - r * grip)
                    })
                    .collect();
                (o.kind, poses)
            }
            Placement::BesideHand { person, hand } => {
                let r = self.heading(person);
                let grip = o.kind.grip_point();
                let poses = (0..frames)
                    .map(|t| (r, self.grip_centre(person, t, hand) - r * grip))
                    .collect();
                (o.kind, poses)
            }
            Placement::OnHands { person } => {
                let top = |t: usize, hand: u8| {
                    self.part(person, t, hand)
                        .max_by(|a, b| a.y.total_cmp(&b.y))
                        .unwrap_or_else(|| self.centroid(person, t, hand))
                };
                let poses = (0..frames)
                    .map(|t| {
                        let (l, rr) = (top(t, code::LEFT_HAND), top(t, code::RIGHT_HAND));
                        let heading = self.heading_at(person, t);
                        // Tilted about the heading so that both hands touch the base.
                        let mut across = l - rr;
                        across -= (heading * DVec3::Z) * across.dot(heading * DVec3::Z);
                        let across = across.normalize_or(heading * DVec3::X);
                        let r = DMat3::from_quat(glam::DQuat::from_rotation_arc(
                            heading * DVec3::X,
                            across,
                        )) * heading;
                        let mid = (self.centroid(person, t, code::LEFT_HAND)
                            + self.centroid(person, t, code::RIGHT_HAND))
                            / 2.0;
                        let base = (l + rr) / 2.0;
                        let centre = DVec3::new(mid.x, base.y, mid.z);
                        (r, centre + r * DVec3::new(0.0, GRIP_GAP, 0.0))
                    })
                    .collect();
                (o.kind, poses)
            }
            Placement::UnderBothHands { person } => {
                // The bar runs through both hands' centres (its +x from the right hand to the
                // left), so the truth keeps both grips even when the hands are not level.
                // The bar's centre: the object's grip point (the dumbbell's origin, the
                // trolley's and the bicycle's bars 90 cm up).
                let bar = o.kind.grip_point();
                let poses = (0..frames)
                    .map(|t| {
                        let l = self.grip_centre(person, t, code::LEFT_HAND);
                        let rr = self.grip_centre(person, t, code::RIGHT_HAND);
                        let heading = self.heading_at(person, t);
                        let across = (l - rr).normalize_or(heading * DVec3::X);
                        let r = DMat3::from_quat(glam::DQuat::from_rotation_arc(
                            heading * DVec3::X,
                            across,
                        )) * heading;
                        (r, (l + rr) / 2.0 - r * bar)
                    })
                    .collect();
                (o.kind, poses)
            }
            Placement::BetweenHands { people, grab } => {
                let who: Vec<usize> = people.iter().flatten().copied().collect();
                let r = self.heading(who[0]);
                let ObjectKind::Box { half } = o.kind else {
                    return (o.kind, vec![(DMat3::IDENTITY, DVec3::ZERO); frames]);
                };
                let right_axis = r * DVec3::X;
                let centre = |t: usize| {
                    let mut s = DVec3::ZERO;
                    let mut n = 0.0;
                    for &p in &who {
                        for h in [code::LEFT_HAND, code::RIGHT_HAND] {
                            s += self.grip_centre(p, t, h);
                            n += 1.0;
                        }
                    }
                    s / n
                };
                // Width: the box's sides (or handles) stop GRIP_GAP short of the nearest hand
                // vertex over all held frames.
                let two = people[1].is_some();
                let mut nearest = f64::INFINITY;
                let mut handle_reach = f64::INFINITY;
                let hold = grab.min(frames.saturating_sub(1))..frames;
                for t in hold.clone() {
                    let c = centre(t);
                    for &p in &who {
                        for h in [code::LEFT_HAND, code::RIGHT_HAND] {
                            handle_reach = handle_reach
                                .min((self.grip_centre(p, t, h) - c).dot(right_axis).abs());
                            nearest = self
                                .part(p, t, h)
                                .map(|v| (v - c).dot(right_axis).abs())
                                .fold(nearest, f64::min);
                        }
                    }
                }
                // The palms' nearest approach across is where the box's sides start (two
                // people's clips sway in step, so the gap hardly changes); for two people the
                // width is then refined below against the palms' true distances to the box.
                let inner = if hold.is_empty() { 0.1 } else { nearest } - GRIP_GAP;
                let mut half = half;
                // One person grips the side handles (their centres at the hands); two people
                // press their palms on the sides.
                half[0] = if two {
                    inner as f32
                } else {
                    (handle_reach - crate::objects::BOX_HANDLE_OFFSET) as f32
                }
                .max(0.05);
                if two {
                    // two people: the box spans the gap between them along the heading, its
                    // ends 3 cm past the palms' centres, so that the palms lie on its sides
                    let fwd = r * DVec3::Z;
                    let c = centre(0);
                    let mut depth: f64 = 0.0;
                    for &p in &who {
                        for h in [code::LEFT_HAND, code::RIGHT_HAND] {
                            depth = depth.max((self.centroid(p, 0, h) - c).dot(fwd).abs());
                        }
                    }
                    half[2] = half[2].max((depth + 0.03) as f32);
                    // Widen the box until the palm nearest to it over the held frames is
                    // GRIP_GAP from its surface (the nearest vertex across need not be on a side).
                    for _ in 0..8 {
                        let h = Vec3::from(half).as_dvec3();
                        let mut gap = f64::INFINITY;
                        for t in hold.clone() {
                            let c = centre(t);
                            for &p in &who {
                                for hand in [code::LEFT_HAND, code::RIGHT_HAND] {
                                    for v in self.part(p, t, hand) {
                                        let q = (r.transpose() * (v - c)).abs() - h;
                                        let outside = q.max(DVec3::ZERO).length();
                                        let inside = q.max_element().min(0.0);
                                        gap = gap.min(outside + inside);
                                    }
                                }
                            }
                        }
                        half[0] += (gap - GRIP_GAP) as f32;
                    }
                }
                if !two && grab > 0 {
                    // Picked up from the floor: the handles (at 1.5 × the half height) are at
                    // the hands when the grab starts, so the box leaves the floor without a jump.
                    half[1] = ((centre(hold.start).y / 1.5) as f32).clamp(0.05, 0.4);
                }
                let kind = ObjectKind::Box { half };
                let lift = if two { 1.0 } else { 1.5 } * half[1] as f64;
                let first = centre(hold.start);
                let poses = (0..frames)
                    .map(|t| {
                        if t < hold.start {
                            (r, DVec3::new(first.x, 0.0, first.z))
                        } else {
                            let c = centre(t);
                            (r, DVec3::new(c.x, (c.y - lift).max(0.0), c.z))
                        }
                    })
                    .collect();
                (kind, poses)
            }
            Placement::PushedBy { person } => {
                let r = self.heading(person);
                let fwd = r * DVec3::Z;
                let ObjectKind::Box { half } = o.kind else {
                    return (o.kind, vec![(DMat3::IDENTITY, DVec3::ZERO); frames]);
                };
                let poses = (0..frames)
                    .map(|t| {
                        let hands: Vec<DVec3> = self
                            .part(person, t, code::LEFT_HAND)
                            .chain(self.part(person, t, code::RIGHT_HAND))
                            .collect();
                        let reach = hands
                            .iter()
                            .map(|p| p.dot(fwd))
                            .fold(f64::NEG_INFINITY, f64::max);
                        // Across, the box keeps the hands' middle (where the palms are), not
                        // the pelvis's, which sways under them: the palms then keep their
                        // place on the box as its PAG says (relatively static).
                        let middle = hands.iter().sum::<DVec3>() / hands.len().max(1) as f64;
                        let c =
                            middle + fwd * (reach - middle.dot(fwd) + GRIP_GAP + half[2] as f64);
                        (r, DVec3::new(c.x, 0.0, c.z))
                    })
                    .collect();
                (o.kind, poses)
            }
            Placement::SeatFor { person } => {
                let last = frames.saturating_sub(1);
                let pelvis = self.people[person].motion.transl[last];
                let (_, hi) = part_bounds("seat");
                // the lowest hip or thigh vertex within 12 cm of the pelvis (horizontally)
                let low = self
                    .part(person, last, code::HIPS)
                    .chain(self.part(person, last, code::LEFT_LEG))
                    .chain(self.part(person, last, code::RIGHT_LEG))
                    .filter(|p| DVec3::new(p.x - pelvis.x, 0.0, p.z - pelvis.z).length() < 0.12)
                    .map(|p| p.y)
                    .fold(f64::INFINITY, f64::min);
                let r = self.heading(person);
                // The seat's top goes GRIP_GAP under the hips; when they are higher than the
                // seat the stool stays on the floor (a gap: 4 mm in stool-sit), when lower it
                // sinks (more than a little, and the video's floor would hide its feet).
                let t0 = DVec3::new(pelvis.x, (low - GRIP_GAP - hi.y as f64).min(0.0), pelvis.z);
                (o.kind, vec![(r, t0); frames])
            }
            Placement::UnderRightHand { person } => {
                let r = self.heading(person);
                let c = self.grip_centre(person, 0, code::RIGHT_HAND);
                // Board top where an iron standing on it has its handle's centre at the hand's
                // centre (a closed grip, the hoipage contact for a handle), at frame 0.
                let top = c.y - Self::iron_grip().y;
                let (_, hi) = part_bounds("board");
                let fwd = r * DVec3::Z;
                let at = DVec3::new(c.x, top - hi.y as f64, c.z) + fwd * 0.45;
                (o.kind, vec![(r, at); frames])
            }
            Placement::OnTopFollowingRightHand { person, board } => {
                let r = self.heading(person);
                let (board_rot, board_at) = placed[board].poses[0];
                let board_mesh = placed[board].kind.mesh();
                let top = board_mesh
                    .positions()
                    .iter()
                    .map(|p| (board_rot * p.as_dvec3() + board_at).y)
                    .fold(f64::NEG_INFINITY, f64::max);
                // On the board, the handle's centre under the hand's centre.
                let grip = r * Self::iron_grip();
                let poses = (0..frames)
                    .map(|t| {
                        let c = self.grip_centre(person, t, code::RIGHT_HAND);
                        (r, DVec3::new(c.x - grip.x, top, c.z - grip.z))
                    })
                    .collect();
                (o.kind, poses)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use body::Body;
    use geom::query::sdf::MeshSdf;
    use glam::DQuat;

    /// Every suite scene's truth keeps the people out of the objects: a closed hand around its
    /// handle and every other part outside, in every frame.
    #[test]
    fn the_truth_keeps_closed_hands_around_handles_and_people_outside_objects() {
        let body = Body::shipped();
        for name in SUITE {
            if name == "suitcase-turn-long" {
                continue; // the same as suitcase-turn, sampled finer
            }
            let spec = scene(name).unwrap();
            let posed = pose_scene(&spec, &body.model, &body.part_labels);
            for o in &posed.objects {
                let sdf = MeshSdf::new(&o.kind.mesh());
                for (t, &(r, x)) in o.poses.iter().enumerate() {
                    for p in &posed.people {
                        for (v, &l) in p.vertices[t].iter().zip(&body.part_labels) {
                            let d = sdf.signed_distance_exact(r.transpose() * (v.as_dvec3() - x));
                            if l == code::LEFT_HAND || l == code::RIGHT_HAND {
                                // a rigid handle swaying against a fist, or box-lift's
                                // handles as the fists come down on them, press the skin
                                assert!(d > -0.008, "{name} {}: frame {t} hand {d}", o.name);
                            } else {
                                // (a foot on the floor beside a box on the floor touches it)
                                assert!(d > -0.002, "{name} {}: frame {t} part {l} {d}", o.name);
                            }
                        }
                    }
                }
            }
        }
    }

    /// No suite object sinks into the floor (y = 0): the video's floor would hide what the
    /// objective takes for visible.
    #[test]
    fn no_object_goes_below_the_floor() {
        let body = Body::shipped();
        for name in SUITE {
            let spec = scene(name).unwrap();
            let posed = pose_scene(&spec, &body.model, &body.part_labels);
            for o in &posed.objects {
                let mesh = o.kind.mesh();
                let lowest = o
                    .poses
                    .iter()
                    .flat_map(|&(r, x)| {
                        mesh.positions()
                            .iter()
                            .map(move |v| (r * v.as_dvec3() + x).y)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    lowest > -0.005,
                    "{name} {}: {lowest} m below the floor",
                    o.name
                );
            }
        }
    }

    /// A gripping fist never flips between two frames: a flip turns its orientation (the hole's
    /// frame) by about 180°, an arm's swing by far less (the most: box-lift's right fist, 55°
    /// between frames 23 and 24, as the arms swing the box up).
    #[test]
    fn gripping_fists_turn_smoothly_from_frame_to_frame() {
        let body = Body::shipped();
        let mut checked = 0;
        for name in SUITE {
            let spec = scene(name).unwrap();
            let posed = pose_scene(&spec, &body.model, &body.part_labels);
            for p in &posed.people {
                for holes in &p.fist_holes {
                    for (t, pair) in holes.windows(2).enumerate() {
                        let (Some(a), Some(b)) = (pair[0], pair[1]) else {
                            continue;
                        };
                        let turn = DQuat::from_mat3(&(a.frame().transpose() * b.frame()))
                            .normalize()
                            .to_axis_angle()
                            .1
                            .to_degrees();
                        assert!(turn < 90.0, "{name}: frames {t}–{} turn {turn}°", t + 1);
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500, "{checked} frame pairs");
    }

    /// A hand holding a handle is a fist around it, within 1 cm of it in every frame; every
    /// other hand stays open.
    #[test]
    fn gripping_hands_are_closed_and_touch_their_handles() {
        let body = Body::shipped();
        let hand_vertices = |p: &ScenePerson, t: usize, l: u8| -> Vec<DVec3> {
            p.vertices[t]
                .iter()
                .zip(&body.part_labels)
                .filter(|(_, c)| **c == l)
                .map(|(v, _)| v.as_dvec3())
                .collect()
        };
        for (name, fists) in [
            ("suitcase-carry", vec![(0, code::RIGHT_HAND, 0)]),
            (
                "suitcase-umbrella",
                vec![(0, code::RIGHT_HAND, 0), (0, code::LEFT_HAND, 1)],
            ),
            (
                "dumbbell-hold",
                vec![(0, code::LEFT_HAND, 0), (0, code::RIGHT_HAND, 0)],
            ),
            ("ironing", vec![(0, code::RIGHT_HAND, 1)]),
            ("box-carry-two", vec![]),
            ("tray-carry", vec![]),
        ] {
            let spec = scene(name).unwrap();
            let posed = pose_scene(&spec, &body.model, &body.part_labels);
            for (pi, p) in posed.people.iter().enumerate() {
                for (side, hand) in [code::LEFT_HAND, code::RIGHT_HAND].into_iter().enumerate() {
                    let grip = fists.iter().find(|f| f.0 == pi && f.1 == hand);
                    assert_eq!(
                        p.fist_holes[side].is_empty(),
                        grip.is_none(),
                        "{name}: person {pi} hand {hand}"
                    );
                    let Some(&(_, _, object)) = grip else {
                        continue;
                    };
                    let o = &posed.objects[object];
                    let sdf = MeshSdf::new(&o.kind.mesh());
                    for t in 0..o.poses.len() {
                        let (r, x) = o.poses[t];
                        let gap = hand_vertices(p, t, hand)
                            .iter()
                            .map(|v| sdf.signed_distance_exact(r.transpose() * (*v - x)))
                            .fold(f64::INFINITY, f64::min);
                        assert!(
                            (-0.005..0.015).contains(&gap),
                            "{name} frame {t}: gap {gap}"
                        );
                        let hole = p.fist_holes[side][t].expect("a hole in every frame");
                        // the handle's axis runs through the fist's hole
                        let axis = r * o.kind.grip_axis().unwrap();
                        let off = hole.axis.cross(axis).length().asin().to_degrees();
                        assert!(off < 1.0, "{name} frame {t}: {off}°");
                    }
                }
            }
        }
    }
}
