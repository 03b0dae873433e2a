//! Small random problems and a finite-difference checker for the terms' gradients.

use crate::problem::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectFrame, ObjectModel, Problem,
    Similarity,
};
use crate::settings::ObjectiveSettings;
use crate::so3::{Pose, exp};
use crate::state::{ObservationCorrection, ObservationCorrections, PoseGradient, Poses};
use crate::terms::{Context, Term};
use geom::shapes::box_mesh;
use geom::{DistanceGrid, MeshSdf, PinholeCamera, Rng};
use glam::{DVec2, DVec3, Vec3};
use pag::BodyPart;

/// A random scene: `objects` small boxes with 2 parts each, one person of random blobs, noisy
/// observations of slightly different poses, and edges of every kind.
pub fn random_problem(
    seed: u64,
    objects: usize,
    frames: usize,
    settings: IndexSettings,
) -> (Problem, Poses) {
    let mut r = Rng::new(seed);
    let u = |r: &mut Rng, s: f64| DVec3::new(r.uniform(-s, s), r.uniform(-s, s), r.uniform(-s, s));
    let cam = PinholeCamera {
        fx: 500.0,
        fy: 500.0,
        cx: 160.0,
        cy: 120.0,
    };
    let mut models = Vec::new();
    let mut poses = Vec::new();
    for o in 0..objects {
        let half = Vec3::new(0.15, 0.1, 0.08);
        let mesh = box_mesh(Vec3::ZERO, half, 2);
        let sdf = MeshSdf::new(&mesh);
        let (grid, _) = DistanceGrid::signed_from_mesh(
            &sdf,
            DVec3::splat(-0.3),
            DVec3::splat(0.3),
            [16, 16, 16],
        )
        .unwrap();
        let points: Vec<DVec3> = (0..120)
            .map(|_| u(&mut r, 0.15) * DVec3::new(1.0, 0.66, 0.5))
            .collect();
        let point_part: Vec<i32> = points
            .iter()
            .map(|p| {
                if p.x > 0.05 {
                    1
                } else if p.x < -0.12 {
                    -1
                } else {
                    0
                }
            })
            .collect();
        let truth: Vec<Pose> = (0..frames)
            .map(|t| Pose {
                rotation: exp(DVec3::new(0.1 * t as f64, 0.3, -0.2 + o as f64)),
                translation: DVec3::new(0.3 * o as f64 - 0.2, 0.05 * t as f64, 2.0),
            })
            .collect();
        let frames_obs: Vec<ObjectFrame> = truth
            .iter()
            .map(|p| {
                let idx: Vec<usize> = (0..25).map(|_| r.below(points.len())).collect();
                let pts: Vec<DVec3> = idx
                    .iter()
                    .map(|&i| p.apply(points[i]) + u(&mut r, 0.01))
                    .collect();
                let parts: Vec<i32> = idx.iter().map(|&i| point_part[i]).collect();
                let pix: Vec<DVec2> = pts
                    .iter()
                    .map(|y| {
                        (cam.project(*y).unwrap()
                            + DVec2::new(r.uniform(-3.0, 3.0), r.uniform(-3.0, 3.0)))
                        .round()
                    })
                    .collect();
                ObjectFrame::from_labelled(2, &pts, &parts, &pix, &parts)
            })
            .collect();
        models.push(
            ObjectModel::new(
                format!("box{o}"),
                vec!["a".into(), "b".into()],
                points,
                point_part,
                grid,
                o % 2 == 0,
                o % 2 == 1,
                frames_obs,
                settings,
            )
            .unwrap(),
        );
        poses.push(
            truth
                .iter()
                .map(|p| p.retract(u(&mut r, 0.2), u(&mut r, 0.05)))
                .collect(),
        );
    }
    // A person: 4 blobs per part for hands, one for others, near the first object.
    let mut labels = Vec::new();
    let mut rest = Vec::new();
    for part in [
        BodyPart::LeftHand,
        BodyPart::RightHand,
        BodyPart::Hips,
        BodyPart::Head,
    ] {
        for _ in 0..30 {
            labels.push(part.code());
            rest.push(
                u(&mut r, 0.1)
                    + DVec3::new(
                        if part == BodyPart::LeftHand {
                            -0.2
                        } else {
                            0.2
                        },
                        0.0,
                        2.0,
                    ),
            );
        }
    }
    let vertices: Vec<DVec3> = (0..frames)
        .flat_map(|t| {
            rest.iter()
                .map(move |v| *v + DVec3::new(0.0, 0.04 * t as f64, 0.0))
                .collect::<Vec<_>>()
        })
        .collect();
    let human = HumanTrack::new("person 1".into(), vertices, rest.len(), labels).unwrap();
    let mut edges = vec![
        ContactEdge {
            object: 0,
            part: 1,
            other: ContactOther::Body {
                human: 0,
                part: BodyPart::RightHand,
            },
            is_continuous: true,
            is_rel_static: true,
        },
        ContactEdge {
            object: 0,
            part: 0,
            other: ContactOther::Body {
                human: 0,
                part: BodyPart::LeftHand,
            },
            is_continuous: false,
            is_rel_static: false,
        },
        ContactEdge {
            object: 0,
            part: 0,
            other: ContactOther::Body {
                human: 0,
                part: BodyPart::Hips,
            },
            is_continuous: true,
            is_rel_static: false,
        },
    ];
    if objects > 1 {
        edges.push(ContactEdge {
            object: 1,
            part: 0,
            other: ContactOther::ObjectPart { object: 0, part: 1 },
            is_continuous: true,
            is_rel_static: false,
        });
        edges.push(ContactEdge {
            object: 0,
            part: 0,
            other: ContactOther::ObjectPart { object: 1, part: 1 },
            is_continuous: false,
            is_rel_static: true,
        });
    }
    let alignment = (0..frames)
        .map(|t| Similarity {
            scale: 1.0 + 0.01 * t as f64,
            rotation: exp(DVec3::new(0.0, 0.02, 0.0)),
            translation: DVec3::new(0.01, 0.0, 0.0),
        })
        .collect();
    let problem = Problem {
        frame_count: frames,
        cameras: vec![cam; frames],
        alignment,
        objects: models,
        humans: vec![human],
        edges,
        image_size: None,
        silhouettes: Default::default(),
    };
    problem.validate().unwrap();
    (problem, poses)
}

