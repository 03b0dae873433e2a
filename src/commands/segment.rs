//! `hoipage segment`: ground PAG part names on an object mesh, from multi-view part masks or from
//! the mesh's own group names (docs/segment.md).

use crate::fsutil::{open_output, write_atomic};
use anyhow::{Context, Result, anyhow, bail};
use bundle::npy::{encode_npy, read_npy};
use clap::Args;
use geom::query::ray::MeshRayCaster;
use geom::{KdTree, TriMesh, sample_surface};
use glam::DVec3;
use segment::{ObjectView, UNLABELED};
use std::path::{Path, PathBuf};

/// Flags of `hoipage segment`.
#[derive(Args, Debug)]
pub struct SegmentArgs {
    /// The object mesh (.obj, .gltf, .glb, .ply), in its own coordinates.
    pub mesh: PathBuf,
    /// The PAG's part names of this object, comma-separated ("handle,wheels,main compartment").
    #[arg(long, value_delimiter = ',')]
    pub parts: Vec<String>,
    /// Write the 8 views for a part detector into this new (or empty) folder: view_NNN.png, the
    /// visible sampled point of every pixel (view_NNN_points.npy) and the camera
    /// (view_NNN_camera.json).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["masks", "from_names"])]
    pub render: Option<PathBuf>,
    /// Vote the part masks in DIR/masks/PART/view_NNN.png onto the points of a folder that
    /// --render wrote.
    #[arg(long, value_name = "DIR", conflicts_with = "from_names")]
    pub masks: Option<PathBuf>,
    /// Label parts by the mesh's OBJ group or glTF node names instead of masks.
    #[arg(long)]
    pub from_names: bool,
    /// Write points.npy, labels.npy, labels.json and labels.ply into this new (or empty) folder.
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Replace an earlier views or labels folder that hoipage segment wrote at --render or -o
    /// (only when it holds nothing else: masks added to a views folder keep it; docs/outputs.md).
    #[arg(long)]
    pub force: bool,
    /// Also write the labelled points into this bundle's object entry (needs --object).
    #[arg(long, value_name = "BUNDLE", requires = "object")]
    pub bundle: Option<PathBuf>,
    /// The bundle object to label.
    #[arg(long)]
    pub object: Option<String>,
    /// Image size of the views, WIDTHxHEIGHT (the reference: 720x480).
    #[arg(long, default_value = "720x480")]
    pub size: String,
    /// Surface points sampled on the mesh.
    #[arg(long, default_value_t = 5000)]
    pub samples: usize,
    /// Seed of that sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Follow glTF buffer URIs that are absolute or leave the mesh's folder (refused by default).
    #[arg(long)]
    pub allow_outside_paths: bool,
    /// The mesh axis that points up: +x −x +y −y +z −z.
    #[arg(long, default_value = "+y", allow_hyphen_values = true)]
    pub up: String,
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

/// Runs the command.
pub fn run(args: SegmentArgs) -> Result<u8> {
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
        bail!("--parts names {:?} twice", dup.1);
    }
    if args.render.is_none() && args.masks.is_none() && !args.from_names {
        bail!("give one of --render DIR, --masks DIR or --from-names");
    }
    if args.render.is_none() && args.output.is_none() && args.bundle.is_none() {
        bail!("give -o DIR and/or --bundle BUNDLE --object NAME for the labels");
    }
    let mut inputs = vec![args.mesh.clone()];
    inputs.extend(args.masks.iter().cloned());
    inputs.extend(args.bundle.iter().cloned());
    let open = |dir: &PathBuf, kind| open_output(dir, kind, args.force, &inputs);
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
            bail!("--render needs --parts (the masks folder gets one subfolder per part)");
        }
        return render_views(&args, &mesh, &parts, out);
    }
    let (points, labels, parts, details) = if let Some(dir) = &args.masks {
        let (points, labels, parts, report) = vote_masks(dir, &parts)?;
        (points, labels, parts, serde_json::to_value(report)?)
    } else {
        if parts.is_empty() {
            bail!("--from-names needs --parts");
        }
        let samples = sample_surface(&mesh, args.samples, args.seed);
        let (labels, matches, unmatched) = segment::labels_from_names(&mesh, &parts, &samples);
        for m in matches.iter().filter(|m| m.groups.is_empty()) {
            eprintln!(
                "warning: no mesh group is named like the part {:?}; groups: {}",
                m.part,
                mesh.group_names.join(", ")
            );
        }
        let points = samples.iter().map(|s| s.position.as_dvec3()).collect();
        (
            points,
            labels,
            parts,
            serde_json::json!({"matches": matches, "unmatched_groups": unmatched}),
        )
    };
    let counts: serde_json::Map<String, serde_json::Value> = parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                p.clone(),
                labels.iter().filter(|&&l| l == i as i32).count().into(),
            )
        })
        .collect();
    let unlabeled = labels.iter().filter(|&&l| l == UNLABELED).count();
    let summary = serde_json::json!({
        "mesh": args.mesh, "parts": parts, "points": points.len(), "counts": counts,
        "unlabeled": unlabeled, "details": details,
    });
    let positions: Vec<f32> = points.iter().flat_map(|p| p.as_vec3().to_array()).collect();
    let labels64: Vec<i64> = labels.iter().map(|&l| l as i64).collect();
    if let Some(tmp) = labels_out {
        tmp.write_npy("points.npy", &[points.len(), 3], &positions)?;
        tmp.write_npy("labels.npy", &[labels.len()], &labels64)?;
        tmp.write_json("labels.json", &summary)?;
        tmp.write("labels.ply", coloured_ply(&points, &labels).as_bytes())?;
        let out = tmp.commit()?;
        eprintln!("wrote {}", out.display());
    }
    if let (Some(b), Some(name)) = (&args.bundle, &args.object) {
        write_into_bundle(b, name, &parts, &positions, &labels64)?;
    }
    for (p, n) in &counts {
        println!("{p:<24} {n:>7} points");
    }
    println!("{:<24} {unlabeled:>7} points", "(unlabeled)");
    Ok(crate::exit::OK)
}

