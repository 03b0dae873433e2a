//! `hoipage lift`: from raw per-frame observations (point maps or depth maps, and masks) to the
//! lifted per-object, per-part and per-person point and pixel sets that the objective and the
//! point-map alignment read (docs/lift.md, docs/bundle.md §6; HOI-PAGE §3.2, docs/reference.md §7).
//!
//! Data flow: manifest → per frame ([`images`]: geometry and masks → [`filter`]: erosion,
//! flying-pixel removal) → across frames (depth window around the people, point budget) →
//! [`Lifted`] (one `.npz` per object and person, plus a [`LiftReport`]).

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod filter;
pub mod images;
pub mod report;

use bundle::axes::Axes;
use bundle::manifest::{LiftedHumanSpec, LiftedObjectSpec, Manifest};
use bundle::npy::NpzWriter;
use filter::{DepthWindow, depth_edges, erode, even_subset};
use glam::DVec3;
use images::{FrameGeometry, frame_path, read_depth, read_mask, read_point_map, read_values};
use rayon::prelude::*;
pub use report::{LiftReport, TargetReport};
use std::path::{Path, PathBuf};

/// A problem with raw observations, naming the file and, where there is one, the frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", file.display(), frame.map(|f| format!(" (frame {f})")).unwrap_or_default())]
pub struct LiftError {
    /// The file.
    pub file: PathBuf,
    /// The frame, for per-frame files.
    pub frame: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl LiftError {
    /// An error in one frame's file.
    pub fn frame(file: &Path, frame: usize, message: impl Into<String>) -> LiftError {
        LiftError {
            file: file.to_path_buf(),
            frame: Some(frame),
            message: message.into(),
        }
    }

    /// An error in a file as a whole (usually the manifest).
    pub fn file(file: &Path, message: impl Into<String>) -> LiftError {
        LiftError {
            file: file.to_path_buf(),
            frame: None,
            message: message.into(),
        }
    }
}

impl From<bundle::BundleError> for LiftError {
    fn from(e: bundle::BundleError) -> Self {
        let message = match e.key {
            Some(k) => format!("({k}) {}", e.message),
            None => e.message,
        };
        LiftError {
            file: e.file,
            frame: None,
            message,
        }
    }
}

/// How raw observations are lifted. Defaults follow the reference where it has a value.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LiftSettings {
    /// 3D points kept per object, part and person and frame (even subsampling); 0 keeps all.
    /// The reference keeps all; 1,500 is what the objective needs (docs/lift.md).
    pub point_budget: usize,
    /// Mask pixels kept per object, part and person and frame; 0 keeps all (the reference).
    pub pixel_budget: usize,
    /// Relative depth span of a 3×3 window above which a pixel is a depth edge (reference 0.02).
    pub edge_rtol: f64,
    /// Erode masks by a 3×3 square once before taking 3D points (reference: yes).
    pub erode: bool,
    /// A part whose eroded mask keeps fewer pixels uses its un-eroded mask (reference 30).
    pub min_part_pixels: usize,
    /// Object points outside `z_people ± factor·½·extent` are dropped (reference 0.8); 0 = off.
    pub depth_window: f64,
}

impl Default for LiftSettings {
    fn default() -> Self {
        LiftSettings {
            point_budget: 1500,
            pixel_budget: 0,
            edge_rtol: 0.02,
            erode: true,
            min_part_pixels: 30,
            depth_window: 0.8,
        }
    }
}

/// One lifted file, ready to be written at `path` (relative to the bundle).
#[derive(Debug, Clone)]
pub struct LiftedFile {
    /// The object or person name.
    pub name: String,
    /// Where it goes, relative to the bundle folder.
    pub path: String,
    /// Part names the labels index (objects only).
    pub parts: Vec<String>,
    /// The arrays.
    pub npz: NpzWriter,
}

