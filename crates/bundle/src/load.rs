//! Loading a bundle: every file the manifest names, checked, converted into hoipage's internal
//! frame (docs/bundle.md §10), and turned into an optimisation [`Problem`].

use crate::axes::{Axes, parse_up};
use crate::manifest::*;
use crate::npy::{NpyArray, NpyError, check_shape, read_npy};
use geom::mesh::TriMesh;
use geom::{DistanceGrid, MeshSdf, PinholeCamera};
use glam::{DMat3, DVec2, DVec3};
use optim::{
    ContactEdge, ContactOther, HumanTrack, IndexSettings, InitialRotations, ObjectFrame,
    ObjectModel, Pose, Poses, Problem, Similarity,
};
use std::path::{Path, PathBuf};

/// A problem with a bundle, naming the file, the key or array, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", file.display(), key.as_ref().map(|k| format!(" ({k})")).unwrap_or_default())]
pub struct BundleError {
    /// The file.
    pub file: PathBuf,
    /// The manifest key or array name, when there is one.
    pub key: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl BundleError {
    fn new(file: &Path, key: impl Into<Option<String>>, message: impl Into<String>) -> BundleError {
        BundleError {
            file: file.to_path_buf(),
            key: key.into(),
            message: message.into(),
        }
    }
}

impl From<NpyError> for BundleError {
    fn from(e: NpyError) -> Self {
        BundleError {
            file: e.path,
            key: e.array,
            message: e.message,
        }
    }
}

/// Files held in memory, by their path relative to the bundle folder.
pub type InMemoryFiles = std::collections::BTreeMap<String, Vec<u8>>;

/// The manifest folder and `scene.json` path of a bundle given as a folder or a manifest file.
pub fn manifest_location(path: &Path) -> (PathBuf, PathBuf) {
    if path.is_dir() {
        (path.to_path_buf(), path.join("scene.json"))
    } else {
        (
            path.parent().unwrap_or(Path::new(".")).to_path_buf(),
            path.to_path_buf(),
        )
    }
}

/// Reads and parses `scene.json`, with the checks that need no other file
/// ([`crate::check::check_manifest`]).
pub fn read_manifest(manifest_path: &Path) -> Result<Manifest, BundleError> {
    let text = geom::file::read_to_string(manifest_path)
        .map_err(|e| BundleError::new(manifest_path, None, format!("cannot read: {e}")))?;
    let m: Manifest = serde_json::from_str(&text)
        .map_err(|e| BundleError::new(manifest_path, None, format!("invalid manifest: {e}")))?;
    crate::check::check_manifest(manifest_path, &m)?;
    Ok(m)
}

/// Choices made while loading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadOptions {
    /// Surface points sampled per object when the bundle gives none.
    pub points_per_object: usize,
    /// Seed of that sampling.
    pub seed: u64,
    /// SDF grid nodes per axis when the bundle gives no grid.
    pub sdf_nodes: usize,
    /// Margin of that grid around the object's points, metres (the reference's 0.1).
    pub sdf_margin: f64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            points_per_object: 5000,
            seed: 0,
            sdf_nodes: 64,
            sdf_margin: 0.1,
        }
    }
}

/// An object as loaded, in metres, canonical frame.
#[derive(Debug, Clone)]
pub struct LoadedObject {
    /// PAG name.
    pub name: String,
    /// The mesh (scaled to metres).
    pub mesh: TriMesh,
    /// Canonical up axis.
    pub up: DVec3,
    /// Part names, in PAG order.
    pub parts: Vec<String>,
    /// Canonical points.
    pub points: Vec<DVec3>,
    /// PAG part index of each point, `-1` unlabeled.
    pub point_part: Vec<i32>,
    /// Signed distance grid.
    pub sdf: DistanceGrid,
    /// How the SDF was obtained (file, or the mesh check's report).
    pub sdf_source: String,
    /// Observations per frame, internal world frame.
    pub frames: Vec<ObjectFrame>,
}

/// A person as loaded, internal world frame.
#[derive(Debug, Clone)]
pub struct LoadedHuman {
    /// PAG name.
    pub name: String,
    /// Vertices, frame-major (T × V).
    pub vertices: Vec<DVec3>,
    /// V.
    pub vertex_count: usize,
    /// Triangles, when given.
    pub faces: Option<Vec<[u32; 3]>>,
    /// Body-part code per vertex.
    pub part_labels: Vec<u8>,
}