fn render_views(
    args: &SegmentArgs,
    mesh: &TriMesh,
    parts: &[String],
    tmp: bundle::AtomicDir,
) -> Result<u8> {
    let (w, h) = crate::commands::render::parse_size(&args.size)?;
    let (w, h) = (w as usize, h as usize);
    let up = bundle::axes::parse_up(&args.up)
        .ok_or_else(|| anyhow!("--up {:?}: expected one of +x -x +y -y +z -z", args.up))?;
    let samples = sample_surface(mesh, args.samples, args.seed);
    if samples.is_empty() {
        bail!("{}: the mesh has no area to sample", args.mesh.display());
    }
    let points: Vec<DVec3> = samples.iter().map(|s| s.position.as_dvec3()).collect();
    let threshold = segment::nn_threshold(&points);
    let views = segment::reference_views(&points, up, w, h);
    let caster = MeshRayCaster::new(mesh);
    let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
    let mut renderer = viewer::render::Renderer::headless().map_err(|e| anyhow!(e))?;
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
        let img = renderer.read_image().map_err(|e| anyhow!(e))?;
        let name = view_name(v);
        img.save(tmp.root().join(format!("{name}.png")))
            .with_context(|| format!("cannot write {name}.png"))?;
        let map = segment::visible_points(&caster, &tree, view, threshold);
        tmp.write_npy(&format!("{name}_points.npy"), &[h, w], &map)?;
        tmp.write_json(&format!("{name}_camera.json"), &camera_json(view))?;
    }
    let positions: Vec<f32> = points.iter().flat_map(|p| p.as_vec3().to_array()).collect();
    tmp.write_npy("points.npy", &[points.len(), 3], &positions)?;
    for p in parts {
        std::fs::create_dir_all(tmp.root().join("masks").join(p))?;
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
    eprintln!(
        "wrote {} views of {} sampled points to {} on {}; put the detector's masks in {}/masks/<part>/view_NNN.png and run with --masks",
        views.len(),
        points.len(),
        dir.display(),
        renderer.adapter,
        dir.display()
    );
    Ok(crate::exit::OK)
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

fn vote_masks(dir: &Path, parts_flag: &[String]) -> Result<Voted> {
    let index_path = dir.join("segment.json");
    let index: RenderIndex =
        serde_json::from_str(&geom::file::read_to_string(&index_path).with_context(|| {
            format!(
                "cannot read {} (write the folder with --render first)",
                index_path.display()
            )
        })?)
        .with_context(|| format!("{}: not a segment index", index_path.display()))?;
    let parts = if parts_flag.is_empty() {
        index.parts.clone()
    } else {
        parts_flag.to_vec()
    };
    let pts_path = dir.join("points.npy");
    let a = read_npy(&pts_path).map_err(|e| anyhow!("{}: {}", pts_path.display(), e.message))?;
    if a.shape.len() != 2 || a.shape[1] != 3 {
        bail!(
            "{}: shape {:?}; expected (N, 3)",
            pts_path.display(),
            a.shape
        );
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
        let m = read_npy(&p).map_err(|e| anyhow!("{}: {}", p.display(), e.message))?;
        if m.shape != [h, w] {
            bail!("{}: shape {:?}; expected ({h}, {w})", p.display(), m.shape);
        }
        let ids = m
            .to_i64()
            .ok_or_else(|| anyhow!("{}: expected integers", p.display()))?;
        if let Some(bad) = ids.iter().find(|&&i| i < -2 || i >= points.len() as i64) {
            bail!(
                "{}: index {bad} is not a point of points.npy ({} points)",
                p.display(),
                points.len()
            );
        }
        visible.push(ids.into_iter().map(|i| i as i32).collect::<Vec<i32>>());
    }
    let masks_dir = dir.join("masks");
    if masks_dir.is_dir() {
        for entry in std::fs::read_dir(&masks_dir)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().to_string();
            if entry.path().is_dir() && !parts.contains(&name) {
                bail!(
                    "{}: {name:?} is not one of the parts ({})",
                    entry.path().display(),
                    parts.join(", ")
                );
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
                    .map_err(|e| anyhow!("{} (view {v}): {}", e.file.display(), e.message))?,
            );
        }
        if per_view.iter().all(|m| m.is_none()) {
            eprintln!(
                "warning: no mask for the part {part:?} in {}",
                masks_dir.join(part).display()
            );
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
) -> Result<()> {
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
            anyhow!(
                "--object {name:?}: the PAG {} has no such object",
                pag_path.display()
            )
        })?;
    if let Some(bad) = parts.iter().find(|p| !pag_parts.contains(p)) {
        bail!(
            "part {bad:?} is not a part of {name:?} in the PAG {} ({})",
            pag_path.display(),
            pag_parts.join(", ")
        );
    }
    let entry = manifest
        .objects
        .iter_mut()
        .find(|o| o.name == name)
        .ok_or_else(|| {
            anyhow!(
                "--object {name:?}: {} has no such object entry",
                manifest_path.display()
            )
        })?;
    let stem = bundle::write::file_stem(name);
    let (pos_rel, lab_rel) = (
        format!("objects/{stem}_points.npy"),
        format!("objects/{stem}_point_labels.npy"),
    );
    std::fs::create_dir_all(dir.join("objects"))?;
    write_atomic(
        &dir.join(&pos_rel),
        &encode_npy(&[positions.len() / 3, 3], positions),
    )?;
    write_atomic(&dir.join(&lab_rel), &encode_npy(&[labels.len()], labels))?;
    crate::fsutil::record_written(&dir, &[&pos_rel, &lab_rel]);
    entry.points = Some(bundle::manifest::PointsSpec {
        positions: pos_rel,
        labels: Some(lab_rel),
        parts: parts.to_vec(),
    });
    entry.parts = Some(bundle::manifest::PartsSpec::PointLabels);
    pipeline::fs::write_manifest(&manifest_path, &manifest)?;
    eprintln!(
        "wrote the labelled points of {name:?} into {}",
        manifest_path.display()
    );
    Ok(())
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
