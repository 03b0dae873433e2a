//! From a posed scene to a bundle: the camera, the people (the shipped body and their motion),
//! the object meshes, the ground truth, the PAG, and simulated upstream observations with
//! realistic errors (`docs/synth.md`).

use crate::objects::to_obj;
use crate::raster::{Frame, Hit};
use crate::scenes::PosedScene;
use crate::{NoiseSettings, ObservationForm};
use bundle::AtomicDir;
use bundle::npy::NpzWriter;
use geom::{PinholeCamera, Rng};
use glam::{DMat3, DQuat, DVec3};
use image::ImageEncoder;
use std::path::PathBuf;

/// Image size of the virtual camera.
pub const IMAGE_SIZE: (usize, usize) = (640, 480);

/// The virtual camera: intrinsics and the camera-from-world transform of the y-up scene.
#[derive(Debug, Clone, Copy)]
pub struct SceneCamera {
    /// Intrinsics in pixels.
    pub intrinsics: PinholeCamera,
    /// Camera-from-world rotation (rows: right, down, forward).
    pub rotation: DMat3,
    /// Camera centre in the world.
    pub centre: DVec3,
}

impl SceneCamera {
    /// A level camera 1.1 m high, `distance` from `target`, at `azimuth_deg` about +y from
    /// the direction `facing` (a unit vector on the ground).
    pub fn looking_at(
        target: DVec3,
        facing: DVec3,
        distance: f64,
        azimuth_deg: f64,
    ) -> SceneCamera {
        let dir = DMat3::from_rotation_y(azimuth_deg.to_radians()) * facing;
        let centre = DVec3::new(target.x, 1.1, target.z) + dir * distance;
        let mut forward = target - centre;
        forward.y = 0.0;
        let forward = forward.normalize();
        let down = -DVec3::Y;
        let right = down.cross(forward);
        SceneCamera {
            intrinsics: PinholeCamera {
                fx: 600.0,
                fy: 600.0,
                cx: (IMAGE_SIZE.0 as f64 - 1.0) / 2.0,
                cy: (IMAGE_SIZE.1 as f64 - 1.0) / 2.0,
            },
            rotation: DMat3::from_cols(right, down, forward).transpose(),
            centre,
        }
    }

    /// A world point in the camera frame.
    pub fn point(&self, p: DVec3) -> DVec3 {
        self.rotation * (p - self.centre)
    }
}

/// The camera a scene is filmed with.
pub fn scene_camera(scene: &PosedScene) -> SceneCamera {
    let mut sum = DVec3::ZERO;
    let mut n = 0.0f64;
    for p in &scene.people {
        for t in &p.motion.transl {
            sum += *t;
            n += 1.0;
        }
    }
    for o in &scene.objects {
        for (_, t) in &o.poses {
            sum += *t;
            n += 1.0;
        }
    }
    let target = sum / n.max(1.0);
    let heading = scene.spec.people[0].heading_deg.to_radians();
    let facing = DVec3::new(heading.sin(), 0.0, heading.cos());
    let (distance, azimuth) = scene.spec.camera;
    SceneCamera::looking_at(target, facing, distance, azimuth)
}

/// Body-part names by code (the PAG vocabulary).
fn body_part_name(code: u8) -> &'static str {
    pag::BodyPart::from_code(code).map_or("torso", |b| b.name())
}