/// A loaded and checked bundle.
#[derive(Debug, Clone)]
pub struct LoadedBundle {
    /// The bundle folder.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
    /// Declared axes.
    pub axes: Axes,
    /// The checked PAG.
    pub pag: pag::Pag,
    /// Objects, manifest order.
    pub objects: Vec<LoadedObject>,
    /// People, manifest order.
    pub humans: Vec<LoadedHuman>,
    /// Intrinsics per frame.
    pub cameras: Vec<PinholeCamera>,
    /// Alignment per frame.
    pub alignment: Vec<Similarity>,
    /// Ground-truth poses (internal frame), when given.
    pub ground_truth: Option<Poses>,
}

fn read_array(dir: &Path, rel: &str) -> Result<(PathBuf, NpyArray), BundleError> {
    let path = dir.join(rel);
    let a = read_npy(&path)?;
    Ok((path, a))
}

fn shaped(path: &Path, a: &NpyArray, want: &[Option<usize>]) -> Result<(), BundleError> {
    check_shape(a, want).map_err(|m| BundleError::new(path, None, m))
}

fn finite(path: &Path, v: &[f64]) -> Result<(), BundleError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(BundleError::new(
            path,
            None,
            format!("element {i} is {}; expected finite values", v[i]),
        )),
        None => Ok(()),
    }
}

/// The values of a float array (an integer array where floats are expected is an error:
/// vertices in millimetres or indices by mistake), all finite.
fn floats(path: &Path, a: &NpyArray) -> Result<Vec<f64>, BundleError> {
    if !a.dtype.is_float() {
        return Err(BundleError::new(
            path,
            None,
            format!(
                "has dtype {}; expected floats (float32 or float64)",
                a.dtype.name()
            ),
        ));
    }
    let v = a.to_f64();
    finite(path, &v)?;
    Ok(v)
}

/// How far from orthonormal a stored rotation may be: float32 files carry ~1e-7 rounding.
fn rotation_tolerance(a: &NpyArray) -> f64 {
    if a.dtype == crate::npy::DType::F32 {
        1e-5
    } else {
        1e-6
    }
}

fn ints(path: &Path, a: &NpyArray) -> Result<Vec<i64>, BundleError> {
    a.to_i64().ok_or_else(|| {
        BundleError::new(
            path,
            None,
            format!("has dtype {}, expected integers", a.dtype.name()),
        )
    })
}

