//! Synthetic scenes whose true answer is known: the only honest proof, without the upstream
//! networks, that the optimiser recovers object poses (`docs/synth.md`).
//!
//! Data flows one way: a [`scenes::SceneSpec`] (people, clips, object placements, PAG edges) →
//! [`scenes::pose_scene`] (posed people, object poses in a y-up world) → [`bundle::write_bundle`]
//! (camera, simulated observations, a complete bundle with ground truth).

pub mod bundle;
pub mod grip;
pub mod objects;
pub mod raster;
pub mod scenes;

use serde::{Deserialize, Serialize};

/// How wrong the simulated upstream models are. Defaults are moderate errors of the kind MoGe
/// and SAM2 make; [`NoiseSettings::none`] gives exact observations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSettings {
    /// Depth noise: standard deviation as a fraction of the depth (MoGe-like).
    pub depth_noise: f64,
    /// Per-frame point-map scale drift: standard deviation of its log (a smooth AR(1) sequence).
    pub scale_drift: f64,
    /// Per-frame point-map offset drift, metres (smooth, per axis).
    pub offset_drift: f64,
    /// Masks grow or shrink by up to this many pixels per frame and object (SAM2-like).
    pub mask_boundary_px: usize,
    /// Probability that a mask pixel takes the part label of a random pixel up to 3 px away.
    pub part_confusion: f64,
    /// Probability that an object has no detection in a frame.
    pub missing_frames: f64,
    /// Fraction of mask pixels whose 3D point is a flying pixel at a wrong depth (±30 %) that
    /// survived the lifting filter.
    pub outliers: f64,
    /// Lifted 3D points kept per object and frame.
    pub points_per_object: usize,
    /// Per-frame point-map rotation drift, degrees (smooth, per axis; 0 by default).
    pub rotation_drift_deg: f64,
    /// Raw observations only: fraction of depth-edge pixels whose depth is smeared towards the
    /// neighbour across the edge (MoGe's flying pixels).
    pub flying_pixels: f64,
    /// The bundle's people are this much (metres) lower than the people the video shows: a
    /// tracked body (GVHMR) knows no scene and sinks into the seat it sits on or the floor it
    /// stands on (0 by default: the bundle's people are the video's).
    pub body_sink: f64,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        NoiseSettings {
            depth_noise: 0.003,
            scale_drift: 0.005,
            offset_drift: 0.005,
            mask_boundary_px: 2,
            part_confusion: 0.05,
            missing_frames: 0.04,
            outliers: 0.01,
            points_per_object: 1500,
            rotation_drift_deg: 0.0,
            flying_pixels: 0.5,
            body_sink: 0.0,
        }
    }
}

impl NoiseSettings {
    /// Exact observations: visible surfaces only, nothing else wrong.
    pub fn none() -> NoiseSettings {
        NoiseSettings {
            depth_noise: 0.0,
            scale_drift: 0.0,
            offset_drift: 0.0,
            mask_boundary_px: 0,
            part_confusion: 0.0,
            missing_frames: 0.0,
            outliers: 0.0,
            flying_pixels: 0.0,
            ..NoiseSettings::default()
        }
    }
}

/// Which form of observations a synthetic bundle carries (docs/bundle.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObservationForm {
    /// Lifted point and pixel sets per object, written directly (small and fast).
    #[default]
    Lifted,
    /// What the upstream models write: a point map and a label mask per frame, people included;
    /// `hoipage lift` and `hoipage align` turn it into the lifted form.
    Raw,
}

/// Why a synthetic bundle was not written.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// No scene of that name.
    #[error("unknown scene {name:?}; the scenes are: {}", scenes::SUITE.join(", "))]
    UnknownScene {
        /// The name asked for.
        name: String,
    },
    /// The bundle could not be written.
    #[error(transparent)]
    Bundle(#[from] ::bundle::BundleError),
}

/// Poses scene `name` and writes its bundle to the new folder `dir`; returns the manifest's
/// path.
pub fn synthesize(
    name: &str,
    dir: &std::path::Path,
    seed: u64,
    noise: &NoiseSettings,
) -> Result<std::path::PathBuf, SynthError> {
    let out = ::bundle::AtomicDir::new(dir, ::bundle::OutputKind::Bundle)?;
    synthesize_as(name, out, seed, noise, ObservationForm::Lifted, false)
}

/// [`synthesize`] into an opened bundle folder (see [`::bundle::AtomicDir::create`] for which
/// existing folders it may replace), with a choice of observation form, and the video's shaded
/// RGB frames when `video` is set (`video/frame_NNNNN.png`).
pub fn synthesize_as(
    name: &str,
    dir: ::bundle::AtomicDir,
    seed: u64,
    noise: &NoiseSettings,
    form: ObservationForm,
    video: bool,
) -> Result<std::path::PathBuf, SynthError> {
    let spec = scenes::scene(name).ok_or_else(|| SynthError::UnknownScene {
        name: name.to_string(),
    })?;
    let body = ::bundle::body::Body::shipped();
    let posed = scenes::pose_scene(&spec, &body.model, &body.part_labels);
    Ok(bundle::write_bundle(
        dir, &posed, noise, seed, &body, form, video,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body sink lowers the bundle's people by that much along the scene's up axis in every
    /// frame, and changes nothing the video shows: the observations and the truth stay.
    #[test]
    fn a_body_sink_lowers_the_bundles_people_and_nothing_else() {
        let dir = tempfile::tempdir().expect("temp dir");
        let write = |name: &str, sink: f64| {
            let noise = NoiseSettings {
                body_sink: sink,
                ..NoiseSettings::none()
            };
            synthesize("stool-sit", &dir.path().join(name), 0, &noise).expect("synth");
            dir.path().join(name)
        };
        let (exact, sunk) = (write("exact", 0.0), write("sunk", 0.025));
        let motion = |d: &std::path::Path| {
            ::bundle::body::read_motion(&d.join("humans/person_1_motion.npz")).expect("motion")
        };
        let (a, b) = (motion(&exact), motion(&sunk));
        let first = b.transl[0] - a.transl[0];
        assert!((first.length() - 0.025).abs() < 1e-9, "{first}");
        // The camera looks down at the scene, so the world's down has a positive camera y.
        assert!(first.y > 0.01, "{first}");
        for (x, y) in a.transl.iter().zip(&b.transl) {
            assert!((*y - *x - first).length() < 1e-9);
        }
        assert_eq!(a.global_orient, b.global_orient);
        for file in ["observed/stool.npz", "gt/poses.npy"] {
            let read = |d: &std::path::Path| std::fs::read(d.join(file)).expect("written");
            assert!(read(&exact) == read(&sunk), "{file} differs");
        }
    }
}
