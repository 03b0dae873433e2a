//! Grounding PAG part names on an object mesh (HOI-PAGE §3.2, docs/segment.md): render the 8
//! views a part detector needs, vote its masks back onto sampled surface points, or read the
//! parts from the mesh's own group names; labels go to a folder and/or a bundle's object entry.

use crate::error::{PipelineError, Result};
use crate::fs::{open_output, record_written, write_manifest};
use crate::progress::Progress;
use bundle::npy::{encode_npy, read_npy};
use bundle::write::write_in_place;
use geom::query::ray::MeshRayCaster;
use geom::{KdTree, TriMesh, sample_surface};
use glam::DVec3;
use segment::{ObjectView, UNLABELED};
use std::path::{Path, PathBuf};

/// An option or input the caller must fix, as a [`PipelineError::Options`].
macro_rules! opt_fmt {
    ($($t:tt)*) => {
        PipelineError::Options(format!($($t)*))
    };
}

/// What to ground, and where the labels go (the flags of `hoipage segment`).
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentOptions {
    /// The object mesh (.obj, .gltf, .glb, .ply), in its own coordinates.
    pub mesh: PathBuf,
    /// The PAG's part names of this object.
    pub parts: Vec<String>,
    /// Write the 8 views for a part detector into this new (or empty) folder.
    pub render: Option<PathBuf>,
    /// Vote the part masks of a folder that `render` wrote.
    pub masks: Option<PathBuf>,
    /// Label parts by the mesh's OBJ group or glTF node names instead of masks.
    pub from_names: bool,
    /// Label parts from per-vertex labels of the mesh file (docs/bundle.md §3): a (V,) int
    /// `.npy` indexing `parts`, or a JSON `{"part": [vertex indices]}`.
    pub from_vertex_labels: Option<PathBuf>,
    /// Write points.npy, labels.npy, labels.json and labels.ply into this new (or empty) folder.
    pub output: Option<PathBuf>,
    /// Replace an earlier views or labels folder hoipage segment wrote.
    pub force: bool,
    /// Also write the labelled points into this bundle's object entry (with `object`).
    pub bundle: Option<PathBuf>,
    /// The bundle object to label.
    pub object: Option<String>,
    /// Image size of the views in pixels (the reference: 720 × 480).
    pub size: (u32, u32),
    /// Surface points sampled on the mesh.
    pub samples: usize,
    /// Seed of that sampling.
    pub seed: u64,
    /// Follow glTF buffer URIs that are absolute or leave the mesh's folder.
    pub allow_outside_paths: bool,
    /// The mesh axis that points up: +x −x +y −y +z −z.
    pub up: String,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        SegmentOptions {
            mesh: PathBuf::new(),
            parts: Vec::new(),
            render: None,
            masks: None,
            from_names: false,
            from_vertex_labels: None,
            output: None,
            force: false,
            bundle: None,
            object: None,
            size: (720, 480),
            samples: 5000,
            seed: 0,
            allow_outside_paths: false,
            up: "+y".into(),
        }
    }
}

/// What [`segment()`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentOutcome {
    /// The views were written for a detector.
    Views {
        /// The views folder, in place.
        dir: PathBuf,
        /// How many views.
        views: usize,
        /// How many sampled points they index.
        points: usize,
        /// The adapter that drew them.
        adapter: String,
    },
    /// Points were labelled.
    Labels {
        /// Points per part, in part order.
        counts: Vec<(String, usize)>,
        /// Points with no part.
        unlabeled: usize,
        /// The labels folder, when one was asked for.
        labels_dir: Option<PathBuf>,
        /// The updated bundle manifest, when a bundle was given.
        bundle_manifest: Option<PathBuf>,
    },
}

/// What `--render` leaves for `--masks`.
#[derive(serde::Serialize, serde::Deserialize)]
struct RenderIndex {
    mesh: String,
    parts: Vec<String>,
    samples: usize,
    seed: u64,
    threshold: f64,
    size: [usize; 2],
    views: usize,
    masks: String,
}

fn view_name(v: usize) -> String {
    format!("view_{v:03}")
}

