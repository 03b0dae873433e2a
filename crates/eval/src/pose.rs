//! Pose errors against ground truth, as pose benchmarks report them (docs/metrics.md, "Pose
//! errors"): rotation and translation, their symmetry-aware forms (rotation modulo symmetry,
//! ADD-S, MSSD, MSPD), ADD, the errors as fractions of the object's diameter, and pass rates.

use crate::symmetry::{self, SymmetryGenerator, SymmetryGroup};
use crate::{max, median, rotation_angle_deg};
use geom::{KdTree, PinholeCamera, Pose};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Model points the point-based errors (ADD, ADD-S, MSSD, MSPD) use: an even subset of the
/// canonical points of this size.
pub const POSE_ERROR_POINTS: usize = 500;
/// Points the object's diameter is measured over: an even subset of the canonical points.
pub const DIAMETER_POINTS: usize = 3000;
/// The (rotation °, translation cm) thresholds of the pass rates.
pub const PASS_THRESHOLDS: [(f64, f64); 3] = [(2.0, 2.0), (5.0, 5.0), (10.0, 10.0)];

/// Pose errors of one object against ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseErrors {
    /// Object name.
    pub object: String,
    /// Rotation error per frame, degrees (geodesic angle of R_trueᵀ R).
    pub rotation_deg: Vec<f64>,
    /// Angle between the true and the estimated up axis per frame, degrees (blind to turns
    /// about the up axis, which a body of revolution cannot show).
    pub tilt_deg: Vec<f64>,
    /// Translation error of the frame origin per frame, centimetres.
    pub translation_cm: Vec<f64>,
    /// Translation error of the centre of the canonical points per frame, centimetres (does
    /// not depend on where the mesh's origin is).
    pub centre_cm: Vec<f64>,
    /// Median and max of the rotation error.
    pub rotation_median_deg: f64,
    /// Max rotation error.
    pub rotation_max_deg: f64,
    /// Median tilt error.
    pub tilt_median_deg: f64,
    /// Median translation error.
    pub translation_median_cm: f64,
    /// Max translation error.
    pub translation_max_cm: f64,
    /// Median centre error.
    pub centre_median_cm: f64,
    /// The symmetries the errors below forgive, and whether the bundle declared them or they
    /// were detected from the object's points.
    pub symmetry: Vec<SymmetryGenerator>,
    /// `"declared"` or `"detected"`.
    pub symmetry_source: &'static str,
    /// Rotation error modulo the symmetries per frame, degrees.
    pub rotation_sym_deg: Vec<f64>,
    /// Its median.
    pub rotation_sym_median_deg: f64,
    /// Its max.
    pub rotation_sym_max_deg: f64,
    /// The object's diameter (largest distance between two canonical points), metres.
    pub diameter_m: f64,
    /// ADD per frame (mean distance of each model point to itself under the true pose), cm.
    pub add_cm: Vec<f64>,
    /// Its median.
    pub add_median_cm: f64,
    /// ADD-S per frame (mean closest-point distance of the posed model to the true one), cm.
    pub add_s_cm: Vec<f64>,
    /// Its median.
    pub add_s_median_cm: f64,
    /// Median ADD as a fraction of the diameter.
    pub add_median_diameters: f64,
    /// Median ADD-S as a fraction of the diameter.
    pub add_s_median_diameters: f64,
    /// Fraction of frames with ADD below 10 % of the diameter (the usual ADD-0.1d).
    pub add_01d: f64,
    /// Fraction of frames with ADD-S below 10 % of the diameter.
    pub add_s_01d: f64,
    /// MSSD per frame (largest point distance under the best symmetry, BOP), cm.
    pub mssd_cm: Vec<f64>,
    /// Its median.
    pub mssd_median_cm: f64,
    /// Its max.
    pub mssd_max_cm: f64,
    /// MSPD per frame (largest image distance under the best symmetry, BOP), pixels, with the
    /// bundle's camera of that frame.
    pub mspd_px: Vec<f64>,
    /// Its median.
    pub mspd_median_px: f64,
    /// Fraction of frames with rotation error modulo symmetry and origin translation error both
    /// within each of [`PASS_THRESHOLDS`].
    pub pass_rates: Vec<PassRate>,
}

