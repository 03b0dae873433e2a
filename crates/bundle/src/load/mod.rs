//! Loading a bundle: every file the manifest names, checked and converted into hoipage's
//! internal frame (docs/bundle.md §10). One module per kind of file; the solver's problem is
//! built from the result one level up (`optim::from_bundle`), so that this crate knows only
//! file formats.

mod arrays;
mod cameras;
mod external;
mod graph;
mod humans;
mod objects;
mod observations;
mod poses;
#[cfg(test)]
mod tests;
pub mod vertex_labels;

pub use crate::error::BundleError;
pub use arrays::{BundleFiles, InMemoryFiles};
pub use cameras::{load_cameras, read_similarities};
pub use external::ExternalMotion;
pub use graph::read_pag;
pub use observations::{HumanObservation, ObjectObservation, read_lifted_human};
pub use poses::{InitialCandidates, read_poses};

use crate::axes::Axes;
use crate::manifest::Manifest;
use geom::mesh::TriMesh;
use geom::{DistanceGrid, PinholeCamera, Poses, Similarity};
use glam::DVec3;
use graph::match_entries;
use humans::load_human;
use objects::load_object;
use std::path::{Path, PathBuf};

/// What every loader of one bundle reads from: its files, manifest, axes and load options.
pub(crate) struct LoadContext<'a> {
    /// The bundle's files.
    pub files: BundleFiles<'a>,
    /// `scene.json`, for messages about manifest keys.
    pub manifest_path: &'a Path,
    /// The manifest.
    pub manifest: &'a Manifest,
    /// The declared axes.
    pub axes: Axes,
    /// Sampling and grid choices.
    pub options: &'a LoadOptions,
}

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
    /// Canonical forward axis (perpendicular to `up`): at yaw 0 it faces the camera.
    pub forward: DVec3,
    /// What loading the part labels had to decide (ties, repeated vertices), for the user.
    pub label_notes: Vec<String>,
    /// Part names, in PAG order.
    pub parts: Vec<String>,
    /// Canonical points.
    pub points: Vec<DVec3>,
    /// PAG part index of each point, `-1` unlabeled.
    pub point_part: Vec<i32>,
    /// PAG part index of each mesh triangle (`-1` unlabeled) when the parts come from the mesh
    /// (its groups or face labels); `None` when they are known only by labelled points.
    pub face_part: Option<Vec<i32>>,
    /// Signed distance grid.
    pub sdf: DistanceGrid,
    /// How the SDF was obtained (file, or the mesh check's report).
    pub sdf_source: String,
    /// Observations per frame, internal world frame.
    pub frames: Vec<ObjectObservation>,
}

impl LoadedObject {
    /// The PAG part index of every mesh triangle (`-1` where none), for colouring by part:
    /// the mesh's own parts (groups or face labels) where it has them, else those of the
    /// labelled points, each triangle taking the part of the labelled point nearest its
    /// centroid.
    pub fn triangle_parts(&self) -> Vec<i32> {
        if let Some(f) = &self.face_part {
            return f.clone();
        }
        let labelled: Vec<(usize, [f64; 3])> = self
            .points
            .iter()
            .zip(&self.point_part)
            .enumerate()
            .filter(|(_, (_, part))| **part >= 0)
            .map(|(i, (p, _))| (i, p.to_array()))
            .collect();
        let tris = self.mesh.triangles();
        if labelled.is_empty() {
            return vec![-1; tris.len()];
        }
        let tree = geom::KdTree::<3>::new(&labelled.iter().map(|(_, p)| *p).collect::<Vec<_>>());
        let pos = self.mesh.positions();
        tris.iter()
            .map(|t| {
                let c = t
                    .iter()
                    .map(|&i| pos.get(i as usize).map_or(DVec3::ZERO, |p| p.as_dvec3()))
                    .sum::<DVec3>()
                    / 3.0;
                tree.nearest(&c.to_array())
                    .map_or(-1, |(k, _)| self.point_part[labelled[k].0])
            })
            .collect()
    }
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
    /// The SMPL-X parameters that posed the vertices, in the bundle's declared world axes
    /// (from the motion file, or the placed clip); `None` for people given as vertices.
    pub motion: Option<body::SmplxMotion>,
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

        let pag_path = dir.join(&m.pag);
        let pag = read_pag(&pag_path)?;
        match_entries(mp, m, &pag)?;

        crate::check::check_names(mp, m)?;

        // Camera.
        let files = BundleFiles {
            dir: &dir,
            in_memory,
        };
        let cameras = load_cameras(files, mp, m, t)?;
        // Alignment.
        let alignment = match &m.alignment {
            None => vec![Similarity::IDENTITY; t],
            Some(rel) => read_similarities(files, rel, t)?,
        };

        let ctx = LoadContext {
            files,
            manifest_path: mp,
            manifest: m,
            axes,
            options,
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
                load_object(&ctx, i, spec, &pag_obj.parts, &alignment)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let humans = m
            .humans
            .iter()
            .enumerate()
            .map(|(i, spec)| load_human(&ctx, i, spec))
            .collect::<Result<Vec<_>, _>>()?;
        let ground_truth = match &m.ground_truth {
            None => None,
            Some(g) => Some(read_poses(files, &g.poses, m.objects.len(), t, &axes)?),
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
}