/// A term's value at `poses` and the points as observed (its gradient discarded).
pub fn term_value(
    term: &dyn Term,
    problem: &Problem,
    poses: &Poses,
    settings: &ObjectiveSettings,
) -> f64 {
    term_value_and_gradient(term, problem, poses, None, settings).0
}

/// Observation corrections for the checks: scales of a few per cent and offsets of a few
/// millimetres, different for every object and frame.
pub fn test_corrections(poses: &Poses) -> ObservationCorrections {
    poses
        .iter()
        .enumerate()
        .map(|(o, p)| {
            (0..p.len())
                .map(|t| {
                    let phase = 1.3 * o as f64 + 0.7 * t as f64;
                    ObservationCorrection {
                        log_scale: 0.03 * (phase + 0.2).sin(),
                        offset: DVec3::new(
                            (phase + 0.5).sin(),
                            (1.7 * phase).cos(),
                            (0.6 * phase - 0.4).sin(),
                        ) * 0.004,
                    }
                })
                .collect()
        })
        .collect()
}

/// A term's value and gradient at `poses` and `scales`, without a contact cache.
fn term_value_and_gradient(
    term: &dyn Term,
    problem: &Problem,
    poses: &Poses,
    corrections: Option<&ObservationCorrections>,
    settings: &ObjectiveSettings,
) -> (f64, PoseGradient) {
    let ctx = Context {
        problem,
        poses,
        settings,
        contact_cache: None,
        observation: corrections.map(|s| s.as_slice()),
    };
    let mut grad = PoseGradient::zeros_like(poses);
    let value = term.evaluate(&ctx, 1.0, &mut grad);
    (value, grad)
}

/// Compares a term's analytic gradient with central differences in every pose coordinate (the
/// points as observed) and every observation scale and offset (at [`test_corrections`]);
/// returns the term's value at those corrections and the worst relative error (relative to the
/// gradient's largest entry).
pub fn finite_difference_error(
    term: &dyn Term,
    problem: &Problem,
    poses: &Poses,
    settings: &ObjectiveSettings,
    h: f64,
) -> (f64, f64) {
    let corrections = test_corrections(poses);
    let (_, grad) = term_value_and_gradient(term, problem, poses, None, settings);
    let (value, corrected_grad) =
        term_value_and_gradient(term, problem, poses, Some(&corrections), settings);
    let scale = grad
        .rotation
        .iter()
        .chain(&grad.translation)
        .flatten()
        .map(|v| v.abs().max_element())
        .chain(
            corrected_grad
                .observation
                .iter()
                .flatten()
                .map(|c| c.log_scale.abs().max(c.offset.abs().max_element())),
        )
        .fold(0.0, f64::max)
        .max(1e-12);
    let eval = |p: &Poses, s: Option<&ObservationCorrections>| {
        term_value_and_gradient(term, problem, p, s, settings).0
    };
    let mut worst = 0.0f64;
    for o in 0..poses.len() {
        for t in 0..poses[o].len() {
            for k in 0..6 {
                let mut e = DVec3::ZERO;
                e[k % 3] = h;
                let step = |sign: f64| {
                    let mut p = poses.clone();
                    p[o][t] = if k < 3 {
                        p[o][t].retract(e * sign, DVec3::ZERO)
                    } else {
                        p[o][t].retract(DVec3::ZERO, e * sign)
                    };
                    p
                };
                let fd = (eval(&step(1.0), None) - eval(&step(-1.0), None)) / (2.0 * h);
                let an = if k < 3 {
                    grad.rotation[o][t][k]
                } else {
                    grad.translation[o][t][k - 3]
                };
                worst = worst.max((fd - an).abs() / scale);
            }
            // A step in σ moves a point 2 m away by 2h, ten times what a rotation step moves
            // these 15 cm boxes' points: a tenth of the step keeps both as far from a kink of
            // the interpolated grids.
            // The offsets take the same tenth: a millimetre-scale offset moves every point, and
            // the smaller step keeps clear of the grids' cell faces (checked: h itself meets one
            // in some frames).
            let hs = h / 10.0;
            for k in 0..4 {
                let moved = |sign: f64| {
                    let mut c = corrections.clone();
                    match k {
                        0 => c[o][t].log_scale += sign * hs,
                        _ => c[o][t].offset[k - 1] += sign * hs,
                    }
                    c
                };
                let fd =
                    (eval(poses, Some(&moved(1.0))) - eval(poses, Some(&moved(-1.0)))) / (2.0 * hs);
                let an = match k {
                    0 => corrected_grad.observation[o][t].log_scale,
                    _ => corrected_grad.observation[o][t].offset[k - 1],
                };
                worst = worst.max((fd - an).abs() / scale);
            }
        }
    }
    (value, worst)
}