/// Writes the bundle of `scene` into the opened folder `out`, moves it into place and returns
/// the manifest's path.
pub fn write_bundle(
    out: AtomicDir,
    scene: &PosedScene,
    noise: &NoiseSettings,
    seed: u64,
    shipped: &bundle::body::Body,
    form: ObservationForm,
    video: bool,
) -> Result<PathBuf, bundle::BundleError> {
    let cam = scene_camera(scene);
    let k = cam.intrinsics;
    let frames = scene.people.first().map_or(0, |p| p.vertices.len());
    let j0 = shipped.model.shape(&[]).joints[body::Skeleton::HoipageBody.smplx_root()];

    // People: the shipped body and their motion in the camera frame.
    let mut humans = Vec::new();
    for p in &scene.people {
        let rel = format!("humans/{}_motion.npz", bundle::write::file_stem(&p.name));
        // The scene's world is y-up, its floor at y = 0.
        let mut motion = p.motion.clone();
        for t in &mut motion.transl {
            t.y -= noise.body_sink;
        }
        out.write(
            &rel,
            &bundle::body::encode_motion(&motion.transformed(
                cam.rotation,
                -(cam.rotation * cam.centre),
                j0,
            )),
        )?;
        humans.push(serde_json::json!({
            "name": p.name,
            "body_model": {"kind": "hoipage-body"},
            "motion": rel,
        }));
    }

    // Objects, ground truth, motion flags.
    let mut objects = Vec::new();
    let mut gt = Vec::new();
    let mut states = Vec::new();
    for o in &scene.objects {
        let rel = format!("objects/{}.obj", bundle::write::file_stem(&o.name));
        out.write(&rel, to_obj(&o.kind.mesh()).as_bytes())?;
        objects.push(serde_json::json!({
            "name": o.name, "mesh": rel, "up": "+y", "parts": {"from": "names"}
        }));
        for &(r, t) in &o.poses {
            gt.extend_from_slice(&geom::rigid::join_rows(cam.rotation * r, cam.point(t)));
        }
        let (r0, t0) = o.poses[0];
        let translates = o.poses.iter().any(|(_, t)| t.distance(t0) > 0.01);
        let rotates = o.poses.iter().any(|(r, _)| {
            DQuat::from_mat3(&(r.transpose() * r0)).angle_between(DQuat::IDENTITY)
                > 1f64.to_radians()
        });
        states.push(serde_json::json!({
            "name": o.name,
            "is_translational": translates,
            "is_rotational": rotates,
            "description": format!("a {}", o.name),
        }));
    }
    out.write_npy("gt/poses.npy", &[scene.objects.len(), frames, 4, 4], &gt)?;

    // The PAG.
    let mut object_nodes = Vec::new();
    for o in &scene.objects {
        for p in o.kind.parts() {
            object_nodes.push(format!("{}, {p}", o.name));
        }
    }
    let mut body_nodes: Vec<String> = Vec::new();
    let mut edges = Vec::new();
    for e in &scene.spec.edges {
        let a = format!("{}, {}", scene.objects[e.object.0].name, e.object.1);
        let b = match e.other {
            Ok((p, code)) => {
                let n = format!("{}, {}", scene.people[p].name, body_part_name(code));
                if !body_nodes.contains(&n) {
                    body_nodes.push(n.clone());
                }
                n
            }
            Err((o, part)) => format!("{}, {part}", scene.objects[o].name),
        };
        edges.push(serde_json::json!({
            "nodes": [a, b], "is_rel_static": e.relatively_static, "is_continuous": e.continuous
        }));
    }
    let pag = serde_json::json!({
        "object part nodes": object_nodes,
        "body part nodes": body_nodes,
        "interaction edges": edges,
        "interaction": scene.spec.description,
        "object states": states,
        "human states": scene.people.iter().map(|p| serde_json::json!({
            "name": p.name, "description": format!("{} in: {}", p.name, scene.spec.description)
        })).collect::<Vec<_>>(),
    });
    out.write_json("pag.json", &pag)?;

    // The true alignment: the inverse of each frame's point-map drift.
    let drift_only = point_map_drift(&mut Rng::new(seed ^ 0x5eed_0b5e), noise, seed, frames, form);
    let mut gt_alignment = Vec::with_capacity(frames * 16);
    for d in &drift_only {
        let r = d.rotation.transpose() * (1.0 / d.scale);
        gt_alignment.extend_from_slice(&geom::rigid::join_rows(r, -(r * d.offset)));
    }
    out.write_npy("gt/alignment.npy", &[frames, 4, 4], &gt_alignment)?;

    // Observations.
    let observations = match form {
        ObservationForm::Lifted => {
            let observed = simulate_observations(scene, &cam, noise, seed, shipped);
            let mut obs_map = serde_json::Map::new();
            for (o, npz) in scene.objects.iter().zip(&observed) {
                let rel = format!("observed/{}.npz", bundle::write::file_stem(&o.name));
                out.write_npz(&rel, npz)?;
                obs_map.insert(
                    o.name.clone(),
                    serde_json::json!({"path": rel, "parts": o.kind.parts()}),
                );
            }
            serde_json::json!({ "objects": obs_map })
        }
        ObservationForm::Raw => write_raw_observations(scene, &cam, noise, seed, shipped, &out)?,
    };

    // The video: every frame shaded, as a video model would have drawn it.
    let video = if video {
        let meshes: Vec<geom::TriMesh> = scene.objects.iter().map(|o| o.kind.mesh()).collect();
        let floor_axes = [cam.rotation * DVec3::X, cam.rotation * DVec3::Z];
        for t in 0..frames {
            let f = render(scene, &cam, &meshes, shipped, t);
            let rgb = f.shaded(&k, floor_axes);
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(
                    &rgb,
                    f.width as u32,
                    f.height as u32,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| {
                    ::bundle::BundleError::new(&out.path("video"), None, format!("PNG: {e}"))
                })?;
            out.write(&format!("video/frame_{t:05}.png"), &png)?;
        }
        serde_json::json!({"frames": "video/frame_{frame:05}.png"})
    } else {
        serde_json::Value::Null
    };

    // Written through the typed manifest, the one writer of `scene.json` (its version, its key
    // order): a synthetic bundle is what a user's bundle would be.
    let manifest: ::bundle::Manifest = serde_json::from_value(serde_json::json!({
        "hoipage_bundle": ::bundle::manifest::BUNDLE_VERSION,
        "name": format!("synth {}", scene.spec.name),
        "frame_count": frames,
        "fps": scene.spec.fps(),
        "image_size": [IMAGE_SIZE.0, IMAGE_SIZE.1],
        "axes": "opencv",
        "pag": "pag.json",
        "camera": {"intrinsics": [[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]]},
        "objects": objects,
        "humans": humans,
        "observations": observations,
        "ground_truth": {"poses": "gt/poses.npy", "alignment": "gt/alignment.npy"},
        "video": video,
    }))
    .map_err(|e| {
        ::bundle::BundleError::new(
            &out.path("scene.json"),
            None,
            format!("the synthetic manifest is not a valid bundle manifest: {e}"),
        )
    })?;
    out.write_json("scene.json", &manifest)?;
    out.write_json(
        "synth.json",
        &serde_json::json!({
            "scene": scene.spec.name, "seed": seed, "noise": noise,
            "generator": format!("hoipage {}", env!("CARGO_PKG_VERSION")),
        }),
    )?;
    let dir = out.commit()?;
    Ok(dir.join("scene.json"))
}

