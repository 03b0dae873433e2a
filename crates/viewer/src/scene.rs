//! What is shown: a bundle's objects and people, one or more pose sequences (results, ground
//! truth), and per frame the geometry to draw in the display frame (y up, the video camera at the
//! origin looking down −z: an OpenCV camera point `(x, y, z)` is `(x, −y, −z)` here).

use crate::error::ViewError;
use body::parts::PART_PALETTE as PALETTE;
use bundle::{LoadOptions, LoadedBundle};
use geom::{DistanceQuery, KdTree, MeshSdf};
use glam::{DVec3, Vec3};
use optim::problem::{ContactOther, Problem};
use optim::{IndexSettings, Poses};
use std::path::{Path, PathBuf};

/// A vertex of every pipeline: position, normal (unused by lines and points) and colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Display-frame position.
    pub pos: [f32; 3],
    /// Normal (triangles).
    pub normal: [f32; 3],
    /// Linear RGB.
    pub colour: [f32; 3],
}

/// What to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewOptions {
    /// Colour object parts and the 12 body parts.
    pub part_colours: bool,
    /// The observed (lifted) object points.
    pub observed: bool,
    /// The video camera's frustum.
    pub frustum: bool,
    /// Body vertices inside an object in red.
    pub penetration: bool,
    /// A line per PAG contact edge between its two parts' closest points.
    pub contacts: bool,
    /// The ground grid.
    pub grid: bool,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            part_colours: true,
            observed: false,
            frustum: true,
            penetration: true,
            contacts: true,
            grid: true,
        }
    }
}

impl ViewOptions {
    /// What an overlay on the video draws: the objects and people only (no grid, frustum,
    /// contact lines, penetration marks or observed points).
    pub fn overlay(part_colours: bool) -> ViewOptions {
        ViewOptions {
            part_colours,
            observed: false,
            frustum: false,
            penetration: false,
            contacts: false,
            grid: false,
        }
    }
}

/// One frame's geometry.
#[derive(Debug, Clone, Default)]
pub struct FrameGeometry {
    /// Triangle list.
    pub triangles: Vec<Vertex>,
    /// Line list.
    pub lines: Vec<Vertex>,
    /// Point list.
    pub points: Vec<Vertex>,
}

impl FrameGeometry {
    /// Adds a line segment.
    pub fn line(&mut self, a: Vec3, b: Vec3, colour: [f32; 3]) {
        for p in [a, b] {
            self.lines.push(Vertex {
                pos: p.to_array(),
                normal: [0.0; 3],
                colour,
            });
        }
    }

    /// Adds a point.
    pub fn point(&mut self, p: Vec3, colour: [f32; 3]) {
        self.points.push(Vertex {
            pos: p.to_array(),
            normal: [0.0; 3],
            colour,
        });
    }
}

/// A contact edge's live distance in the shown frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactReading {
    /// "suitcase, handle – person 1, right hand".
    pub name: String,
    /// Closest distance, metres.
    pub distance: f64,
}

/// A pose sequence to show, with its loss curves.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// "result", "restart 2", "ground truth", a folder name…
    pub label: String,
    /// Poses (internal frame).
    pub poses: Poses,
    /// Loss curves: (name, values), the weighted total first.
    pub curves: Vec<(String, Vec<f64>)>,
}

/// Everything the viewer and the headless renderer show.
pub struct ViewScene {
    /// The bundle.
    pub bundle: LoadedBundle,
    /// The objective's view of it (edges, part points).
    pub problem: Problem,
    /// Pose sequences: the given results, then the ground truth when the bundle has one.
    pub sequences: Vec<Sequence>,
    /// The PAG as lines of text (nodes, edges, flags).
    pub pag_lines: Vec<String>,
    sdfs: Vec<(MeshSdf, Vec3, Vec3)>,
    trees: Vec<KdTree<3>>,
    /// Every object's PAG part per triangle (`-1`: none), from groups, face labels or labelled
    /// points.
    triangle_parts: Vec<Vec<i32>>,
    /// Floor height (display y) and the scene's bounds.
    pub floor_y: f32,
    /// Bounds of everything over all frames (display frame).
    pub bounds: (Vec3, Vec3),
}

/// Internal (OpenCV) → display.
pub fn to_display(p: DVec3) -> Vec3 {
    Vec3::new(p.x as f32, -p.y as f32, -p.z as f32)
}

