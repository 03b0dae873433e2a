//! Pose files: (O,T,4,4) world-from-object poses (ground truth, results) and the restarts'
//! initial rotation candidates.

use super::arrays::{BundleFiles, floats, mat4, rotation_tolerance, shaped};
use super::{BundleError, LoadedBundle};
use crate::axes::Axes;
use crate::manifest::{InitSpec, YawSpec};
use geom::{Pose, Poses};
use glam::{DMat3, DVec3};

/// Where the restarts start, as the bundle's `init` gives it (internal frame).
#[derive(Debug, Clone, PartialEq)]
pub enum InitialCandidates {
    /// `yaws[k][object]`, degrees about the world up from the object's up-aligned rest.
    Yaws(Vec<Vec<f64>>),
    /// `rotations[k][object]`, whole rotations.
    Rotations(Vec<Vec<DMat3>>),
}

impl LoadedBundle {
    /// The restarts' initial rotation candidates: the bundle's `init`, or `default_yaws` for
    /// every object.
    pub fn initial_candidates(
        &self,
        default_yaws: &[f64],
    ) -> Result<InitialCandidates, BundleError> {
        let mp = self.dir.join("scene.json");
        let files = BundleFiles::on_disk(&self.dir);
        let per_object = |yaws: &[f64]| -> Vec<Vec<f64>> {
            (0..yaws.len())
                .map(|k| vec![yaws[k]; self.objects.len()])
                .collect()
        };
        let yaws = match self.manifest.init.as_ref() {
            None => per_object(default_yaws),
            Some(InitSpec {
                rotations: Some(rel),
                ..
            }) => {
                let (p, a) = files.array(rel)?;
                shaped(&p, &a, &[None, Some(self.objects.len()), Some(3), Some(3)])?;
                let v = floats(&p, &a)?;
                let k = a.shape[0];
                if k == 0 {
                    return Err(BundleError::new(
                        &p,
                        None,
                        "holds 0 candidates (K = 0); expected at least one (K,O,3,3) rotation set",
                    ));
                }
                for c in 0..k {
                    for o in 0..self.objects.len() {
                        let m = &v[(c * self.objects.len() + o) * 9..][..9];
                        crate::check::check_rotation(m, rotation_tolerance(&a)).map_err(|e| {
                            BundleError::new(&p, Some(format!("candidate {c}, object {o}")), e)
                        })?;
                    }
                }
                let rotations = (0..k)
                    .map(|c| {
                        (0..self.objects.len())
                            .map(|o| {
                                let m = &v[(c * self.objects.len() + o) * 9..][..9];
                                let r = DMat3::from_cols(
                                    DVec3::new(m[0], m[3], m[6]),
                                    DVec3::new(m[1], m[4], m[7]),
                                    DVec3::new(m[2], m[5], m[8]),
                                );
                                self.axes.rotation_in(r)
                            })
                            .collect()
                    })
                    .collect();
                return Ok(InitialCandidates::Rotations(rotations));
            }
            Some(InitSpec {
                yaw_deg: Some(YawSpec::All(list)),
                ..
            }) => per_object(list),
            Some(InitSpec {
                yaw_deg: Some(YawSpec::PerObject(map)),
                ..
            }) => {
                let lists: Vec<&Vec<f64>> = self
                    .objects
                    .iter()
                    .map(|o| {
                        map.get(&o.name).ok_or_else(|| {
                            BundleError::new(
                                &mp,
                                Some("init.yaw_deg".into()),
                                format!("no yaw list for object {:?}", o.name),
                            )
                        })
                    })
                    .collect::<Result<_, _>>()?;
                let k = lists.first().map_or(0, |l| l.len());
                if lists.iter().any(|l| l.len() != k) {
                    return Err(BundleError::new(
                        &mp,
                        Some("init.yaw_deg".into()),
                        "the per-object yaw lists have different lengths; restart k uses entry k of each",
                    ));
                }
                (0..k)
                    .map(|c| lists.iter().map(|l| l[c]).collect())
                    .collect()
            }
            Some(_) => per_object(default_yaws),
        };
        if yaws.is_empty() {
            return Err(BundleError::new(
                &mp,
                Some("init".into()),
                "no initial rotation candidates",
            ));
        }
        Ok(InitialCandidates::Yaws(yaws))
    }
}

/// Reads (O,T,4,4) world-from-object poses in declared axes into the internal frame.
pub fn read_poses(
    files: BundleFiles,
    rel: &str,
    objects: usize,
    t: usize,
    axes: &Axes,
) -> Result<Poses, BundleError> {
    let (p, a) = files.array(rel)?;
    shaped(&p, &a, &[Some(objects), Some(t), Some(4), Some(4)])?;
    let v = floats(&p, &a)?;
    let tolerance = rotation_tolerance(&a);
    (0..objects)
        .map(|o| {
            (0..t)
                .map(|f| {
                    let at = format!("object {o}, frame {f}");
                    rigid_pose(&p, at, &v[(o * t + f) * 16..][..16], tolerance, axes)
                })
                .collect()
        })
        .collect()
}

/// The row-major 4×4 `m` as a pose in the internal frame, checked rigid: bottom row
/// `0 0 0 1`, rotation orthonormal within `tolerance`. Errors name `path` and `at`.
pub(crate) fn rigid_pose(
    path: &std::path::Path,
    at: String,
    m: &[f64],
    tolerance: f64,
    axes: &Axes,
) -> Result<Pose, BundleError> {
    if m[12..16] != [0.0, 0.0, 0.0, 1.0] {
        return Err(BundleError::new(
            path,
            Some(at),
            format!(
                "bottom row is {:?}; expected [0, 0, 0, 1] (a rigid 4×4 pose)",
                &m[12..16]
            ),
        ));
    }
    let r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
    crate::check::check_rotation(&r, tolerance)
        .map_err(|e| BundleError::new(path, Some(at), format!("rotation {e}")))?;
    let (rotation, translation) = mat4(m);
    Ok(Pose {
        rotation: axes.rotation_in(rotation),
        translation: axes.point_in(translation),
    })
}