/// How a frame's point map differs from the true camera frame: `p_map = s·R·p_camera + τ`.
/// `hoipage align` estimates the inverse from the people.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMapDrift {
    /// Scale s.
    pub scale: f64,
    /// Rotation R.
    pub rotation: DMat3,
    /// Translation τ, metres.
    pub offset: DVec3,
}

impl PointMapDrift {
    /// A camera-frame point in the drifted point map.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p * self.scale + self.offset
    }
}

/// Smooth per-frame point-map drift. Scale and offset come from `rng` (in the order earlier
/// versions drew them, so bundles stay identical); the rotation from its own stream.
///
/// Raw point maps keep only the scale: a point map must still project onto its own pixels
/// (MoGe's points do, through its intrinsics), which a scale about the camera centre keeps and
/// an offset or a rotation would break.
pub fn point_map_drift(
    rng: &mut Rng,
    noise: &NoiseSettings,
    seed: u64,
    frames: usize,
    form: ObservationForm,
) -> Vec<PointMapDrift> {
    let noise = &match form {
        ObservationForm::Lifted => *noise,
        ObservationForm::Raw => NoiseSettings {
            offset_drift: 0.0,
            rotation_drift_deg: 0.0,
            ..*noise
        },
    };
    let scale = drift(rng, frames);
    let off: Vec<Vec<f64>> = (0..3).map(|_| drift(rng, frames)).collect();
    let rot: Vec<Vec<f64>> = if noise.rotation_drift_deg > 0.0 {
        let mut r = Rng::new(seed ^ 0x0707_a11e);
        (0..3).map(|_| drift(&mut r, frames)).collect()
    } else {
        vec![vec![0.0; frames]; 3]
    };
    (0..frames)
        .map(|t| PointMapDrift {
            scale: (noise.scale_drift * scale[t]).exp(),
            rotation: geom::rigid::exp(
                DVec3::new(rot[0][t], rot[1][t], rot[2][t]) * noise.rotation_drift_deg.to_radians(),
            ),
            offset: DVec3::new(off[0][t], off[1][t], off[2][t]) * noise.offset_drift,
        })
        .collect()
}