fn load_poses(result: &Path) -> Result<(PathBuf, Sequence), ViewError> {
    let bundle::OpenedResult {
        manifest: m,
        bundle: b,
        poses,
    } = bundle::open_result(result, &LoadOptions::default())?;
    let dir = if result.is_dir() {
        result.to_path_buf()
    } else {
        result.parent().unwrap_or(Path::new(".")).to_path_buf()
    };
    let mut curves = Vec::new();
    if let Some(h) = m.loss_history.restarts.get(m.chosen_restart) {
        curves.push(("total (weighted)".to_string(), h.total.clone()));
        for (k, v) in &h.terms {
            curves.push((k.clone(), v.clone()));
        }
    }
    let label = dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "result".into());
    Ok((
        b.dir.join("scene.json"),
        Sequence {
            label,
            poses,
            curves,
        },
    ))
}

impl ViewScene {
    /// Loads results (all of one bundle) or a bundle with ground truth.
    pub fn load(paths: &[PathBuf]) -> Result<ViewScene, ViewError> {
        let mut sequences = Vec::new();
        let mut bundle_path: Option<PathBuf> = None;
        for p in paths {
            let is_bundle = (p.join("scene.json").is_file() && !p.join("result.json").is_file())
                || p.file_name().is_some_and(|n| n == "scene.json");
            let bp = if is_bundle {
                if p.is_dir() {
                    p.join("scene.json")
                } else {
                    p.clone()
                }
            } else {
                let (bp, seq) = load_poses(p)?;
                sequences.push(seq);
                bp
            };
            let bp = bp.canonicalize().unwrap_or(bp);
            match &bundle_path {
                Some(b) if *b != bp => {
                    return Err(ViewError::MixedBundles {
                        path: p.clone(),
                        bundle: bp,
                        first: b.clone(),
                    });
                }
                _ => bundle_path = Some(bp),
            }
        }
        let bundle_path = bundle_path.ok_or(ViewError::NothingToShow)?;
        let bundle = LoadedBundle::load(&bundle_path, &LoadOptions::default())?;
        if let Some(gt) = &bundle.ground_truth {
            sequences.push(Sequence {
                label: "ground truth".into(),
                poses: gt.clone(),
                curves: Vec::new(),
            });
        }
        if sequences.is_empty() {
            return Err(ViewError::NoPoses(bundle_path));
        }
        let problem = optim::from_bundle::problem(&bundle, IndexSettings::exact())?;
        let sdfs = bundle
            .objects
            .iter()
            .map(|o| {
                let (lo, hi) = o.mesh.bounds();
                (MeshSdf::new(&o.mesh), lo, hi)
            })
            .collect();
        let trees = problem
            .edges
            .iter()
            .map(|e| {
                let pts: Vec<[f64; 3]> = problem.objects[e.object]
                    .part_points(e.part)
                    .iter()
                    .map(|p| p.to_array())
                    .collect();
                KdTree::<3>::new(&pts)
            })
            .collect();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for h in &bundle.humans {
            for v in &h.vertices {
                let d = to_display(*v);
                lo = lo.min(d);
                hi = hi.max(d);
            }
        }
        for (o, object) in bundle.objects.iter().enumerate() {
            // The mesh's box corners in every frame's pose: big objects frame whole.
            let (mlo, mhi) = object.mesh.bounds();
            let corners = crate::camera::box_corners(mlo, mhi);
            for p in &sequences[0].poses[o] {
                for c in corners {
                    let d = to_display(p.apply(c.as_dvec3()));
                    lo = lo.min(d);
                    hi = hi.max(d);
                }
            }
        }
        if !lo.is_finite() {
            lo = Vec3::splat(-1.0);
            hi = Vec3::splat(1.0);
        }
        let floor_y = lo.y;
        let mut pag_lines = Vec::new();
        if let Ok(doc) = serde_json::to_value(pag_document(&bundle)) {
            if let Some(nodes) = doc["object part nodes"].as_array() {
                pag_lines.push(format!(
                    "object parts: {}",
                    nodes
                        .iter()
                        .filter_map(|n| n.as_str())
                        .collect::<Vec<_>>()
                        .join("; ")
                ));
            }
            if let Some(nodes) = doc["body part nodes"].as_array() {
                pag_lines.push(format!(
                    "body parts: {}",
                    nodes
                        .iter()
                        .filter_map(|n| n.as_str())
                        .collect::<Vec<_>>()
                        .join("; ")
                ));
            }
            for e in doc["interaction edges"].as_array().into_iter().flatten() {
                pag_lines.push(format!(
                    "edge {} – {}{}{}",
                    e["nodes"][0].as_str().unwrap_or("?"),
                    e["nodes"][1].as_str().unwrap_or("?"),
                    if e["is_continuous"].as_bool() == Some(true) {
                        ", continuous"
                    } else {
                        ""
                    },
                    if e["is_rel_static"].as_bool() == Some(true) {
                        ", relatively static"
                    } else {
                        ""
                    }
                ));
            }
            for s in doc["object states"].as_array().into_iter().flatten() {
                pag_lines.push(format!(
                    "{}: {}{}",
                    s["name"].as_str().unwrap_or("?"),
                    if s["is_translational"].as_bool() == Some(true) {
                        "translates"
                    } else {
                        "stays in place"
                    },
                    if s["is_rotational"].as_bool() == Some(true) {
                        ", rotates"
                    } else {
                        ""
                    }
                ));
            }
        }
        let triangle_parts = bundle.objects.iter().map(|o| o.triangle_parts()).collect();
        Ok(ViewScene {
            bundle,
            problem,
            sequences,
            pag_lines,
            sdfs,
            trees,
            triangle_parts,
            floor_y,
            bounds: (lo, hi),
        })
    }

