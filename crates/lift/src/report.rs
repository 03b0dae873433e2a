//! What lifting saw, per object, part and person and frame: the counts, and the frames worth a
//! look (no detection, a mask without valid 3D points, masks that fill the image, counts far from
//! the clip's median). Written as `lift_report.json` and summarised on the terminal.

use crate::LiftSettings;
use serde::Serialize;
use std::collections::BTreeMap;

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct LiftReport {
    /// `"point_maps"` or `"depth"`.
    pub geometry: String,
    /// The settings used.
    pub settings: LiftSettings,
    /// Per frame, the fraction of pixels without valid geometry.
    pub invalid_fraction: Vec<f64>,
    /// One entry per object and person.
    pub targets: Vec<TargetReport>,
}

/// One object or person.
#[derive(Debug, Clone, Serialize)]
pub struct TargetReport {
    /// Its name.
    pub name: String,
    /// `"object"` or `"person"`.
    pub kind: String,
    /// Mask pixels per frame.
    pub mask_pixels: Vec<usize>,
    /// 3D points kept per frame.
    pub points: Vec<usize>,
    /// Mask pixels kept per frame.
    pub pixels: Vec<usize>,
    /// Points dropped as depth edges (flying pixels), all frames.
    pub edge_removed: usize,
    /// Points dropped outside the depth window around the people, all frames.
    pub window_removed: usize,
    /// Per part: 3D points kept per frame.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub parts: BTreeMap<String, Vec<usize>>,
    /// Frames with no mask.
    pub undetected_frames: Vec<usize>,
    /// Frames, with the reason, that deserve a look.
    pub suspicious: Vec<(usize, String)>,
    #[serde(skip)]
    detected: Vec<bool>,
    #[serde(skip)]
    part_detected: BTreeMap<String, Vec<bool>>,
}

impl LiftReport {
    /// An empty report.
    pub fn new(geometry: &str, settings: &LiftSettings, invalid_fraction: Vec<f64>) -> LiftReport {
        LiftReport {
            geometry: geometry.to_string(),
            settings: *settings,
            invalid_fraction,
            targets: Vec::new(),
        }
    }

    /// Every suspicious frame as one line each.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for t in &self.targets {
            for (f, why) in &t.suspicious {
                out.push(format!("{} {:?}, frame {f}: {why}", t.kind, t.name));
            }
        }
        out
    }

    /// A short table: per object and person, frames detected, median points, removals, warnings.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{:<24} {:>9} {:>10} {:>10} {:>12} {:>9}\n",
            "name", "detected", "points/fr", "edges cut", "window cut", "warnings"
        );
        for t in &self.targets {
            let frames = t.points.len();
            s.push_str(&format!(
                "{:<24} {:>4}/{:<4} {:>10} {:>10} {:>12} {:>9}\n",
                format!("{} ({})", t.name, t.kind),
                frames - t.undetected_frames.len(),
                frames,
                median(&t.points),
                t.edge_removed,
                t.window_removed,
                t.suspicious.len()
            ));
        }
        s
    }
}

fn median(v: &[usize]) -> usize {
    let mut v: Vec<usize> = v.iter().copied().filter(|&x| x > 0).collect();
    if v.is_empty() {
        return 0;
    }
    v.sort_unstable();
    v[v.len() / 2]
}

impl TargetReport {
    /// An empty entry for `frames` frames.
    pub fn new(name: &str, kind: &str, frames: usize) -> TargetReport {
        TargetReport {
            name: name.to_string(),
            kind: kind.to_string(),
            mask_pixels: vec![0; frames],
            points: vec![0; frames],
            pixels: vec![0; frames],
            edge_removed: 0,
            window_removed: 0,
            parts: BTreeMap::new(),
            undetected_frames: Vec::new(),
            suspicious: Vec::new(),
            detected: vec![false; frames],
            part_detected: BTreeMap::new(),
        }
    }

    /// Records one frame.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &mut self,
        frame: usize,
        detected: bool,
        mask_pixels: usize,
        edge_removed: usize,
        window_removed: usize,
        points: usize,
        pixels: usize,
    ) {
        self.detected[frame] = detected;
        self.mask_pixels[frame] = mask_pixels;
        self.edge_removed += edge_removed;
        self.window_removed += window_removed;
        self.points[frame] = points;
        self.pixels[frame] = pixels;
    }

    /// Records one part's kept points in one frame.
    pub fn record_part(&mut self, part: &str, frame: usize, detected: bool, points: usize) {
        let n = self.points.len();
        self.parts
            .entry(part.to_string())
            .or_insert_with(|| vec![0; n])[frame] = points;
        self.part_detected
            .entry(part.to_string())
            .or_insert_with(|| vec![false; n])[frame] = detected;
    }

    /// Derives the undetected and suspicious frames once every frame is recorded.
    pub fn finish(&mut self, image_size: [usize; 2]) {
        let image = (image_size[0] * image_size[1]) as f64;
        let med = median(&self.points) as f64;
        for f in 0..self.points.len() {
            if !self.detected[f] {
                self.undetected_frames.push(f);
                continue;
            }
            if self.points[f] == 0 {
                self.suspicious.push((
                    f,
                    format!("{} mask pixels but no valid 3D point", self.mask_pixels[f]),
                ));
            } else if med > 0.0 && (self.points[f] as f64) < 0.2 * med {
                self.suspicious.push((
                    f,
                    format!(
                        "{} points, under a fifth of the median {med}",
                        self.points[f]
                    ),
                ));
            }
            if self.mask_pixels[f] as f64 > 0.5 * image {
                self.suspicious.push((
                    f,
                    format!(
                        "the mask covers {:.0} % of the image",
                        100.0 * self.mask_pixels[f] as f64 / image
                    ),
                ));
            }
        }
        let all = self.points.len();
        for (part, det) in &self.part_detected {
            let seen = det.iter().filter(|&&d| d).count();
            let detected_object = self.detected.iter().filter(|&&d| d).count();
            if seen == 0 && detected_object > 0 {
                self.suspicious.push((
                    0,
                    format!("part {part:?} has no mask in any of the {all} frames"),
                ));
            }
        }
    }
}