/// Lifted observations of every object and person, and what lifting saw.
#[derive(Debug, Clone)]
pub struct Lifted {
    /// One file per object, manifest order.
    pub objects: Vec<LiftedFile>,
    /// One file per person with masks, manifest order.
    pub humans: Vec<LiftedFile>,
    /// Per-frame counts and warnings.
    pub report: LiftReport,
}

impl Lifted {
    /// Points the manifest's lifted observations at these files (raw entries stay).
    pub fn apply_to(&self, manifest: &mut Manifest) {
        manifest.observations.objects = self
            .objects
            .iter()
            .map(|f| {
                (
                    f.name.clone(),
                    LiftedObjectSpec {
                        path: f.path.clone(),
                        parts: f.parts.clone(),
                    },
                )
            })
            .collect();
        manifest.observations.humans = self
            .humans
            .iter()
            .map(|f| {
                (
                    f.name.clone(),
                    LiftedHumanSpec {
                        path: f.path.clone(),
                    },
                )
            })
            .collect();
    }

    /// The files as bytes by relative path, for loading without writing them.
    pub fn in_memory(&self) -> bundle::InMemoryFiles {
        self.objects
            .iter()
            .chain(&self.humans)
            .map(|f| (f.path.clone(), f.npz.finish()))
            .collect()
    }
}

/// Where each kind of mask of a frame comes from, resolved against the PAG.
struct MaskSources {
    /// Per object: template (per-file masks) or label values.
    objects: Vec<Source>,
    /// Per object, per PAG part.
    parts: Vec<Vec<Source>>,
    /// Per person.
    humans: Vec<Source>,
    /// Label-mask template, when label masks are used.
    label_path: Option<String>,
}

#[derive(Clone)]
enum Source {
    None,
    File(String),
    Labels(Vec<u16>),
}

/// One frame's masks, `None` where there is no detection.
struct FrameMasks {
    objects: Vec<Option<Vec<bool>>>,
    parts: Vec<Vec<Option<Vec<bool>>>>,
    humans: Vec<Option<Vec<bool>>>,
}

/// A frame's candidate sets before the depth window and the budget: (pixel index, point).
#[derive(Default)]
struct Candidates {
    points: Vec<(usize, DVec3)>,
    pixels: Vec<usize>,
    mask_pixels: usize,
    edge_removed: usize,
    detected: bool,
}

struct FrameResult {
    humans: Vec<Candidates>,
    objects: Vec<Candidates>,
    parts: Vec<Vec<Candidates>>,
    invalid_fraction: f64,
}