    /// Frames.
    pub fn frame_count(&self) -> usize {
        self.bundle.manifest.frame_count
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.bundle.manifest.fps
    }

    /// The geometry of frame `t` of sequence `seq`, and the contact edges' distances.
    pub fn geometry(
        &self,
        seq: usize,
        t: usize,
        opts: &ViewOptions,
    ) -> (FrameGeometry, Vec<ContactReading>) {
        let poses = &self.sequences[seq.min(self.sequences.len() - 1)].poses;
        let t = t.min(self.frame_count().saturating_sub(1));
        let mut g = FrameGeometry::default();
        // objects: flat-shaded, coloured by part or by object
        for (o, obj) in self.bundle.objects.iter().enumerate() {
            let p = &poses[o][t];
            // part of each face: from the mesh's groups or face labels, or the labelled points
            let labels = &self.triangle_parts[o];
            let base = PALETTE[(o + 2) % PALETTE.len()];
            for (f, tri) in obj.mesh.triangles().iter().enumerate() {
                let v = tri.map(|i| {
                    to_display(
                        p.rotation * obj.mesh.positions()[i as usize].as_dvec3() + p.translation,
                    )
                });
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or(Vec3::Y);
                let colour = match labels.get(f) {
                    Some(&l) if opts.part_colours && l >= 0 => PALETTE[l as usize % PALETTE.len()],
                    _ => base,
                };
                for q in v {
                    g.triangles.push(Vertex {
                        pos: q.to_array(),
                        normal: n.to_array(),
                        colour,
                    });
                }
            }
            if opts.observed {
                for q in &obj.frames[t].points {
                    g.point(to_display(*q), [0.1, 0.9, 0.2]);
                }
            }
        }
        // people: smooth normals, coloured by body part; vertices inside an object in red
        for h in &self.bundle.humans {
            let v = &h.vertices[t * h.vertex_count..(t + 1) * h.vertex_count];
            let pos: Vec<Vec3> = v.iter().map(|p| to_display(*p)).collect();
            let inside: Vec<bool> = if opts.penetration {
                v.iter()
                    .map(|x| {
                        self.sdfs.iter().enumerate().any(|(o, (sdf, lo, hi))| {
                            let p = &poses[o][t];
                            let c = p.apply_inverse(*x);
                            let cf = c.as_vec3();
                            cf.cmpge(*lo).all()
                                && cf.cmple(*hi).all()
                                && sdf.distance_to_point(c) < 0.0
                        })
                    })
                    .collect()
            } else {
                vec![false; v.len()]
            };
            let colour = |i: usize| -> [f32; 3] {
                if inside[i] {
                    [1.0, 0.05, 0.05]
                } else if opts.part_colours {
                    PALETTE[(h.part_labels[i] as usize).min(PALETTE.len() - 1)]
                } else {
                    [0.75, 0.72, 0.68]
                }
            };
            match &h.faces {
                Some(faces) => {
                    let mut normals = vec![Vec3::ZERO; pos.len()];
                    for f in faces {
                        let [a, b, c] = f.map(|i| pos[i as usize]);
                        let n = (b - a).cross(c - a);
                        for &i in f {
                            normals[i as usize] += n;
                        }
                    }
                    for f in faces {
                        for &i in f {
                            let i = i as usize;
                            g.triangles.push(Vertex {
                                pos: pos[i].to_array(),
                                normal: normals[i].normalize_or(Vec3::Y).to_array(),
                                colour: colour(i),
                            });
                        }
                    }
                }
                None => {
                    for (i, p) in pos.iter().enumerate() {
                        g.point(*p, colour(i));
                    }
                }
            }
        }
        // contact edges
        let mut readings = Vec::new();
        for (e, edge) in self.problem.edges.iter().enumerate() {
            let p = &poses[edge.object][t];
            let obj = &self.problem.objects[edge.object];
            let (others, other_name): (Vec<DVec3>, String) = match edge.other {
                ContactOther::Body { human, part } => {
                    let h = &self.problem.humans[human];
                    let f = h.frame(t);
                    (
                        h.part_vertices(part)
                            .iter()
                            .map(|&i| f[i as usize])
                            .collect(),
                        format!("{}, {}", h.name, part.name()),
                    )
                }
                ContactOther::ObjectPart { object, part } => {
                    let q = &poses[object][t];
                    let o2 = &self.problem.objects[object];
                    (
                        o2.part_points(part)
                            .iter()
                            .map(|x| q.rotation * *x + q.translation)
                            .collect(),
                        format!("{}, {}", o2.name, o2.parts[part]),
                    )
                }
            };
            let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::ZERO);
            for y in &others {
                if let Some(hit) = self.trees[e].project_point_posed(p, *y)
                    && hit.distance < best.0
                {
                    best = (hit.distance, hit.point, *y);
                }
            }
            if best.0.is_finite() {
                readings.push(ContactReading {
                    name: format!("{}, {} – {}", obj.name, obj.parts[edge.part], other_name),
                    distance: best.0,
                });
                if opts.contacts {
                    let colour = if best.0 < 0.03 {
                        [1.0, 0.85, 0.1]
                    } else {
                        [1.0, 0.2, 0.8]
                    };
                    g.line(to_display(best.1), to_display(best.2), colour);
                }
            }
        }
        if opts.grid {
            let (lo, hi) = self.bounds;
            let c = (lo + hi) * 0.5;
            let half = ((hi - lo).max_element() * 0.75).clamp(1.0, 20.0).ceil();
            let steps = (half * 2.0) as i32 * 2;
            for k in -steps..=steps {
                let s = k as f32 * 0.5;
                let colour = if k == 0 {
                    [0.55, 0.55, 0.6]
                } else {
                    [0.33, 0.34, 0.38]
                };
                let y = self.floor_y;
                for (a, b) in [
                    (
                        Vec3::new(c.x + s, y, c.z - half),
                        Vec3::new(c.x + s, y, c.z + half),
                    ),
                    (
                        Vec3::new(c.x - half, y, c.z + s),
                        Vec3::new(c.x + half, y, c.z + s),
                    ),
                ] {
                    if (a.x - c.x).abs() <= half + 1e-3 && (a.z - c.z).abs() <= half + 1e-3 {
                        g.line(a, b, colour);
                    }
                }
            }
        }
        if opts.frustum
            && let Some(k) = self.bundle.cameras.get(t).or(self.bundle.cameras.first())
        {
            let centre = (self.bounds.0 + self.bounds.1) * 0.5;
            let frustum_depth = (0.15 * centre.length() as f64).clamp(0.3, 3.0);
            let [w, h] = self.bundle.manifest.image_size;
            let corners = [
                (0.0, 0.0),
                (w as f64, 0.0),
                (w as f64, h as f64),
                (0.0, h as f64),
            ]
            // Deep enough to see next to a scene metres away, never longer than the scene is
            // far.
            .map(|(u, v)| to_display(k.back_project(u, v, frustum_depth)));
            let colour = [0.9, 0.9, 0.95];
            for i in 0..4 {
                for (a, b) in [(Vec3::ZERO, corners[i]), (corners[i], corners[(i + 1) % 4])] {
                    g.line(a, b, colour);
                }
            }
        }
        (g, readings)
    }
}

/// The PAG as the user wrote it, for the PAG panel. The bundle loaded, so its PAG passed
/// `bundle::read_pag` (errors refuse the bundle); nothing is repaired behind the user's back.
fn pag_document(bundle: &LoadedBundle) -> serde_json::Value {
    geom::file::read_to_string(bundle.dir.join(&bundle.manifest.pag))
        .ok()
        .and_then(|t| {
            let o = pag::check(&t, &pag::CheckOptions { repair: false });
            o.document.and_then(|d| serde_json::to_value(d).ok())
        })
        .unwrap_or(serde_json::Value::Null)
}