/// Label values of the raw label masks: people 1.., object `o` at `10 + 16·o` (pixels in no
/// part) and `10 + 16·o + 1 + p` for part `p`.
fn object_label(o: usize, part: i16) -> u8 {
    (10 + 16 * o + if part >= 0 { 1 + part as usize } else { 0 }) as u8
}

/// One frame of the scene through the virtual camera.
fn render(
    scene: &PosedScene,
    cam: &SceneCamera,
    meshes: &[geom::TriMesh],
    shipped: &bundle::body::Body,
    t: usize,
) -> Frame {
    let (w, h) = IMAGE_SIZE;
    let k = cam.intrinsics;
    let mut f = Frame::new(w, h);
    let floor_n = cam.rotation * DVec3::Y;
    f.floor(&k, floor_n, floor_n.dot(cam.point(DVec3::ZERO)));
    for (i, p) in scene.people.iter().enumerate() {
        for tri in &shipped.model.faces {
            let v = tri.map(|j| cam.point(p.vertices[t][j as usize].as_dvec3()));
            f.triangle(&k, v, Hit::Person(i as u16));
        }
    }
    for (o, (obj, mesh)) in scene.objects.iter().zip(meshes).enumerate() {
        let (r, tr) = obj.poses[t];
        for (tri, g) in mesh.triangles().iter().zip(&mesh.face_groups) {
            let v = tri.map(|j| cam.point(r * mesh.positions()[j as usize].as_dvec3() + tr));
            f.triangle(&k, v, Hit::Object(o as u16, *g as i16));
        }
    }
    f
}

/// Writes raw observations (docs/bundle.md §6.1): per frame a drifting, noisy point map with
/// flying pixels at depth edges (`frames/pmap_NNNNN.npy`, +inf where nothing was hit) and one
/// label mask for people, objects and parts (`masks/labels_NNNNN.png`) with the same mask errors
/// as the lifted form. Returns the manifest's `observations`.
fn write_raw_observations(
    scene: &PosedScene,
    cam: &SceneCamera,
    noise: &NoiseSettings,
    seed: u64,
    shipped: &bundle::body::Body,
    out: &AtomicDir,
) -> Result<serde_json::Value, bundle::BundleError> {
    let frames = scene.people.first().map_or(0, |p| p.vertices.len());
    let k = cam.intrinsics;
    let (w, h) = IMAGE_SIZE;
    let mut rng = Rng::new(seed ^ 0x5eed_0b5e);
    let pmap = point_map_drift(&mut rng, noise, seed, frames, ObservationForm::Raw);
    let meshes: Vec<geom::TriMesh> = scene.objects.iter().map(|o| o.kind.mesh()).collect();
    for (t, drift) in pmap.iter().enumerate() {
        let f = render(scene, cam, &meshes, shipped, t);
        let mut labels = vec![0u8; w * h];
        for (i, hit) in f.hits.iter().enumerate() {
            if let Hit::Person(p) = hit {
                labels[i] = 1 + *p as u8;
            }
        }
        for o in 0..scene.objects.len() {
            if rng.next_f64() < noise.missing_frames {
                continue;
            }
            let grow = if noise.mask_boundary_px == 0 {
                0
            } else {
                rng.below(2 * noise.mask_boundary_px + 1) as i64 - noise.mask_boundary_px as i64
            };
            for (i, l) in object_mask(&f, o as u16, grow, noise.part_confusion, &mut rng)
                .iter()
                .enumerate()
            {
                if let Some(part) = l {
                    labels[i] = object_label(o, *part);
                }
            }
        }
        let mut points = vec![f32::INFINITY; w * h * 3];
        for i in 0..w * h {
            let z = f.depth[i];
            if !z.is_finite() {
                continue;
            }
            let (x, y) = (i % w, i / w);
            // the neighbour across the largest depth step within 2 pixels: monocular depth
            // smears over a band of about that width
            let mut across = z;
            for (dx, dy) in [
                (0i64, 1i64),
                (0, -1),
                (1, 0),
                (-1, 0),
                (0, 2),
                (0, -2),
                (2, 0),
                (-2, 0),
            ] {
                let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                    let d = f.depth[yy as usize * w + xx as usize];
                    if d.is_finite() && (d - z).abs() > (across - z).abs() {
                        across = d;
                    }
                }
            }
            let mut zn = z;
            if (across - z).abs() > 0.03 * z
                && noise.flying_pixels > 0.0
                && rng.next_f64() < noise.flying_pixels
            {
                zn = z + rng.uniform(0.1, 0.5) * (across - z);
            }
            zn *= 1.0 + noise.depth_noise * rng.normal();
            let p = drift.apply(k.back_project(x as f64, y as f64, zn));
            points[i * 3..i * 3 + 3].copy_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
        }
        out.write_npy(&format!("frames/pmap_{t:05}.npy"), &[h, w, 3], &points)?;
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&labels, w as u32, h as u32, image::ExtendedColorType::L8)
            .map_err(|e| bundle::BundleError {
                file: out.path(&format!("masks/labels_{t:05}.png")),
                key: None,
                message: format!("cannot encode: {e}"),
            })?;
        out.write(&format!("masks/labels_{t:05}.png"), &png)?;
    }
    let mut values = serde_json::Map::new();
    for (i, p) in scene.people.iter().enumerate() {
        values.insert((1 + i).to_string(), p.name.clone().into());
    }
    for (o, obj) in scene.objects.iter().enumerate() {
        values.insert(object_label(o, -1).to_string(), obj.name.clone().into());
        for (p, part) in obj.kind.parts().iter().enumerate() {
            values.insert(
                object_label(o, p as i16).to_string(),
                format!("{}, {part}", obj.name).into(),
            );
        }
    }
    Ok(serde_json::json!({
        "point_maps": {"path": "frames/pmap_{frame:05}.npy"},
        "label_masks": {"path": "masks/labels_{frame:05}.png", "values": values},
    }))
}