/// Grounds the parts: renders the views (`options.render`), or votes the masks of a views
/// folder (`options.masks`), or reads the mesh's group names (`options.from_names`); labels go
/// to `options.output` and/or the bundle's object entry. Every output folder is claimed before
/// the work.
pub fn segment(options: &SegmentOptions, progress: &dyn Progress) -> Result<SegmentOutcome> {
    let args = options;
    let parts: Vec<String> = args
        .parts
        .iter()
        .map(|p| p.trim().to_string())
        .filter(|p| !p.is_empty())
        .collect();
    if let Some(dup) = parts
        .iter()
        .enumerate()
        .find(|(i, p)| parts[..*i].contains(p))
    {
        return Err(opt_fmt!("--parts names {:?} twice", dup.1));
    }
    if args.render.is_none()
        && args.masks.is_none()
        && !args.from_names
        && args.from_vertex_labels.is_none()
    {
        return Err(opt_fmt!(
            "give one of --render DIR, --masks DIR, --from-names or --from-vertex-labels FILE"
        ));
    }
    if args.render.is_none() && args.output.is_none() && args.bundle.is_none() {
        return Err(opt_fmt!(
            "give -o DIR and/or --bundle BUNDLE --object NAME for the labels"
        ));
    }
    let mut inputs = vec![args.mesh.clone()];
    inputs.extend(args.masks.iter().cloned());
    inputs.extend(args.from_vertex_labels.iter().cloned());
    inputs.extend(args.bundle.iter().cloned());
    let open = |dir: &PathBuf, kind| open_output(dir, kind, args.force, &inputs, progress);
    let render_out = args
        .render
        .as_ref()
        .map(|d| open(d, bundle::OutputKind::SegmentViews))
        .transpose()?;
    let labels_out = args
        .output
        .as_ref()
        .map(|d| open(d, bundle::OutputKind::SegmentLabels))
        .transpose()?;
    let mesh = TriMesh::load_with(&args.mesh, args.allow_outside_paths)?;
    if let Some(out) = render_out {
        if parts.is_empty() {
            return Err(opt_fmt!(
                "--render needs --parts (the masks folder gets one subfolder per part)"
            ));
        }
        return render_views(args, &mesh, &parts, out);
    }
    let (points, labels, parts, details) = if let Some(dir) = &args.masks {
        let (points, labels, parts, report) = vote_masks(dir, &parts, progress)?;
        (
            points,
            labels,
            parts,
            serde_json::to_value(report).unwrap_or_default(),
        )
    } else if let Some(file) = &args.from_vertex_labels {
        let (labels, parts, details) =
            labels_from_vertex_file(&args.mesh, &mesh, file, &parts, progress)?;
        let samples = sample_surface(&mesh, args.samples, args.seed);
        let points = samples.iter().map(|s| s.position.as_dvec3()).collect();
        let labels = samples
            .iter()
            .map(|s| labels[s.triangle as usize])
            .collect();
        (points, labels, parts, details)
    } else {
        if parts.is_empty() {
            return Err(opt_fmt!("--from-names needs --parts"));
        }
        let samples = sample_surface(&mesh, args.samples, args.seed);
        let (labels, matches, unmatched) = segment::labels_from_names(&mesh, &parts, &samples);
        for m in matches.iter().filter(|m| m.groups.is_empty()) {
            progress.warn(&format!(
                "warning: no mesh group is named like the part {:?}; groups: {}",
                m.part,
                mesh.group_names.join(", ")
            ));
        }
        let points = samples.iter().map(|s| s.position.as_dvec3()).collect();
        (
            points,
            labels,
            parts,
            serde_json::json!({"matches": matches, "unmatched_groups": unmatched}),
        )
    };
    let counts: Vec<(String, usize)> = parts
        .iter()
        .enumerate()
        .map(|(i, p)| (p.clone(), labels.iter().filter(|&&l| l == i as i32).count()))
        .collect();
    let counts_json: serde_json::Map<String, serde_json::Value> = counts
        .iter()
        .map(|(p, n)| (p.clone(), (*n).into()))
        .collect();
    let unlabeled = labels.iter().filter(|&&l| l == UNLABELED).count();
    let summary = serde_json::json!({
        "mesh": args.mesh, "parts": parts, "points": points.len(), "counts": counts_json,
        "unlabeled": unlabeled, "details": details,
    });
    let positions: Vec<f32> = points.iter().flat_map(|p| p.as_vec3().to_array()).collect();
    let labels64: Vec<i64> = labels.iter().map(|&l| l as i64).collect();
    let mut labels_dir = None;
    if let Some(tmp) = labels_out {
        tmp.write_npy("points.npy", &[points.len(), 3], &positions)?;
        tmp.write_npy("labels.npy", &[labels.len()], &labels64)?;
        tmp.write_json("labels.json", &summary)?;
        tmp.write("labels.ply", coloured_ply(&points, &labels).as_bytes())?;
        labels_dir = Some(tmp.commit()?);
    }
    let mut bundle_manifest = None;
    if let (Some(b), Some(name)) = (&args.bundle, &args.object) {
        bundle_manifest = Some(write_into_bundle(
            b, name, &parts, &positions, &labels64, progress,
        )?);
    }
    Ok(SegmentOutcome::Labels {
        counts,
        unlabeled,
        labels_dir,
        bundle_manifest,
    })
}