/// The fraction of frames within a rotation and a translation threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PassRate {
    /// Rotation threshold (modulo symmetry), degrees.
    pub rotation_deg: f64,
    /// Translation threshold, centimetres.
    pub translation_cm: f64,
    /// Fraction of frames within both.
    pub fraction: f64,
}

/// The pose errors of one object with canonical `points`, canonical `up`, symmetry `group`
/// (and where it came from), posed by `poses` against `truth`, seen by `cameras` (one per
/// frame).
#[allow(clippy::too_many_arguments)]
pub fn pose_errors(
    name: &str,
    points: &[DVec3],
    up: DVec3,
    group: &SymmetryGroup,
    symmetry_source: &'static str,
    cameras: &[PinholeCamera],
    poses: &[Pose],
    truth: &[Pose],
) -> PoseErrors {
    let t_count = poses.len().min(truth.len());
    let rotation_deg: Vec<f64> = (0..t_count)
        .map(|t| rotation_angle_deg(truth[t].rotation, poses[t].rotation))
        .collect();
    let tilt_deg: Vec<f64> = (0..t_count)
        .map(|t| {
            let a = truth[t].rotation * up;
            let b = poses[t].rotation * up;
            a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
        })
        .collect();
    let translation_cm: Vec<f64> = (0..t_count)
        .map(|t| 100.0 * (truth[t].translation - poses[t].translation).length())
        .collect();
    let centre = points.iter().copied().sum::<DVec3>() / points.len().max(1) as f64;
    let centre_cm: Vec<f64> = (0..t_count)
        .map(|t| 100.0 * (truth[t].apply(centre) - poses[t].apply(centre)).length())
        .collect();
    let sample = symmetry::thin(points, POSE_ERROR_POINTS);
    let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
    let diameter_m = symmetry::diameter(&symmetry::thin(points, DIAMETER_POINTS));
    let per_frame: Vec<[f64; 5]> = (0..t_count)
        .into_par_iter()
        .map(|t| {
            let (gt, est) = (&truth[t], &poses[t]);
            [
                group.rotation_error_deg(gt.rotation, est.rotation),
                100.0 * symmetry::add(&sample, gt, est),
                100.0 * symmetry::add_s(&sample, &tree, gt, est),
                100.0 * group.mssd(&sample, gt, est),
                cameras
                    .get(t)
                    .map_or(f64::NAN, |c| group.mspd(&sample, c, gt, est)),
            ]
        })
        .collect();
    let column = |k: usize| -> Vec<f64> { per_frame.iter().map(|x| x[k]).collect() };
    let (rotation_sym_deg, add_cm, add_s_cm, mssd_cm, mspd_px) =
        (column(0), column(1), column(2), column(3), column(4));
    let frames = t_count.max(1) as f64;
    let below =
        |v: &[f64], limit_cm: f64| v.iter().filter(|&&x| x < limit_cm).count() as f64 / frames;
    let pass_rates = PASS_THRESHOLDS
        .iter()
        .map(|&(r, tr)| PassRate {
            rotation_deg: r,
            translation_cm: tr,
            fraction: (0..t_count)
                .filter(|&t| rotation_sym_deg[t] <= r && translation_cm[t] <= tr)
                .count() as f64
                / frames,
        })
        .collect();
    PoseErrors {
        object: name.to_string(),
        rotation_median_deg: median(&rotation_deg),
        rotation_max_deg: max(&rotation_deg),
        tilt_median_deg: median(&tilt_deg),
        translation_median_cm: median(&translation_cm),
        translation_max_cm: max(&translation_cm),
        centre_median_cm: median(&centre_cm),
        symmetry: group.generators.clone(),
        symmetry_source,
        rotation_sym_median_deg: median(&rotation_sym_deg),
        rotation_sym_max_deg: max(&rotation_sym_deg),
        diameter_m,
        add_median_cm: median(&add_cm),
        add_s_median_cm: median(&add_s_cm),
        add_median_diameters: median(&add_cm) / (100.0 * diameter_m),
        add_s_median_diameters: median(&add_s_cm) / (100.0 * diameter_m),
        add_01d: below(&add_cm, 10.0 * diameter_m),
        add_s_01d: below(&add_s_cm, 10.0 * diameter_m),
        mssd_median_cm: median(&mssd_cm),
        mssd_max_cm: max(&mssd_cm),
        mspd_median_px: median(&mspd_px),
        pass_rates,
        rotation_deg,
        tilt_deg,
        translation_cm,
        centre_cm,
        rotation_sym_deg,
        add_cm,
        add_s_cm,
        mssd_cm,
        mspd_px,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat3, Vec3};

    /// A 640 × 480 camera with a 500 px focal length.
    fn camera() -> PinholeCamera {
        PinholeCamera {
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
        }
    }

    fn box_points() -> Vec<DVec3> {
        let mesh = geom::shapes::box_mesh(Vec3::ZERO, Vec3::new(0.3, 0.2, 0.1), 6);
        geom::sample_surface_even(&mesh, 2000, 1)
            .iter()
            .map(|p| p.position.as_dvec3())
            .collect()
    }

    #[test]
    fn a_known_offset_gives_the_errors_by_hand() {
        let points = box_points();
        let truth = vec![
            Pose {
                rotation: DMat3::IDENTITY,
                translation: DVec3::new(0.0, 0.0, 2.0),
            };
            4
        ];
        // Frames 0-1 exact; frame 2 moved 3 cm along x; frame 3 turned 7° about y.
        let mut poses = truth.clone();
        poses[2].translation.x += 0.03;
        poses[3].rotation = DMat3::from_rotation_y(7f64.to_radians());
        let camera = camera();
        let e = pose_errors(
            "box",
            &points,
            DVec3::Y,
            &SymmetryGroup::trivial(),
            "declared",
            &[camera; 4],
            &poses,
            &truth,
        );
        assert_eq!(e.rotation_deg[..3], [0.0, 0.0, 0.0]);
        assert!((e.rotation_deg[3] - 7.0).abs() < 1e-9);
        assert!((e.translation_cm[2] - 3.0).abs() < 1e-9);
        // A pure translation moves every point (and the centre) by it: ADD = MSSD = 3 cm.
        assert!((e.add_cm[2] - 3.0).abs() < 1e-9);
        assert!((e.mssd_cm[2] - 3.0).abs() < 1e-9);
        assert!((e.centre_cm[2] - 3.0).abs() < 1e-9);
        // At 2 m a 3 cm shift along x is 500 · 0.03 / z px for points at depth z.
        let nearest_z = points
            .iter()
            .map(|p| p.z + 2.0)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (e.mspd_px[2] - 500.0 * 0.03 / nearest_z).abs() < 1e-6,
            "{}",
            e.mspd_px[2]
        );
        // The diameter of a 0.6 × 0.4 × 0.2 box is its space diagonal (up to sampling).
        let diagonal = DVec3::new(0.6, 0.4, 0.2).length();
        assert!(e.diameter_m <= diagonal + 1e-9 && e.diameter_m > diagonal - 0.02);
        // Pass rates: frames 0-1 pass everything; frame 2 (3 cm) passes 5/5 and 10/10; frame 3
        // (7°) passes only 10/10.
        let fractions: Vec<f64> = e.pass_rates.iter().map(|p| p.fraction).collect();
        assert_eq!(fractions, vec![0.5, 0.75, 1.0]);
        // ADD-S never exceeds ADD.
        for t in 0..4 {
            assert!(e.add_s_cm[t] <= e.add_cm[t] + 1e-9);
        }
    }

    #[test]
    fn a_symmetric_flip_is_forgiven_by_mssd_and_mspd_but_not_by_add() {
        let points = box_points();
        let group = SymmetryGroup::from_generators(&[SymmetryGenerator::Discrete {
            axis: [0.0, 1.0, 0.0],
            fold: 2,
        }])
        .unwrap();
        let truth = vec![Pose {
            rotation: DMat3::IDENTITY,
            translation: DVec3::new(0.1, 0.0, 2.0),
        }];
        let poses = vec![Pose {
            rotation: DMat3::from_rotation_y(std::f64::consts::PI),
            ..truth[0]
        }];
        let camera = camera();
        let e = pose_errors(
            "box",
            &points,
            DVec3::Y,
            &group,
            "detected",
            &[camera],
            &poses,
            &truth,
        );
        assert!(e.rotation_sym_deg[0] < 1e-6);
        assert!(
            e.mssd_cm[0] < 1e-6 && e.mspd_px[0] < 1e-6,
            "{} {}",
            e.mssd_cm[0],
            e.mspd_px[0]
        );
        assert!(e.add_cm[0] > 10.0, "{}", e.add_cm[0]);
    }
}