/// Lifts the raw observations of the bundle at `dir` (manifest already read). `progress` is
/// called once per finished frame.
pub fn lift(
    dir: &Path,
    manifest_path: &Path,
    manifest: &Manifest,
    settings: &LiftSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<Lifted, LiftError> {
    let m = manifest;
    let mp = manifest_path;
    bundle::check::check_manifest(mp, m)?;
    bundle::check::check_names(mp, m)?;
    let t = m.frame_count;
    let size = [m.image_size[0] as usize, m.image_size[1] as usize];
    let axes = Axes::from_spec(&m.axes).map_err(|e| LiftError::file(mp, format!("(axes) {e}")))?;
    let pag_path = dir.join(&m.pag);
    let pag = bundle::read_pag(&pag_path).map_err(|e| LiftError::file(&pag_path, e.message))?;
    let objects: Vec<(String, Vec<String>)> = m
        .objects
        .iter()
        .map(|o| {
            let parts = pag
                .objects
                .iter()
                .find(|p| p.name == o.name)
                .map(|p| p.parts.clone())
                .unwrap_or_default();
            (o.name.clone(), parts)
        })
        .collect();
    let people: Vec<String> = m.humans.iter().map(|h| h.name.clone()).collect();
    let sources = mask_sources(mp, m, &objects, &people)?;
    let cameras = if m.observations.depth.is_some() {
        Some(bundle::load::load_cameras(
            bundle::BundleFiles::on_disk(dir),
            mp,
            m,
            t,
        )?)
    } else {
        None
    };
    let geometry_source = match (&m.observations.point_maps, &m.observations.depth) {
        (Some(p), _) => Geometry::PointMaps(p.path.clone()),
        (None, Some(d)) => Geometry::Depth(d.path.clone(), d.format.clone()),
        (None, None) => {
            return Err(LiftError::file(
                mp,
                "(observations) neither point_maps nor depth is given; lifting needs one of them",
            ));
        }
    };

    // Every frame in parallel; the first failing frame's error is the one reported, so the
    // message does not depend on which thread finished first.
    let frames: Vec<Result<FrameResult, LiftError>> = (0..t)
        .into_par_iter()
        .map(|f| {
            let geometry = match &geometry_source {
                Geometry::PointMaps(tpl) => read_point_map(&frame_path(dir, tpl, f), f, size)?,
                Geometry::Depth(tpl, format) => {
                    let cams = cameras.as_ref().expect("read above for depth");
                    read_depth(&frame_path(dir, tpl, f), f, format, size, &cams[f])?
                }
            };
            let valid = geometry.points.iter().filter(|p| p.is_some()).count();
            if valid == 0 {
                let file = match &geometry_source {
                    Geometry::PointMaps(tpl) | Geometry::Depth(tpl, _) => frame_path(dir, tpl, f),
                };
                return Err(LiftError::frame(
                    &file,
                    f,
                    "has no valid pixel (all non-finite, zero or behind the camera)",
                ));
            }
            let masks = read_frame_masks(dir, &sources, f, size)?;
            let r = lift_frame(&geometry, &masks, settings);
            progress();
            Ok(r)
        })
        .collect();
    let frames: Vec<FrameResult> = frames.into_iter().collect::<Result<_, LiftError>>()?;

    // People first: their points set each frame's depth window for the objects.
    let windows: Vec<Option<DepthWindow>> = {
        let own: Vec<Option<DepthWindow>> = frames
            .iter()
            .map(|fr| {
                let pts: Vec<DVec3> = fr
                    .humans
                    .iter()
                    .flat_map(|h| h.points.iter().map(|p| p.1))
                    .collect();
                DepthWindow::around(&pts, settings.depth_window)
            })
            .collect();
        (0..t).map(|f| nearest_some(&own, f)).collect()
    };
    let use_window = settings.depth_window > 0.0 && !people.is_empty();
    let mut report = LiftReport::new(
        match geometry_source {
            Geometry::PointMaps(_) => "point_maps",
            Geometry::Depth(..) => "depth",
        },
        settings,
        frames.iter().map(|f| f.invalid_fraction).collect(),
    );

    let mut humans_out = Vec::new();
    for (h, name) in people.iter().enumerate() {
        if matches!(sources.humans[h], Source::None) {
            continue;
        }
        let mut rows = Rows::default();
        let mut target = TargetReport::new(name, "person", t);
        for (f, fr) in frames.iter().enumerate() {
            let c = &fr.humans[h];
            let pts = even_subset(c.points.len(), settings.point_budget);
            let pix = even_subset(c.pixels.len(), settings.pixel_budget);
            for &i in &pts {
                rows.point(axes.point_out(c.points[i].1), 1, -1);
            }
            for &i in &pix {
                rows.pixel(c.pixels[i], size[0], 1, -1);
            }
            rows.end_frame();
            target.record(
                f,
                c.detected,
                c.mask_pixels,
                c.edge_removed,
                0,
                pts.len(),
                pix.len(),
            );
        }
        target.finish(size);
        report.targets.push(target);
        humans_out.push(LiftedFile {
            name: name.clone(),
            path: format!("observed/{}.npz", bundle::write::file_stem(name)),
            parts: Vec::new(),
            npz: rows.into_npz(false),
        });
    }

    let mut objects_out = Vec::new();
    for (o, (name, parts)) in objects.iter().enumerate() {
        let mut rows = Rows::default();
        let mut target = TargetReport::new(name, "object", t);
        for (f, fr) in frames.iter().enumerate() {
            let window = windows[f].filter(|_| use_window);
            let inside = |p: &(usize, DVec3)| window.is_none_or(|w| w.contains(p.1.z));
            let c = &fr.objects[o];
            let obj_pts: Vec<(usize, DVec3)> = c.points.iter().copied().filter(inside).collect();
            let removed = c.points.len() - obj_pts.len();
            let obj_sel: Vec<(usize, DVec3)> = even_subset(obj_pts.len(), settings.point_budget)
                .into_iter()
                .map(|i| obj_pts[i])
                .collect();
            let part_sel: Vec<Vec<(usize, DVec3)>> = fr.parts[o]
                .iter()
                .map(|pc| {
                    let kept: Vec<(usize, DVec3)> =
                        pc.points.iter().copied().filter(inside).collect();
                    even_subset(kept.len(), settings.point_budget)
                        .into_iter()
                        .map(|i| kept[i])
                        .collect()
                })
                .collect();
            for (px, in_object, part) in merged_rows(&obj_sel, &part_sel) {
                rows.point(
                    axes.point_out(point_at(&obj_sel, &part_sel, px)),
                    in_object,
                    part,
                );
            }
            let obj_pix: Vec<usize> = even_subset(c.pixels.len(), settings.pixel_budget)
                .into_iter()
                .map(|i| c.pixels[i])
                .collect();
            let part_pix: Vec<Vec<usize>> = fr.parts[o]
                .iter()
                .map(|pc| {
                    even_subset(pc.pixels.len(), settings.pixel_budget)
                        .into_iter()
                        .map(|i| pc.pixels[i])
                        .collect()
                })
                .collect();
            let keyed = |v: &[usize]| v.iter().map(|&px| (px, ())).collect::<Vec<_>>();
            let part_pix: Vec<Vec<(usize, ())>> = part_pix.iter().map(|v| keyed(v)).collect();
            for (px, in_object, part) in merged_rows(&keyed(&obj_pix), &part_pix) {
                rows.pixel(px, size[0], in_object, part);
            }
            rows.end_frame();
            target.record(
                f,
                c.detected,
                c.mask_pixels,
                c.edge_removed,
                removed,
                obj_sel.len(),
                obj_pix.len(),
            );
            for (pi, sel) in part_sel.iter().enumerate() {
                target.record_part(&parts[pi], f, fr.parts[o][pi].detected, sel.len());
            }
        }
        target.finish(size);
        report.targets.push(target);
        objects_out.push(LiftedFile {
            name: name.clone(),
            path: format!("observed/{}.npz", bundle::write::file_stem(name)),
            parts: parts.clone(),
            npz: rows.into_npz(true),
        });
    }
    Ok(Lifted {
        objects: objects_out,
        humans: humans_out,
        report,
    })
}

enum Geometry {
    PointMaps(String),
    Depth(String, String),
}

/// Rows of one frame from an object-level selection and per-part selections, each sorted by pixel
/// index, as `(pixel, in_object flag, part or -1)`: object rows carry the first part whose own
/// selection holds the same pixel; part rows not covered that way follow with flag 0, so that the
/// object set and every part set are exactly their selections.
fn merged_rows<T>(object: &[(usize, T)], parts: &[Vec<(usize, T)>]) -> Vec<(usize, i64, i64)> {
    let in_part = |p: usize, px: usize| parts[p].binary_search_by_key(&px, |q| q.0).is_ok();
    let label_of = |px: usize| (0..parts.len()).find(|&p| in_part(p, px));
    let mut rows: Vec<(usize, i64, i64)> = object
        .iter()
        .map(|&(px, _)| (px, 1, label_of(px).map_or(-1, |p| p as i64)))
        .collect();
    for (p, sel) in parts.iter().enumerate() {
        for &(px, _) in sel {
            let covered =
                object.binary_search_by_key(&px, |q| q.0).is_ok() && label_of(px) == Some(p);
            if !covered {
                rows.push((px, 0, p as i64));
            }
        }
    }
    rows
}

/// The point of pixel `px` in whichever selection holds it.
fn point_at(object: &[(usize, DVec3)], parts: &[Vec<(usize, DVec3)>], px: usize) -> DVec3 {
    std::iter::once(object)
        .chain(parts.iter().map(Vec::as_slice))
        .find_map(|s| s.binary_search_by_key(&px, |q| q.0).ok().map(|i| s[i].1))
        .expect("the pixel comes from one of the selections")
}

/// The value of the nearest index (ties: the earlier frame) that has one.
fn nearest_some<T: Copy>(v: &[Option<T>], f: usize) -> Option<T> {
    (0..v.len()).find_map(|d| {
        let before = f.checked_sub(d).and_then(|i| v[i]);
        before.or_else(|| v.get(f + d).copied().flatten())
    })
}

/// Ragged per-frame rows of one output file.
#[derive(Default)]
struct Rows {
    points: Vec<f64>,
    points_in_object: Vec<i64>,
    points_part: Vec<i64>,
    points_offsets: Vec<i64>,
    pixels: Vec<f64>,
    pixels_in_object: Vec<i64>,
    pixels_part: Vec<i64>,
    pixels_offsets: Vec<i64>,
}

impl Rows {
    fn point(&mut self, p: DVec3, in_object: i64, part: i64) {
        self.points.extend(p.to_array());
        self.points_in_object.push(in_object);
        self.points_part.push(part);
    }

    fn pixel(&mut self, index: usize, width: usize, in_object: i64, part: i64) {
        self.pixels
            .extend([(index % width) as f64, (index / width) as f64]);
        self.pixels_in_object.push(in_object);
        self.pixels_part.push(part);
    }

    fn end_frame(&mut self) {
        if self.points_offsets.is_empty() {
            self.points_offsets.push(0);
            self.pixels_offsets.push(0);
        }
        self.points_offsets.push(self.points_in_object.len() as i64);
        self.pixels_offsets.push(self.pixels_in_object.len() as i64);
    }

    fn into_npz(self, object: bool) -> NpzWriter {
        let mut w = NpzWriter::new();
        let (n, m) = (self.points_in_object.len(), self.pixels_in_object.len());
        let points: Vec<f32> = self.points.iter().map(|&v| v as f32).collect();
        let pixels: Vec<f32> = self.pixels.iter().map(|&v| v as f32).collect();
        w.add("points", &[n, 3], &points)
            .add(
                "points_offsets",
                &[self.points_offsets.len()],
                &self.points_offsets,
            )
            .add("pixels", &[m, 2], &pixels)
            .add(
                "pixels_offsets",
                &[self.pixels_offsets.len()],
                &self.pixels_offsets,
            );
        if object {
            w.add("points_part", &[n], &self.points_part)
                .add("pixels_part", &[m], &self.pixels_part)
                .add("points_in_object", &[n], &self.points_in_object)
                .add("pixels_in_object", &[m], &self.pixels_in_object);
        }
        w
    }
}

fn mask_sources(
    mp: &Path,
    m: &Manifest,
    objects: &[(String, Vec<String>)],
    people: &[String],
) -> Result<MaskSources, LiftError> {
    let mut s = MaskSources {
        objects: vec![Source::None; objects.len()],
        parts: objects
            .iter()
            .map(|(_, p)| vec![Source::None; p.len()])
            .collect(),
        humans: vec![Source::None; people.len()],
        label_path: None,
    };
    let object_index = |name: &str, key: &str| {
        objects.iter().position(|o| o.0 == name).ok_or_else(|| {
            LiftError::file(
                mp,
                format!(
                    "({key}) {name:?} is not an object of the bundle; the objects are: {}",
                    objects
                        .iter()
                        .map(|o| o.0.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
    };
    let part_index = |o: usize, part: &str, key: &str| {
        objects[o].1.iter().position(|p| p == part).ok_or_else(|| {
            LiftError::file(
                mp,
                format!(
                    "({key}) {part:?} is not a part of {:?} in the PAG; its parts are: {}",
                    objects[o].0,
                    objects[o].1.join(", ")
                ),
            )
        })
    };
    let person_index = |name: &str, key: &str| {
        people.iter().position(|p| p == name).ok_or_else(|| {
            LiftError::file(
                mp,
                format!(
                    "({key}) {name:?} is not a person of the bundle; the people are: {}",
                    people.join(", ")
                ),
            )
        })
    };
    match (&m.observations.masks, &m.observations.label_masks) {
        (Some(_), Some(_)) => {
            return Err(LiftError::file(
                mp,
                "(observations) give either masks or label_masks, not both",
            ));
        }
        (None, None) => {
            return Err(LiftError::file(
                mp,
                "(observations) lifting needs masks or label_masks",
            ));
        }
        (Some(masks), None) => {
            for (name, tpl) in &masks.objects {
                let o = object_index(name, &format!("observations.masks.objects.{name}"))?;
                s.objects[o] = Source::File(tpl.clone());
            }
            for (name, parts) in &masks.parts {
                let key = format!("observations.masks.parts.{name}");
                let o = object_index(name, &key)?;
                for (part, tpl) in parts {
                    let p = part_index(o, part, &format!("{key}.{part}"))?;
                    s.parts[o][p] = Source::File(tpl.clone());
                }
            }
            for (name, tpl) in &masks.humans {
                let h = person_index(name, &format!("observations.masks.humans.{name}"))?;
                s.humans[h] = Source::File(tpl.clone());
            }
        }
        (None, Some(labels)) => {
            s.label_path = Some(labels.path.clone());
            let add = |src: &mut Source, v: u16| match src {
                Source::Labels(l) => l.push(v),
                other => *other = Source::Labels(vec![v]),
            };
            for (value, name) in &labels.values {
                let key = format!("observations.label_masks.values.{value}");
                let v: u16 = value.parse().ok().filter(|&v| v > 0).ok_or_else(|| {
                    LiftError::file(
                        mp,
                        format!("({key}) {value:?} is not a pixel value from 1 to 65535"),
                    )
                })?;
                if let Some(o) = objects.iter().position(|o| o.0 == *name) {
                    add(&mut s.objects[o], v);
                } else if let Some(h) = people.iter().position(|p| p == name) {
                    add(&mut s.humans[h], v);
                } else if let Some((obj, part)) = name.split_once(',') {
                    let o = object_index(obj.trim(), &key)?;
                    let p = part_index(o, part.trim(), &key)?;
                    add(&mut s.parts[o][p], v);
                } else {
                    return Err(LiftError::file(
                        mp,
                        format!(
                            "({key}) {name:?} names no object, \"<object>, <part>\" node or person of the bundle"
                        ),
                    ));
                }
            }
            // A part's pixels belong to its object too.
            for o in 0..objects.len() {
                let part_values: Vec<u16> = s.parts[o]
                    .iter()
                    .flat_map(|p| match p {
                        Source::Labels(l) => l.clone(),
                        _ => Vec::new(),
                    })
                    .collect();
                for v in part_values {
                    add(&mut s.objects[o], v);
                }
            }
        }
    }
    Ok(s)
}

fn read_frame_masks(
    dir: &Path,
    s: &MaskSources,
    f: usize,
    size: [usize; 2],
) -> Result<FrameMasks, LiftError> {
    let labels = match &s.label_path {
        Some(tpl) => read_values(&frame_path(dir, tpl, f), f, size, true)?,
        None => None,
    };
    let get = |src: &Source| -> Result<Option<Vec<bool>>, LiftError> {
        match src {
            Source::None => Ok(None),
            Source::File(tpl) => read_mask(&frame_path(dir, tpl, f), f, size),
            Source::Labels(values) => Ok(labels
                .as_ref()
                .map(|l| l.iter().map(|v| values.contains(v)).collect::<Vec<bool>>())
                .filter(|m| m.iter().any(|&b| b))),
        }
    };
    Ok(FrameMasks {
        objects: s.objects.iter().map(get).collect::<Result<_, _>>()?,
        parts: s
            .parts
            .iter()
            .map(|ps| ps.iter().map(get).collect::<Result<_, _>>())
            .collect::<Result<_, _>>()?,
        humans: s.humans.iter().map(get).collect::<Result<_, _>>()?,
    })
}

/// One frame: masks × valid geometry, eroded, without depth edges.
fn lift_frame(g: &FrameGeometry, masks: &FrameMasks, settings: &LiftSettings) -> FrameResult {
    let (w, h) = (g.width, g.height);
    let depth: Vec<Option<f64>> = g.points.iter().map(|p| p.map(|p| p.z)).collect();
    let edges = depth_edges(&depth, w, h, settings.edge_rtol);
    let invalid_fraction =
        depth.iter().filter(|d| d.is_none()).count() as f64 / depth.len().max(1) as f64;
    let candidates =
        |mask: &Option<Vec<bool>>, within: Option<&Vec<bool>>, min_pixels: usize| -> Candidates {
            let Some(mask) = mask else {
                return Candidates::default();
            };
            let mask: Vec<bool> = match within {
                Some(o) => mask.iter().zip(o).map(|(a, b)| *a && *b).collect(),
                None => mask.clone(),
            };
            let pixels: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
            if pixels.is_empty() {
                return Candidates::default();
            }
            let eroded = if settings.erode {
                let e = erode(&mask, w, h);
                if e.iter().filter(|&&b| b).count() < min_pixels {
                    mask.clone()
                } else {
                    e
                }
            } else {
                mask.clone()
            };
            let mut c = Candidates {
                mask_pixels: pixels.len(),
                detected: true,
                ..Default::default()
            };
            for i in 0..mask.len() {
                if !eroded[i] {
                    continue;
                }
                if let Some(p) = g.points[i] {
                    if edges[i] {
                        c.edge_removed += 1;
                    } else {
                        c.points.push((i, p));
                    }
                }
            }
            c.pixels = pixels;
            c
        };
    let humans = masks
        .humans
        .iter()
        .map(|m| candidates(m, None, 0))
        .collect();
    let objects = masks
        .objects
        .iter()
        .map(|m| candidates(m, None, 0))
        .collect();
    let parts = masks
        .parts
        .iter()
        .zip(&masks.objects)
        .map(|(ps, om)| {
            ps.iter()
                .map(|pm| match om {
                    Some(om) => candidates(pm, Some(om), settings.min_part_pixels),
                    None => Candidates::default(),
                })
                .collect()
        })
        .collect();
    FrameResult {
        humans,
        objects,
        parts,
        invalid_fraction,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_rows_keep_every_set_exactly_its_selection() {
        let key = |v: &[usize]| v.iter().map(|&p| (p, ())).collect::<Vec<_>>();
        let object = key(&[1, 3, 5]);
        let parts = vec![key(&[3, 7]), key(&[3, 5])];
        let rows = merged_rows(&object, &parts);
        assert_eq!(
            rows,
            vec![(1, 1, -1), (3, 1, 0), (5, 1, 1), (7, 0, 0), (3, 0, 1)]
        );
        let set = |f: &dyn Fn(&(usize, i64, i64)) -> bool| {
            let mut v: Vec<usize> = rows.iter().filter(|r| f(r)).map(|r| r.0).collect();
            v.sort_unstable();
            v
        };
        assert_eq!(set(&|r| r.1 == 1), [1, 3, 5]);
        assert_eq!(set(&|r| r.2 == 0), [3, 7]);
        assert_eq!(set(&|r| r.2 == 1), [3, 5]);
    }

    #[test]
    fn the_nearest_frame_with_a_value_wins_and_ties_go_to_the_earlier() {
        let v = [None, Some(1), None, None, Some(4), None];
        let got: Vec<Option<i32>> = (0..6).map(|f| nearest_some(&v, f)).collect();
        assert_eq!(got, [Some(1), Some(1), Some(1), Some(4), Some(4), Some(4)]);
        assert_eq!(nearest_some::<i32>(&[None, None], 1), None);
    }
}