/// Face labels (indices into the returned parts) from a per-vertex label file of the mesh file.
/// The JSON form names its parts; `parts`, when given, keeps and orders them (other names become
/// unlabeled). The `.npy` form needs `parts` for its label names.
fn labels_from_vertex_file(
    mesh_path: &Path,
    mesh: &TriMesh,
    file: &Path,
    parts: &[String],
    progress: &dyn Progress,
) -> Result<(Vec<i32>, Vec<String>, serde_json::Value)> {
    let positions = geom::mesh::vertex_labels::file_vertex_positions(mesh_path)?;
    let bytes =
        geom::file::read(file).map_err(|e| opt_fmt!("{}: cannot read: {e}", file.display()))?;
    let is_json = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let given: &[String] = if is_json { &[] } else { parts };
    if !is_json && parts.is_empty() {
        return Err(opt_fmt!(
            "--from-vertex-labels with an .npy needs --parts, the names of its labels"
        ));
    }
    let read =
        bundle::load::vertex_labels::parse_vertex_labels(file, &bytes, positions.len(), given)?;
    let faces = geom::mesh::vertex_labels::faces_from_vertex_labels(mesh, &positions, &read.labels)
        .map_err(|e| opt_fmt!("{}: {e}", mesh_path.display()))?;
    let out_parts: Vec<String> = if parts.is_empty() {
        read.parts.clone()
    } else {
        parts.to_vec()
    };
    let map: Vec<i32> = read
        .parts
        .iter()
        .map(|n| {
            out_parts
                .iter()
                .position(|p| p == n)
                .map_or(UNLABELED, |i| i as i32)
        })
        .collect();
    for (n, _) in read
        .parts
        .iter()
        .zip(&map)
        .filter(|(_, m)| **m == UNLABELED)
    {
        progress.warn(&format!(
            "warning: {}: part {n:?} is not in --parts; its vertices are unlabeled",
            file.display()
        ));
    }
    for p in out_parts.iter().filter(|p| !read.parts.contains(p)) {
        progress.warn(&format!(
            "warning: {}: no vertex is labelled {p:?}",
            file.display()
        ));
    }
    let labels = faces
        .faces
        .iter()
        .map(|&l| if l < 0 { UNLABELED } else { map[l as usize] })
        .collect();
    let details = serde_json::json!({
        "vertex_labels": file, "file_parts": read.parts, "repeated_vertices": read.repeated,
        "tied_faces": faces.tied_faces, "conflicting_vertices": faces.conflicting_vertices,
    });
    Ok((labels, out_parts, details))
}