fn rows3(v: &[f64]) -> Vec<DVec3> {
    v.chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

fn mat4(m: &[f64]) -> (DMat3, DVec3) {
    // Row-major 4×4.
    let r = DMat3::from_cols(
        DVec3::new(m[0], m[4], m[8]),
        DVec3::new(m[1], m[5], m[9]),
        DVec3::new(m[2], m[6], m[10]),
    );
    (r, DVec3::new(m[3], m[7], m[11]))
}

impl LoadedBundle {
    /// Loads `dir/scene.json` (or the manifest `dir` itself names) and everything it names.
    pub fn load(path: &Path, options: &LoadOptions) -> Result<LoadedBundle, BundleError> {
        let (dir, manifest_path) = manifest_location(path);
        let manifest = read_manifest(&manifest_path)?;
        Self::from_manifest(dir, manifest_path, manifest, options, &InMemoryFiles::new())
    }

    /// Loads a bundle whose manifest is already in memory; files named in `in_memory` are taken
    /// from there instead of the disk (`hoipage optimize` lifts raw observations this way without
    /// writing into the user's bundle).
    pub fn from_manifest(
        dir: PathBuf,
        manifest_path: PathBuf,
        manifest: Manifest,
        options: &LoadOptions,
        in_memory: &InMemoryFiles,
    ) -> Result<LoadedBundle, BundleError> {
        let m = &manifest;
        let mp = manifest_path.as_path();
        crate::check::check_manifest(mp, m)?;
        let axes =
            Axes::from_spec(&m.axes).map_err(|e| BundleError::new(mp, Some("axes".into()), e))?;
        let t = m.frame_count;

        // PAG, and the one-to-one match of its objects and people with the entries.
        let pag_path = dir.join(&m.pag);
        let pag_text = geom::file::read_to_string(&pag_path)
            .map_err(|e| BundleError::new(&pag_path, None, format!("cannot read: {e}")))?;
        let pag = pag::from_json_str(&pag_text).map_err(|d| {
            BundleError::new(
                &pag_path,
                None,
                format!(
                    "invalid PAG: {}",
                    d.iter()
                        .filter(|d| d.severity == pag::Severity::Error)
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
            )
        })?;
        let names = |v: Vec<&str>| v.join(", ");
        let pag_objects: Vec<&str> = pag.objects.iter().map(|o| o.name.as_str()).collect();
        let entry_objects: Vec<&str> = m.objects.iter().map(|o| o.name.as_str()).collect();
        for (i, n) in entry_objects.iter().enumerate() {
            if !pag_objects.contains(n) || entry_objects[..i].contains(n) {
                return Err(BundleError::new(
                    mp,
                    Some(format!("objects[{i}].name")),
                    format!(
                        "{n:?} is not a PAG object or is listed twice; the PAG has: {}",
                        names(pag_objects.clone())
                    ),
                ));
            }
        }
        if let Some(missing) = pag_objects.iter().find(|n| !entry_objects.contains(n)) {
            return Err(BundleError::new(
                mp,
                Some("objects".into()),
                format!("the PAG object {missing:?} has no entry"),
            ));
        }
        let pag_people: Vec<&str> = pag.people.iter().map(|p| p.name.as_str()).collect();
        let entry_people: Vec<&str> = m.humans.iter().map(|h| h.name.as_str()).collect();
        for (i, n) in entry_people.iter().enumerate() {
            if !pag_people.contains(n) || entry_people[..i].contains(n) {
                return Err(BundleError::new(
                    mp,
                    Some(format!("humans[{i}].name")),
                    format!(
                        "{n:?} is not a PAG person or is listed twice; the PAG has: {}",
                        names(pag_people.clone())
                    ),
                ));
            }
        }
        if let Some(missing) = pag_people.iter().find(|n| !entry_people.contains(n)) {
            return Err(BundleError::new(
                mp,
                Some("humans".into()),
                format!("the PAG person {missing:?} has no entry"),
            ));
        }

        crate::check::check_names(mp, m)?;

        // Camera.
        let cameras = load_cameras(&dir, mp, m, t)?;
        // Alignment.
        let alignment = match &m.alignment {
            None => vec![Similarity::IDENTITY; t],
            Some(rel) => read_similarities(&dir, rel, t)?,
        };

        let objects = m
            .objects
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                let pag_obj = pag
                    .objects
                    .iter()
                    .find(|o| o.name == spec.name)
                    .expect("matched above");
                load_object(
                    &dir,
                    mp,
                    i,
                    spec,
                    &pag_obj.parts,
                    m,
                    &axes,
                    &alignment,
                    options,
                    in_memory,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let humans = m
            .humans
            .iter()
            .enumerate()
            .map(|(i, spec)| load_human(&dir, mp, i, spec, t, &axes))
            .collect::<Result<Vec<_>, _>>()?;
        let ground_truth = match &m.ground_truth {
            None => None,
            Some(g) => Some(read_poses(&dir, &g.poses, m.objects.len(), t, &axes)?),
        };
        Ok(LoadedBundle {
            dir,
            manifest,
            axes,
            pag,
            objects,
            humans,
            cameras,
            alignment,
            ground_truth,
        })
    }

    /// Replaces the point-map alignment (one similarity per frame, in the bundle's axes, as the
    /// `alignment` file holds it) and carries every observed object point over to it.
    pub fn set_alignment(&mut self, alignment: Vec<Similarity>) {
        let axes = self.axes;
        for o in &mut self.objects {
            for (f, frame) in o.frames.iter_mut().enumerate() {
                let (old, new) = (&self.alignment[f], &alignment[f]);
                let remap = |y: &mut DVec3| {
                    let b = axes.point_out(*y);
                    let pmap = old.rotation.transpose() * (b - old.translation) / old.scale;
                    *y = axes.point_in(new.apply(pmap));
                };
                frame.points.iter_mut().for_each(remap);
                frame.part_points.iter_mut().flatten().for_each(remap);
            }
        }
        self.alignment = alignment;
    }

    /// The optimisation problem.
    pub fn problem(&self, index: IndexSettings) -> Result<Problem, BundleError> {
        let mp = self.dir.join("scene.json");
        let objects = self
            .objects
            .iter()
            .map(|o| {
                let flags = self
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
        let humans = self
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
            self.objects
                .iter()
                .position(|o| o.name == name)
                .expect("matched at load")
        };
        let human_index = |name: &str| {
            self.humans
                .iter()
                .position(|h| h.name == name)
                .expect("matched at load")
        };
        let edges = self
            .pag
            .edges
            .iter()
            .map(|e| ContactEdge {
                object: object_index(&self.pag.objects[e.object_part.object].name),
                part: e.object_part.part,
                other: match e.other {
                    pag::ContactTarget::Body(b) => ContactOther::Body {
                        human: human_index(&self.pag.people[b.person].name),
                        part: b.part,
                    },
                    pag::ContactTarget::ObjectPart(p) => ContactOther::ObjectPart {
                        object: object_index(&self.pag.objects[p.object].name),
                        part: p.part,
                    },
                },
                is_continuous: e.is_continuous,
                is_rel_static: e.is_rel_static,
            })
            .collect();
        let problem = Problem {
            frame_count: self.manifest.frame_count,
            cameras: self.cameras.clone(),
            alignment: self.alignment.clone(),
            objects,
            humans,
            edges,
        };
        problem
            .validate()
            .map_err(|e| BundleError::new(&mp, None, e.to_string()))?;
        Ok(problem)
    }

    /// The restarts' initial rotations: the bundle's `init`, or `default_yaws` for every object.
    pub fn initial_rotations(&self, default_yaws: &[f64]) -> Result<InitialRotations, BundleError> {
        let mp = self.dir.join("scene.json");
        let ups: Vec<DVec3> = self.objects.iter().map(|o| o.up).collect();
        let world_up = -DVec3::Y;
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
                let (p, a) = read_array(&self.dir, rel)?;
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
                return Ok(InitialRotations { rotations });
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
        Ok(InitialRotations::from_yaws(&yaws, &ups, world_up))
    }
}

/// The camera of every frame, as the manifest declares it (errors name the file and frame).
pub fn load_cameras(
    dir: &Path,
    mp: &Path,
    m: &Manifest,
    t: usize,
) -> Result<Vec<PinholeCamera>, BundleError> {
    let [w, h] = m.image_size;
    let normalized = match m.camera.units.as_str() {
        "pixels" => false,
        "normalized" => true,
        other => {
            return Err(BundleError::new(
                mp,
                Some("camera.units".into()),
                format!("{other:?}; expected \"pixels\" or \"normalized\""),
            ));
        }
    };
    let make = |k: [[f64; 3]; 3], file: &Path, f: usize| {
        let c = if normalized {
            PinholeCamera::from_normalized(k, w, h)
        } else {
            PinholeCamera::from_matrix(k)
        };
        c.map_err(|e| BundleError::new(file, Some(format!("frame {f}")), e.to_string()))
    };
    match &m.camera.intrinsics {
        Intrinsics::Inline(k) => (0..t).map(|f| make(*k, mp, f)).collect(),
        Intrinsics::File(rel) => {
            let (p, a) = read_array(dir, rel)?;
            shaped(&p, &a, &[Some(t), Some(3), Some(3)])?;
            let v = floats(&p, &a)?;
            (0..t)
                .map(|f| {
                    make(
                        [
                            [v[f * 9], v[f * 9 + 1], v[f * 9 + 2]],
                            [v[f * 9 + 3], v[f * 9 + 4], v[f * 9 + 5]],
                            [v[f * 9 + 6], v[f * 9 + 7], v[f * 9 + 8]],
                        ],
                        &p,
                        f,
                    )
                })
                .collect()
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn load_object(
    dir: &Path,
    mp: &Path,
    i: usize,
    spec: &ObjectSpec,
    pag_parts: &[String],
    m: &Manifest,
    axes: &Axes,
    alignment: &[Similarity],
    options: &LoadOptions,
    in_memory: &InMemoryFiles,
) -> Result<LoadedObject, BundleError> {
    let key = |k: &str| Some(format!("objects[{i}].{k}"));
    if !(spec.scale.is_finite() && spec.scale > 0.0) {
        return Err(BundleError::new(
            mp,
            key("scale"),
            format!("is {}; expected a positive number", spec.scale),
        ));
    }
    let up = parse_up(&spec.up).ok_or_else(|| {
        BundleError::new(
            mp,
            key("up"),
            format!("{:?}; expected one of +x -x +y -y +z -z", spec.up),
        )
    })?;
    let mesh_path = dir.join(&spec.mesh);
    let mut mesh = TriMesh::load_with(&mesh_path, m.allow_outside_paths)
        .map_err(|e| BundleError::new(&mesh_path, None, e.to_string()))?;
    mesh.scale(spec.scale as f32);
    let part_index = |name: &str| {
        pag_parts
            .iter()
            .position(|p| p == name)
            .map_or(-1, |p| p as i32)
    };

    // Face labels (PAG part indices), when the parts come from the mesh.
    let face_labels: Option<Vec<i32>> = match &spec.parts {
        None | Some(PartsSpec::PointLabels) => None,
        Some(PartsSpec::Names) => {
            let mut labelled = mesh.clone();
            labelled.label_faces_from_groups(pag_parts);
            labelled.face_labels()
        }
        Some(PartsSpec::FaceLabels { labels, parts }) => {
            let (p, a) = read_array(dir, labels)?;
            shaped(&p, &a, &[Some(mesh.triangles().len())])?;
            let v = ints(&p, &a)?;
            let map: Vec<i32> = parts.iter().map(|n| part_index(n)).collect();
            Some(
                v.iter()
                    .map(|&l| {
                        if l < 0 || l as usize >= map.len() {
                            -1
                        } else {
                            map[l as usize]
                        }
                    })
                    .collect(),
            )
        }
    };
    let (points, point_part) = match &spec.points {
        Some(ps) => {
            let (p, a) = read_array(dir, &ps.positions)?;
            shaped(&p, &a, &[None, Some(3)])?;
            let v = floats(&p, &a)?;
            let pts: Vec<DVec3> = rows3(&v).into_iter().map(|x| x * spec.scale).collect();
            if pts.is_empty() {
                return Err(BundleError::new(&p, None, "holds no points"));
            }
            let labels = match &ps.labels {
                None => vec![-1; pts.len()],
                Some(rel) => {
                    let (lp, la) = read_array(dir, rel)?;
                    shaped(&lp, &la, &[Some(pts.len())])?;
                    let map: Vec<i32> = ps.parts.iter().map(|n| part_index(n)).collect();
                    ints(&lp, &la)?
                        .iter()
                        .map(|&l| {
                            if l < 0 || l as usize >= map.len() {
                                -1
                            } else {
                                map[l as usize]
                            }
                        })
                        .collect()
                }
            };
            (pts, labels)
        }
        None => {
            if matches!(spec.parts, Some(PartsSpec::PointLabels)) {
                return Err(BundleError::new(
                    mp,
                    key("parts"),
                    "\"from\": \"point_labels\" needs a \"points\" entry with labels",
                ));
            }
            let samples = geom::sample_surface_even(&mesh, options.points_per_object, options.seed);
            let labels = samples
                .iter()
                .map(|s| face_labels.as_ref().map_or(-1, |f| f[s.triangle as usize]))
                .collect();
            (
                samples.iter().map(|s| s.position.as_dvec3()).collect(),
                labels,
            )
        }
    };
    let (sdf, sdf_source) = match &spec.sdf {
        Some(s) => {
            let (p, a) = read_array(dir, &s.path)?;
            if a.shape.len() != 3 {
                return Err(BundleError::new(
                    &p,
                    None,
                    format!("has shape {:?}, expected (D, D, D)", a.shape),
                ));
            }
            let grid = DistanceGrid::from_values(
                DVec3::from_array(s.min),
                DVec3::from_array(s.max),
                [a.shape[0], a.shape[1], a.shape[2]],
                a.to_f32(),
            )
            .map_err(|e| BundleError::new(&p, None, e.to_string()))?;
            (grid, format!("from {}", s.path))
        }
        None => {
            let sdf = MeshSdf::new(&mesh);
            let (lo, hi) = points.iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), &p| (lo.min(p), hi.max(p)),
            );
            let (lo, hi) = (
                lo - DVec3::splat(options.sdf_margin),
                hi + DVec3::splat(options.sdf_margin),
            );
            let n = options.sdf_nodes.max(2);
            let (grid, report) = DistanceGrid::signed_from_mesh(&sdf, lo, hi, [n, n, n])
                .map_err(|e| BundleError::new(&mesh_path, None, e.to_string()))?;
            (
                grid,
                format!("built {n}³ in {:.2} s; {}", report.seconds, sdf.report()),
            )
        }
    };
    // Observations (lifted form).
    let t = m.frame_count;
    let frames = match m.observations.objects.get(&spec.name) {
        // No lifted sets (or raw ones only, which `hoipage optimize` lifts before loading, and
        // which evaluation and viewing do not need): no observations.
        None => {
            vec![
                ObjectFrame {
                    part_points: vec![Vec::new(); pag_parts.len()],
                    part_pixels: vec![Vec::new(); pag_parts.len()],
                    ..Default::default()
                };
                t
            ]
        }
        Some(lifted) => load_lifted(dir, lifted, pag_parts, t, axes, alignment, in_memory)?,
    };
    Ok(LoadedObject {
        name: spec.name.clone(),
        mesh,
        up,
        parts: pag_parts.to_vec(),
        points,
        point_part,
        sdf,
        sdf_source,
        frames,
    })
}

/// The ragged point and pixel sets every lifted file holds (docs/bundle.md §6.2), read from
/// `in_memory` or the disk, with their offsets and values checked.
struct LiftedSets {
    path: PathBuf,
    npz: crate::npy::Npz,
    points: Vec<f64>,
    points_offsets: Vec<i64>,
    pixels: Vec<f64>,
    pixels_offsets: Vec<i64>,
}

fn read_lifted_sets(
    dir: &Path,
    rel: &str,
    t: usize,
    in_memory: &InMemoryFiles,
) -> Result<LiftedSets, BundleError> {
    let path = dir.join(rel);
    let npz = match in_memory.get(rel) {
        Some(bytes) => crate::npy::Npz::from_bytes(&path, bytes)?,
        None => crate::npy::Npz::read(&path)?,
    };
    let err = |array: &str, m: String| BundleError::new(&path, Some(array.to_string()), m);
    let (_, points) = npz.f64("points", &[None, Some(3)])?;
    let (_, points_offsets) = npz.i64("points_offsets", &[Some(t + 1)])?;
    let (_, pixels) = npz.f64("pixels", &[None, Some(2)])?;
    let (_, pixels_offsets) = npz.i64("pixels_offsets", &[Some(t + 1)])?;
    for (name, off, total) in [
        ("points_offsets", &points_offsets, points.len() / 3),
        ("pixels_offsets", &pixels_offsets, pixels.len() / 2),
    ] {
        if off[0] != 0 || off[t] as usize != total || off.windows(2).any(|w| w[1] < w[0]) {
            return Err(err(
                name,
                format!("must start at 0, never decrease and end at the row count {total}"),
            ));
        }
    }
    for (name, v, width) in [("points", &points, 3), ("pixels", &pixels, 2)] {
        if let Some(i) = v.iter().position(|v| !v.is_finite()) {
            return Err(err(
                name,
                format!("row {} holds a non-finite value", i / width),
            ));
        }
    }
    Ok(LiftedSets {
        path,
        npz,
        points,
        points_offsets,
        pixels,
        pixels_offsets,
    })
}

fn load_lifted(
    dir: &Path,
    spec: &LiftedObjectSpec,
    pag_parts: &[String],
    t: usize,
    axes: &Axes,
    alignment: &[Similarity],
    in_memory: &InMemoryFiles,
) -> Result<Vec<ObjectFrame>, BundleError> {
    let LiftedSets {
        path,
        npz: z,
        points: pts,
        points_offsets: po,
        pixels: pix,
        pixels_offsets: xo,
    } = read_lifted_sets(dir, &spec.path, t, in_memory)?;
    let err = |array: &str, m: String| BundleError::new(&path, Some(array.to_string()), m);
    let (n, mpx) = (pts.len() / 3, pix.len() / 2);
    let map: Vec<i32> = spec
        .parts
        .iter()
        .map(|p| {
            pag_parts
                .iter()
                .position(|q| q == p)
                .map_or(-2, |i| i as i32)
        })
        .collect();
    if let Some(bad) = spec.parts.iter().zip(&map).find(|(_, m)| **m == -2) {
        return Err(BundleError::new(
            &path,
            Some("parts".into()),
            format!(
                "part {:?} is not a part of this object in the PAG ({})",
                bad.0,
                pag_parts.join(", ")
            ),
        ));
    }
    let labels = |name: &str, rows: usize| -> Result<Vec<i32>, BundleError> {
        if !z.arrays.contains_key(name) {
            return Ok(vec![-1; rows]);
        }
        let (_, l) = z.i64(name, &[Some(rows)])?;
        l.iter()
            .map(|&v| {
                if v == -1 {
                    Ok(-1)
                } else if v >= 0 && (v as usize) < map.len() {
                    Ok(map[v as usize])
                } else {
                    Err(err(
                        name,
                        format!(
                            "label {v} is neither -1 nor an index into parts ({} names)",
                            map.len()
                        ),
                    ))
                }
            })
            .collect()
    };
    let flags = |name: &str, rows: usize| -> Result<Vec<bool>, BundleError> {
        if !z.arrays.contains_key(name) {
            return Ok(vec![true; rows]);
        }
        Ok(z.i64(name, &[Some(rows)])?
            .1
            .iter()
            .map(|&v| v != 0)
            .collect())
    };
    let (pp, xp) = (labels("points_part", n)?, labels("pixels_part", mpx)?);
    let (pin, xin) = (
        flags("points_in_object", n)?,
        flags("pixels_in_object", mpx)?,
    );
    Ok((0..t)
        .map(|f| {
            let mut frame = ObjectFrame {
                part_points: vec![Vec::new(); pag_parts.len()],
                part_pixels: vec![Vec::new(); pag_parts.len()],
                ..Default::default()
            };
            for r in po[f] as usize..po[f + 1] as usize {
                let y = axes.point_in(alignment[f].apply(DVec3::new(
                    pts[r * 3],
                    pts[r * 3 + 1],
                    pts[r * 3 + 2],
                )));
                if pin[r] {
                    frame.points.push(y);
                }
                if pp[r] >= 0 {
                    frame.part_points[pp[r] as usize].push(y);
                }
            }
            for r in xo[f] as usize..xo[f + 1] as usize {
                let q = DVec2::new(pix[r * 2], pix[r * 2 + 1]);
                if xin[r] {
                    frame.pixels.push(q);
                }
                if xp[r] >= 0 {
                    frame.part_pixels[xp[r] as usize].push(q);
                }
            }
            frame
        })
        .collect())
}

fn load_human(
    dir: &Path,
    mp: &Path,
    i: usize,
    spec: &HumanSpec,
    t: usize,
    axes: &Axes,
) -> Result<LoadedHuman, BundleError> {
    let key = |k: &str| Some(format!("humans[{i}].{k}"));
    if let Some(bm) = &spec.body_model {
        return load_model_human(dir, mp, i, spec, bm, t, axes);
    }
    if spec.motion.is_some() {
        return Err(BundleError::new(
            mp,
            key("motion"),
            "motion parameters need a \"body_model\" next to them",
        ));
    }
    let rel = spec.vertices.as_ref().ok_or_else(|| {
        BundleError::new(
            mp,
            key("vertices"),
            "missing; expected a (T, V, 3) array of per-frame vertices, or a \"body_model\" and \"motion\"",
        )
    })?;
    let (p, a) = read_array(dir, rel)?;
    shaped(&p, &a, &[Some(t), None, Some(3)])?;
    let v = floats(&p, &a)?;
    let vertex_count = a.shape[1];
    if vertex_count == 0 {
        return Err(BundleError::new(&p, None, "holds no vertices"));
    }
    let vertices = rows3(&v).into_iter().map(|x| axes.point_in(x)).collect();
    let lrel = spec.part_labels.as_ref().ok_or_else(|| {
        BundleError::new(
            mp,
            key("part_labels"),
            "missing; expected a (V,) array of body-part codes",
        )
    })?;
    let (lp, la) = read_array(dir, lrel)?;
    shaped(&lp, &la, &[Some(vertex_count)])?;
    let part_labels = ints(&lp, &la)?
        .iter()
        .map(|&c| match c {
            0..=12 | 255 => Ok(c as u8),
            _ => Err(BundleError::new(
                &lp,
                None,
                format!("body-part code {c} is not 0–12 or 255"),
            )),
        })
        .collect::<Result<Vec<u8>, _>>()?;
    let faces = match &spec.faces {
        None => None,
        Some(rel) => {
            let (fp, fa) = read_array(dir, rel)?;
            shaped(&fp, &fa, &[None, Some(3)])?;
            let f = ints(&fp, &fa)?;
            if let Some(bad) = f.iter().find(|&&x| x < 0 || x as usize >= vertex_count) {
                return Err(BundleError::new(
                    &fp,
                    None,
                    format!("index {bad} is not a vertex (there are {vertex_count})"),
                ));
            }
            Some(
                f.chunks_exact(3)
                    .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                    .collect(),
            )
        }
    };
    Ok(LoadedHuman {
        name: spec.name.clone(),
        vertices,
        vertex_count,
        faces,
        part_labels,
    })
}

/// A person given as a body model driven by motion parameters (`docs/bundle.md` §4).
fn load_model_human(
    dir: &Path,
    mp: &Path,
    i: usize,
    spec: &HumanSpec,
    bm: &crate::manifest::BodyModelSpec,
    t: usize,
    axes: &Axes,
) -> Result<LoadedHuman, BundleError> {
    let key = |k: &str| Some(format!("humans[{i}].{k}"));
    let body = match (bm.kind.as_str(), &bm.path) {
        ("hoipage-body", None) => crate::body::Body::shipped(),
        ("hoipage-body", Some(rel)) => {
            crate::body::Body::load(&dir.join(rel), body::Skeleton::HoipageBody)?
        }
        ("smplx", Some(rel)) => crate::body::Body::load(&dir.join(rel), body::Skeleton::Smplx)?,
        ("smplx", None) => {
            return Err(BundleError::new(
                mp,
                key("body_model.path"),
                "missing; SMPL-X files are licensed, so point to your own SMPLX_NEUTRAL.npz",
            ));
        }
        (other, _) => {
            return Err(BundleError::new(
                mp,
                key("body_model.kind"),
                format!("is \"{other}\"; expected \"smplx\" or \"hoipage-body\""),
            ));
        }
    };
    let rel = spec.motion.as_ref().ok_or_else(|| {
        BundleError::new(
            mp,
            key("motion"),
            "missing; a body model needs an .npz of motion parameters",
        )
    })?;
    let motion_path = dir.join(rel);
    let motion = crate::body::read_motion(&motion_path)?;
    if motion.frame_count() != t {
        return Err(BundleError::new(
            &motion_path,
            Some("global_orient".into()),
            format!("has {} frames; the bundle has {t}", motion.frame_count()),
        ));
    }
    let frames = body.pose_motion(&motion);
    let vertex_count = body.model.template.len();
    let vertices = frames
        .iter()
        .flatten()
        .map(|v| axes.point_in(v.as_dvec3()))
        .collect();
    Ok(LoadedHuman {
        name: spec.name.clone(),
        vertices,
        vertex_count,
        faces: Some(body.model.faces.clone()),
        part_labels: body.part_labels,
    })
}

/// Reads (O,T,4,4) world-from-object poses in declared axes into the internal frame.
pub fn read_poses(
    dir: &Path,
    rel: &str,
    objects: usize,
    t: usize,
    axes: &Axes,
) -> Result<Poses, BundleError> {
    let (p, a) = read_array(dir, rel)?;
    shaped(&p, &a, &[Some(objects), Some(t), Some(4), Some(4)])?;
    let v = floats(&p, &a)?;
    for o in 0..objects {
        for f in 0..t {
            let m = &v[(o * t + f) * 16..][..16];
            let at = || Some(format!("object {o}, frame {f}"));
            if m[12..16] != [0.0, 0.0, 0.0, 1.0] {
                return Err(BundleError::new(
                    &p,
                    at(),
                    format!(
                        "bottom row is {:?}; expected [0, 0, 0, 1] (a rigid 4×4 pose)",
                        &m[12..16]
                    ),
                ));
            }
            let r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
            crate::check::check_rotation(&r, rotation_tolerance(&a))
                .map_err(|e| BundleError::new(&p, at(), format!("rotation {e}")))?;
        }
    }
    Ok((0..objects)
        .map(|o| {
            (0..t)
                .map(|f| {
                    let (r, tr) = mat4(&v[(o * t + f) * 16..][..16]);
                    Pose {
                        rotation: axes.rotation_in(r),
                        translation: axes.point_in(tr),
                    }
                })
                .collect()
        })
        .collect())
}

/// What the video shows of one person in one frame (lifted form, docs/bundle.md §6.2).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HumanObservation {
    /// Observed 3D points in the **point-map frame** (not aligned), internal axes.
    pub points: Vec<DVec3>,
    /// Mask pixels `[column, row]`.
    pub pixels: Vec<DVec2>,
}

/// Reads a person's lifted observations (`observations.humans.<name>`), frame by frame; files in
/// `in_memory` are taken from there.
pub fn read_lifted_human(
    dir: &Path,
    spec: &LiftedHumanSpec,
    t: usize,
    axes: &Axes,
    in_memory: &InMemoryFiles,
) -> Result<Vec<HumanObservation>, BundleError> {
    let LiftedSets {
        points: pts,
        points_offsets: po,
        pixels: pix,
        pixels_offsets: xo,
        ..
    } = read_lifted_sets(dir, &spec.path, t, in_memory)?;
    Ok((0..t)
        .map(|f| HumanObservation {
            points: (po[f] as usize..po[f + 1] as usize)
                .map(|r| axes.point_in(DVec3::new(pts[r * 3], pts[r * 3 + 1], pts[r * 3 + 2])))
                .collect(),
            pixels: (xo[f] as usize..xo[f + 1] as usize)
                .map(|r| DVec2::new(pix[r * 2], pix[r * 2 + 1]))
                .collect(),
        })
        .collect())
}

/// Reads a (T,4,4) file of similarity transforms (`alignment`, docs/bundle.md §7), as given (in
/// the bundle's axes); errors name the file and the frame.
pub fn read_similarities(dir: &Path, rel: &str, t: usize) -> Result<Vec<Similarity>, BundleError> {
    let (p, a) = read_array(dir, rel)?;
    shaped(&p, &a, &[Some(t), Some(4), Some(4)])?;
    let v = floats(&p, &a)?;
    (0..t)
        .map(|f| {
            let (sr, tr) = mat4(&v[f * 16..f * 16 + 16]);
            let s = sr.determinant().cbrt();
            let r = sr * (1.0 / s);
            let orthogonal = (r.transpose() * r - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|e| e.abs() < 1e-4);
            if s.is_nan() || s <= 0.0 || !orthogonal {
                return Err(BundleError::new(
                    &p,
                    None,
                    format!("frame {f}: the transform is not a similarity (s·R with R a rotation, s > 0)"),
                ));
            }
            Ok(Similarity { scale: s, rotation: r, translation: tr })
        })
        .collect()
}