/// A smooth random sequence (AR(1) with unit stationary variance).
fn drift(rng: &mut Rng, frames: usize) -> Vec<f64> {
    let a: f64 = 0.8;
    let mut x = rng.normal();
    (0..frames)
        .map(|_| {
            let v = x;
            x = a * x + (1.0 - a * a).sqrt() * rng.normal();
            v
        })
        .collect()
}

/// Renders every frame and turns it into each object's lifted observations (`docs/bundle.md`
/// §6): masks with boundary errors and part confusion, a drifting noisy point map, missing
/// detections.
pub fn simulate_observations(
    scene: &PosedScene,
    cam: &SceneCamera,
    noise: &NoiseSettings,
    seed: u64,
    shipped: &bundle::body::Body,
) -> Vec<NpzWriter> {
    let frames = scene.people.first().map_or(0, |p| p.vertices.len());
    let k = cam.intrinsics;
    let (w, h) = IMAGE_SIZE;
    let mut rng = Rng::new(seed ^ 0x5eed_0b5e);
    let pmap = point_map_drift(&mut rng, noise, seed, frames, ObservationForm::Lifted);
    let meshes: Vec<geom::TriMesh> = scene.objects.iter().map(|o| o.kind.mesh()).collect();
    let n_obj = scene.objects.len();
    let mut acc: Vec<Obs> = (0..n_obj).map(|_| Obs::default()).collect();
    for (t, drift) in pmap.iter().enumerate() {
        let f = render(scene, cam, &meshes, shipped, t);
        for (o, a) in acc.iter_mut().enumerate() {
            let missing = rng.next_f64() < noise.missing_frames;
            if !missing {
                let grow = if noise.mask_boundary_px == 0 {
                    0
                } else {
                    rng.below(2 * noise.mask_boundary_px + 1) as i64 - noise.mask_boundary_px as i64
                };
                let labels = object_mask(&f, o as u16, grow, noise.part_confusion, &mut rng);
                let mut pts = Vec::new();
                for (i, label) in labels.iter().enumerate() {
                    let Some(part) = *label else { continue };
                    let (u, v) = ((i % w) as f64, (i / w) as f64);
                    a.pixels.push([u, v]);
                    a.pixels_part.push(part as i64);
                    // The lifted 3D set is what a flying-pixel filter keeps (`hoipage lift`):
                    // pixels whose point-map depth is the object's and whose 4 neighbours are
                    // too; a few flying pixels survive at random depths (`outliers`).
                    let z = f.depth[i];
                    let inner = [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)].iter().all(|(dx, dy)| {
                        let (x, y) = ((i % w) as i64 + dx, (i / w) as i64 + dy);
                        x >= 0
                            && y >= 0
                            && (x as usize) < w
                            && (y as usize) < h
                            && matches!(f.hits[y as usize * w + x as usize], Hit::Object(oo, _) if oo == o as u16)
                    });
                    let own = matches!(f.hits[i], Hit::Object(oo, _) if oo == o as u16);
                    let flying = noise.outliers > 0.0 && rng.next_f64() < noise.outliers;
                    if z.is_finite() && ((own && inner) || flying) {
                        let z = if own && inner {
                            z
                        } else {
                            z * rng.uniform(0.7, 1.3)
                        };
                        let zn = z * (1.0 + noise.depth_noise * rng.normal());
                        let p = drift.apply(k.back_project(u, v, zn));
                        pts.push((p, part));
                    }
                }
                // the point budget: a seeded random subset
                if pts.len() > noise.points_per_object {
                    for i in 0..noise.points_per_object {
                        let j = i + rng.below(pts.len() - i);
                        pts.swap(i, j);
                    }
                    pts.truncate(noise.points_per_object);
                }
                for (p, part) in pts {
                    a.points.push(p.to_array());
                    a.points_part.push(part as i64);
                }
            }
            a.points_offsets.push(a.points.len() as i64);
            a.pixels_offsets.push(a.pixels.len() as i64);
        }
    }
    acc.into_iter().map(Obs::into_npz).collect()
}