fn render_views(
    args: &SegmentOptions,
    mesh: &TriMesh,
    parts: &[String],
    tmp: bundle::AtomicDir,
) -> Result<SegmentOutcome> {
    let (w, h) = args.size;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(opt_fmt!("--size {w}x{h}: each side must be 1..8192"));
    }
    let (w, h) = (w as usize, h as usize);
    let up = bundle::axes::parse_up(&args.up)
        .ok_or_else(|| opt_fmt!("--up {:?}: expected one of +x -x +y -y +z -z", args.up))?;
    let samples = sample_surface(mesh, args.samples, args.seed);
    if samples.is_empty() {
        return Err(opt_fmt!(
            "{}: the mesh has no area to sample",
            args.mesh.display()
        ));
    }
    let points: Vec<DVec3> = samples.iter().map(|s| s.position.as_dvec3()).collect();
    let threshold = segment::nn_threshold(&points);
    let views = segment::reference_views(&points, up, w, h);
    let caster = MeshRayCaster::new(mesh);
    let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
    let mut renderer = viewer::render::Renderer::headless()?;
    let mut geometry = viewer::scene::FrameGeometry::default();
    for (p, n) in segment::views::flat_triangles(mesh) {
        geometry.triangles.push(viewer::scene::Vertex {
            pos: p.to_array(),
            normal: n.to_array(),
            colour: [0.72, 0.72, 0.70],
        });
    }
    let radius = views[0].distance / 4.0;
    for (v, view) in views.iter().enumerate() {
        let near = (view.distance - 2.0 * radius).max(view.distance * 0.01);
        renderer.draw(
            &geometry,
            view.view_proj(near, view.distance + 2.0 * radius),
            (w as u32, h as u32),
        );
        let img = renderer
            .read_image()
            .map_err(|e| PipelineError::Failed(e.to_string()))?;
        let name = view_name(v);
        let png = tmp.root().join(format!("{name}.png"));
        img.save(&png).map_err(|e| PipelineError::Write {
            path: png.clone(),
            message: e.to_string(),
        })?;
        let map = segment::visible_points(&caster, &tree, view, threshold);
        tmp.write_npy(&format!("{name}_points.npy"), &[h, w], &map)?;
        tmp.write_json(&format!("{name}_camera.json"), &camera_json(view))?;
    }
    let positions: Vec<f32> = points.iter().flat_map(|p| p.as_vec3().to_array()).collect();
    tmp.write_npy("points.npy", &[points.len(), 3], &positions)?;
    for p in parts {
        let d = tmp.root().join("masks").join(p);
        std::fs::create_dir_all(&d).map_err(|e| PipelineError::Write {
            path: d.clone(),
            message: format!("cannot create: {e}"),
        })?;
    }
    let index = RenderIndex {
        mesh: args.mesh.display().to_string(),
        parts: parts.to_vec(),
        samples: args.samples,
        seed: args.seed,
        threshold,
        size: [w, h],
        views: views.len(),
        masks: "masks/<part>/view_NNN.png: one binary PNG per part and view, non-zero = part; a missing file = no detection".into(),
    };
    tmp.write_json("segment.json", &index)?;
    let dir = tmp.commit()?;
    Ok(SegmentOutcome::Views {
        dir,
        views: views.len(),
        points: points.len(),
        adapter: renderer.adapter.to_string(),
    })
}

fn camera_json(v: &ObjectView) -> serde_json::Value {
    serde_json::json!({
        "width": v.width, "height": v.height,
        "fx": v.camera.fx, "fy": v.camera.fy, "cx": v.camera.cx, "cy": v.camera.cy,
        "camera_from_object": v.camera_from_object(),
        "eye": v.eye.to_array(),
        "azimuth_deg": v.azimuth_deg, "elevation_deg": v.elevation_deg, "distance": v.distance,
        "axes": "OpenCV: x right, y down, z forward; pixel (0, 0) is the centre of the top-left pixel",
        "points_map": "view_NNN_points.npy: (H, W) int32, the index into points.npy seen at each pixel; -1 background, -2 surface with no sample nearby",
    })
}

type Voted = (Vec<DVec3>, Vec<i32>, Vec<String>, segment::VoteReport);

fn vote_masks(dir: &Path, parts_flag: &[String], progress: &dyn Progress) -> Result<Voted> {
    let index_path = dir.join("segment.json");
    let text = geom::file::read_to_string(&index_path).map_err(|e| {
        opt_fmt!(
            "cannot read {} (write the folder with --render first): {e}",
            index_path.display()
        )
    })?;
    let index: RenderIndex = serde_json::from_str(&text)
        .map_err(|e| opt_fmt!("{}: not a segment index: {e}", index_path.display()))?;
    let parts = if parts_flag.is_empty() {
        index.parts.clone()
    } else {
        parts_flag.to_vec()
    };
    let pts_path = dir.join("points.npy");
    let a = read_npy(&pts_path).map_err(bundle::BundleError::from)?;
    if a.shape.len() != 2 || a.shape[1] != 3 {
        return Err(opt_fmt!(
            "{}: shape {:?}; expected (N, 3)",
            pts_path.display(),
            a.shape
        ));
    }
    let points: Vec<DVec3> = a
        .to_f64()
        .chunks(3)
        .map(|p| DVec3::new(p[0], p[1], p[2]))
        .collect();
    let [w, h] = index.size;
    let mut visible = Vec::with_capacity(index.views);
    for v in 0..index.views {
        let p = dir.join(format!("{}_points.npy", view_name(v)));
        let m = read_npy(&p).map_err(bundle::BundleError::from)?;
        if m.shape != [h, w] {
            return Err(opt_fmt!(
                "{}: shape {:?}; expected ({h}, {w})",
                p.display(),
                m.shape
            ));
        }
        let ids = m
            .to_i64()
            .ok_or_else(|| opt_fmt!("{}: expected integers", p.display()))?;
        if let Some(bad) = ids.iter().find(|&&i| i < -2 || i >= points.len() as i64) {
            return Err(opt_fmt!(
                "{}: index {bad} is not a point of points.npy ({} points)",
                p.display(),
                points.len()
            ));
        }
        visible.push(ids.into_iter().map(|i| i as i32).collect::<Vec<i32>>());
    }
    let masks_dir = dir.join("masks");
    if masks_dir.is_dir() {
        let unreadable = |e: std::io::Error| opt_fmt!("{}: cannot list: {e}", masks_dir.display());
        for entry in std::fs::read_dir(&masks_dir).map_err(unreadable)? {
            let entry = entry.map_err(unreadable)?;
            let name = entry.file_name().to_string_lossy().to_string();
            if entry.path().is_dir() && !parts.contains(&name) {
                return Err(opt_fmt!(
                    "{}: {name:?} is not one of the parts ({})",
                    entry.path().display(),
                    parts.join(", ")
                ));
            }
        }
    }
    let mut masks = Vec::with_capacity(parts.len());
    for part in &parts {
        let mut per_view = Vec::with_capacity(index.views);
        for v in 0..index.views {
            let p = masks_dir.join(part).join(format!("{}.png", view_name(v)));
            per_view.push(
                lift::images::read_mask(&p, v, [w, h])
                    .map_err(|e| opt_fmt!("{} (view {v}): {}", e.file.display(), e.message))?,
            );
        }
        if per_view.iter().all(|m| m.is_none()) {
            progress.warn(&format!(
                "warning: no mask for the part {part:?} in {}",
                masks_dir.join(part).display()
            ));
        }
        masks.push(per_view);
    }
    let (labels, report) = segment::vote(&points, &visible, &masks, index.threshold);
    Ok((points, labels, parts, report))
}

