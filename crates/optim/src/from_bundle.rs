//! The optimisation problem of a loaded bundle: the one place where files become the solver's
//! input (files → `bundle` → here → [`Problem`] → solver), so that the file formats know nothing
//! of the solver.

use crate::problem::{ContactEdge, ContactOther, HumanTrack, IndexSettings, ObjectModel, Problem};
use crate::solver::{InitialRotations, UprightFrame};
use bundle::{BundleError, InitialCandidates, LoadedBundle};

/// The optimisation problem of a loaded bundle: each object's model and observations, each
/// person's track, and the PAG's contact edges by object and person index. Errors name the
/// bundle's `scene.json` and the entry.
pub fn problem(bundle: &LoadedBundle, index: IndexSettings) -> Result<Problem, BundleError> {
    let mp = bundle.dir.join("scene.json");
    let objects = bundle
        .objects
        .iter()
        .map(|o| {
            let flags = bundle
                .pag
                .objects
                .iter()
                .find(|p| p.name == o.name)
                .expect("matched at load");
            ObjectModel::new(
                o.name.clone(),
                o.parts.clone(),
                o.points.clone(),
                o.point_part.clone(),
                o.sdf.clone(),
                flags.is_translational,
                flags.is_rotational,
                o.frames.clone(),
                index,
            )
            .map_err(|e| {
                BundleError::new(&mp, Some(format!("objects \"{}\"", o.name)), e.to_string())
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let humans = bundle
        .humans
        .iter()
        .map(|h| {
            HumanTrack::new(
                h.name.clone(),
                h.vertices.clone(),
                h.vertex_count,
                h.part_labels.clone(),
            )
            .map_err(|e| {
                BundleError::new(&mp, Some(format!("humans \"{}\"", h.name)), e.to_string())
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let object_index = |name: &str| {
        bundle
            .objects
            .iter()
            .position(|o| o.name == name)
            .expect("matched at load")
    };
    let human_index = |name: &str| {
        bundle
            .humans
            .iter()
            .position(|h| h.name == name)
            .expect("matched at load")
    };
    let edges = bundle
        .pag
        .edges
        .iter()
        .map(|e| ContactEdge {
            object: object_index(&bundle.pag.objects[e.object_part.object].name),
            part: e.object_part.part,
            other: match e.other {
                pag::ContactTarget::Body(b) => ContactOther::Body {
                    human: human_index(&bundle.pag.people[b.person].name),
                    part: b.part,
                },
                pag::ContactTarget::ObjectPart(p) => ContactOther::ObjectPart {
                    object: object_index(&bundle.pag.objects[p.object].name),
                    part: p.part,
                },
            },
            is_continuous: e.is_continuous,
            is_rel_static: e.is_rel_static,
        })
        .collect();
    let problem = Problem {
        frame_count: bundle.manifest.frame_count,
        cameras: bundle.cameras.clone(),
        alignment: bundle.alignment.clone(),
        objects,
        humans,
        edges,
        image_size: Some(bundle.manifest.image_size),
        silhouettes: Default::default(),
    };
    problem
        .validate()
        .map_err(|e| BundleError::new(&mp, None, e.to_string()))?;
    Ok(problem)
}

/// The restarts' initial rotations: the bundle's `init` (yaws about the world up, or whole
/// rotations), or `default_yaws` for every object.
pub fn initial_rotations(
    bundle: &LoadedBundle,
    default_yaws: &[f64],
) -> Result<InitialRotations, BundleError> {
    Ok(match bundle.initial_candidates(default_yaws)? {
        InitialCandidates::Rotations(rotations) => InitialRotations { rotations },
        InitialCandidates::Yaws(yaws) => {
            let frames: Vec<UprightFrame> = bundle
                .objects
                .iter()
                .map(|o| UprightFrame {
                    up: o.up,
                    forward: o.forward,
                })
                .collect();
            InitialRotations::from_yaws(&yaws, &frames, UprightFrame::OPENCV_WORLD)
        }
    })
}