#[derive(Default)]
struct Obs {
    points: Vec<[f64; 3]>,
    points_part: Vec<i64>,
    points_offsets: Vec<i64>,
    pixels: Vec<[f64; 2]>,
    pixels_part: Vec<i64>,
    pixels_offsets: Vec<i64>,
}

impl Obs {
    fn into_npz(self) -> NpzWriter {
        let mut w = NpzWriter::new();
        let mut po = vec![0i64];
        po.extend(&self.points_offsets);
        let mut xo = vec![0i64];
        xo.extend(&self.pixels_offsets);
        let pts: Vec<f64> = self.points.iter().flatten().copied().collect();
        let pix: Vec<f64> = self.pixels.iter().flatten().copied().collect();
        w.add("points", &[self.points.len(), 3], &pts)
            .add("points_offsets", &[po.len()], &po)
            .add("points_part", &[self.points_part.len()], &self.points_part)
            .add("pixels", &[self.pixels.len(), 2], &pix)
            .add("pixels_offsets", &[xo.len()], &xo)
            .add("pixels_part", &[self.pixels_part.len()], &self.pixels_part);
        w
    }
}

/// The object's mask as SAM2 might give it: grown (`grow` > 0) or shrunk by `|grow|` pixels,
/// each pixel's part label taken from the nearest true object pixel, and with probability
/// `confusion` from a random object pixel up to 3 pixels away instead.
fn object_mask(f: &Frame, o: u16, grow: i64, confusion: f64, rng: &mut Rng) -> Vec<Option<i16>> {
    let (w, h) = (f.width as i64, f.height as i64);
    let label_at = |x: i64, y: i64| -> Option<i16> {
        if x < 0 || y < 0 || x >= w || y >= h {
            return None;
        }
        match f.hits[(y * w + x) as usize] {
            Hit::Object(oo, p) if oo == o => Some(p),
            _ => None,
        }
    };
    let r = grow.abs();
    let mut out = vec![None; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let own = label_at(x, y);
            let keep = if grow >= 0 {
                own.or_else(|| {
                    // nearest object pixel within r (Chebyshev rings)
                    (1..=r).find_map(|d| {
                        (-d..=d).find_map(|dy| {
                            (-d..=d).find_map(|dx| {
                                if dx.abs() == d || dy.abs() == d {
                                    label_at(x + dx, y + dy)
                                } else {
                                    None
                                }
                            })
                        })
                    })
                })
            } else {
                own.filter(|_| {
                    (-r..=r).all(|dy| (-r..=r).all(|dx| label_at(x + dx, y + dy).is_some()))
                })
            };
            if let Some(mut part) = keep {
                if confusion > 0.0 && rng.next_f64() < confusion {
                    let (dx, dy) = (rng.below(7) as i64 - 3, rng.below(7) as i64 - 3);
                    if let Some(q) = label_at(x + dx, y + dy) {
                        part = q;
                    }
                }
                out[(y * w + x) as usize] = Some(part);
            }
        }
    }
    out
}