fn write_into_bundle(
    b: &Path,
    name: &str,
    parts: &[String],
    positions: &[f32],
    labels: &[i64],
    progress: &dyn Progress,
) -> Result<PathBuf> {
    let (dir, manifest_path) = bundle::manifest_location(b);
    let mut manifest = bundle::read_manifest(&manifest_path)?;
    let pag_path = dir.join(&manifest.pag);
    let pag = bundle::read_pag(&pag_path)?;
    let pag_parts = pag
        .objects
        .iter()
        .find(|o| o.name == name)
        .map(|o| o.parts.clone())
        .ok_or_else(|| {
            opt_fmt!(
                "--object {name:?}: the PAG {} has no such object",
                pag_path.display()
            )
        })?;
    if let Some(bad) = parts.iter().find(|p| !pag_parts.contains(p)) {
        return Err(opt_fmt!(
            "part {bad:?} is not a part of {name:?} in the PAG {} ({})",
            pag_path.display(),
            pag_parts.join(", ")
        ));
    }
    let entry = manifest
        .objects
        .iter_mut()
        .find(|o| o.name == name)
        .ok_or_else(|| {
            opt_fmt!(
                "--object {name:?}: {} has no such object entry",
                manifest_path.display()
            )
        })?;
    let stem = bundle::write::file_stem(name);
    let (pos_rel, lab_rel) = (
        format!("objects/{stem}_points.npy"),
        format!("objects/{stem}_point_labels.npy"),
    );
    std::fs::create_dir_all(dir.join("objects")).map_err(|e| PipelineError::Write {
        path: dir.join("objects"),
        message: format!("cannot create: {e}"),
    })?;
    write_in_place(
        &dir.join(&pos_rel),
        &encode_npy(&[positions.len() / 3, 3], positions),
    )?;
    write_in_place(&dir.join(&lab_rel), &encode_npy(&[labels.len()], labels))?;
    record_written(&dir, &[&pos_rel, &lab_rel], progress);
    entry.points = Some(bundle::manifest::PointsSpec {
        positions: pos_rel,
        labels: Some(lab_rel),
        parts: parts.to_vec(),
    });
    entry.parts = Some(bundle::manifest::PartsSpec::PointLabels);
    write_manifest(&manifest_path, &manifest)?;
    Ok(manifest_path)
}

/// An ASCII PLY of the points coloured by part (grey: unlabeled), for a quick look.
fn coloured_ply(points: &[DVec3], labels: &[i32]) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    );
    for (p, &l) in points.iter().zip(labels) {
        let c = if l < 0 {
            [128, 128, 128]
        } else {
            body::parts::PART_PALETTE[l as usize % body::parts::PART_PALETTE.len()]
                .map(|v| (v * 255.0).round() as u8)
        };
        s.push_str(&format!(
            "{} {} {} {} {} {}\n",
            p.x as f32, p.y as f32, p.z as f32, c[0], c[1], c[2]
        ));
    }
    s
}
