//! Results into the tools people animate with (`docs/export.md`): one glTF 2.0 binary with
//! every object as an animated node, every person as a skinned rig (the shipped body) or a mesh
//! whose frames are morph targets, part colours, smooth normals and the video camera; a Blender
//! script that sets the scene up around it; one OBJ per frame; an npz of poses and body
//! parameters.
//!
//! Every exporter takes the loaded bundle (meshes, people, axes) and the result's poses in the
//! internal (OpenCV) frame. glTF's world is y up, −z forward (OpenGL): a point `(x, y, z)` of
//! the OpenCV camera frame is `(x, −y, −z)` there. OBJ uses glTF's axes too; npz the bundle's.

pub mod shading;

use body::parts::PART_PALETTE as PALETTE;
use bundle::LoadedBundle;
use geom::Poses;
use glam::{DMat3, DQuat, DVec3, Vec3};

/// Options of the glTF exporter.
#[derive(Debug, Clone, PartialEq)]
pub struct GlbOptions {
    /// Colour vertices by object part and body part.
    pub part_colours: bool,
    /// Faces of an object that meet at a larger angle than this (degrees) get a hard edge.
    pub crease_deg: f32,
    /// Put before every bone name (e.g. `"person 1 "`, or `"mixamorig:"` for a tool that wants
    /// it); empty by default, since each person's bones sit in an armature named after them.
    pub bone_prefix: String,
}

impl Default for GlbOptions {
    fn default() -> Self {
        Self {
            part_colours: true,
            crease_deg: shading::DEFAULT_CREASE_DEG,
            bone_prefix: String::new(),
        }
    }
}

/// The base colour of an object's material when parts are not coloured: light grey.
const OBJECT_COLOUR: [f32; 4] = [0.72, 0.72, 0.74, 1.0];
/// The base colour of a person's material when parts are not coloured: a warm grey.
const PERSON_COLOUR: [f32; 4] = [0.80, 0.66, 0.58, 1.0];

/// A bone's exported name: the shipped rig's names, all lower case (`Root` becomes `root`).
fn bone_name(prefix: &str, joint: &str) -> String {
    format!("{prefix}{}", joint.to_ascii_lowercase())
}

/// A name as one line of text (OBJ groups, glTF names): line breaks become spaces.
fn one_line(name: &str) -> String {
    name.replace(['\n', '\r'], " ").trim().to_string()
}

fn to_gl(v: DVec3) -> [f32; 3] {
    [v.x as f32, -v.y as f32, -v.z as f32]
}

fn rotation_to_gl(r: DMat3) -> DMat3 {
    let f = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
    f * r
}

/// A binary buffer with 4-byte aligned views.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl Bin {
    fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        let mut v = serde_json::json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()});
        if let Some(t) = target {
            v["target"] = t.into();
        }
        self.bytes.extend_from_slice(data);
        self.views.push(v);
        self.views.len() - 1
    }

    fn floats(
        &mut self,
        values: &[f32],
        kind: &str,
        width: usize,
        target: Option<u32>,
        bounds: bool,
    ) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let count = values.len() / width;
        let mut a = serde_json::json!({"bufferView": view, "componentType": 5126, "count": count, "type": kind});
        if bounds {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for c in values.chunks_exact(width) {
                for k in 0..width {
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
            }
            a["min"] = serde_json::json!(lo);
            a["max"] = serde_json::json!(hi);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn indices(&mut self, values: &[u32]) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(34963));
        self.accessors.push(serde_json::json!({"bufferView": view, "componentType": 5125, "count": values.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

/// A person the exporter can skin: the shipped body (no pose correctives, so glTF skinning
/// reproduces hoipage's vertices exactly) and its motion.
struct SkinnedPerson {
    body: bundle::body::Body,
    motion: body::SmplxMotion,
}

fn skinnable(bundle: &LoadedBundle, h: usize) -> Option<SkinnedPerson> {
    let spec = bundle.manifest.humans.get(h)?;
    let bm = spec.body_model.as_ref()?;
    if bm.kind != "hoipage-body" {
        return None;
    }
    let body = match &bm.path {
        None => bundle::body::Body::shipped(),
        Some(rel) => {
            bundle::body::Body::load(&bundle.dir.join(rel), body::Skeleton::HoipageBody).ok()?
        }
    };
    let motion = bundle.humans.get(h)?.motion.clone()?;
    (motion.frame_count() == bundle.manifest.frame_count).then_some(SkinnedPerson { body, motion })
}

fn quat(q: DQuat) -> [f32; 4] {
    [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
}

/// Scene facts a client cannot read from glTF itself, stored as `extras` on the scene and the
/// animation (docs/export.md): glTF has no frame rate or image size.
fn scene_extras(bundle: &LoadedBundle, t_count: usize) -> serde_json::Value {
    serde_json::json!({
        "fps": bundle.manifest.fps,
        "frame_count": t_count,
        "frame_start": 0,
        "image_size": bundle.manifest.image_size,
        "camera": "video camera",
        "axes": "glTF: y up, -z forward, metres; from the bundle's OpenCV camera frame by (x, -y, -z)",
        "generator": format!("hoipage {}", env!("CARGO_PKG_VERSION")),
    })
}

fn material(name: String, colour: [f32; 4]) -> serde_json::Value {
    serde_json::json!({
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": colour, "metallicFactor": 0.0, "roughnessFactor": 0.8},
        "doubleSided": true,
    })
}

/// Part colours, one per vertex, from each vertex's part code.
fn part_colours(labels: impl Iterator<Item = u8>) -> Vec<f32> {
    labels
        .flat_map(|l| PALETTE[(l as usize).min(PALETTE.len() - 1)])
        .collect()
}

/// The whole result as one `.glb`.
pub fn glb(bundle: &LoadedBundle, poses: &Poses, options: &GlbOptions) -> Vec<u8> {
    let t_count = poses.first().map_or(0, Vec::len);
    let fps = bundle.manifest.fps;
    let mut bin = Bin::default();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut skins: Vec<serde_json::Value> = Vec::new();
    let mut materials = Vec::new();
    let times: Vec<f32> = (0..t_count).map(|t| (t as f64 / fps) as f32).collect();
    let time_acc = bin.floats(&times, "SCALAR", 1, None, true);
    let base_colour = |neutral: [f32; 4]| {
        if options.part_colours {
            [1.0, 1.0, 1.0, 1.0]
        } else {
            neutral
        }
    };

    for (o, obj) in bundle.objects.iter().enumerate() {
        let name = one_line(&obj.name);
        let pos: Vec<[f32; 3]> = obj.mesh.positions().iter().map(|p| p.to_array()).collect();
        // PAG part per triangle (groups, face labels or labelled points); −1 = none
        let parts = obj.triangle_parts();
        let part = |f: usize| parts.get(f).copied().unwrap_or(-1);
        let shaded = shading::shade(&pos, obj.mesh.triangles(), options.crease_deg, |f| {
            if options.part_colours {
                (part(f) + 1) as u32
            } else {
                0
            }
        });
        let p: Vec<f32> = shaded.positions.iter().flatten().copied().collect();
        let n: Vec<f32> = shaded.normals.iter().flatten().copied().collect();
        let pa = bin.floats(&p, "VEC3", 3, Some(34962), true);
        let na = bin.floats(&n, "VEC3", 3, Some(34962), false);
        let mut attributes = serde_json::json!({"POSITION": pa, "NORMAL": na});
        if options.part_colours {
            // the palette by PAG part, as the viewer colours objects; unlabelled faces grey
            let mut colour = vec![[0.6f32, 0.6, 0.6]; shaded.positions.len()];
            for (tri, &f) in shaded.indices.iter().zip(&shaded.faces) {
                if let Ok(p) = usize::try_from(part(f)) {
                    for &i in tri {
                        colour[i as usize] = PALETTE[p % PALETTE.len()];
                    }
                }
            }
            let c: Vec<f32> = colour.iter().flatten().copied().collect();
            attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
        }
        let idx: Vec<u32> = shaded.indices.iter().flatten().copied().collect();
        let ia = bin.indices(&idx);
        materials.push(material(
            format!("{name} material"),
            base_colour(OBJECT_COLOUR),
        ));
        meshes.push(serde_json::json!({"name": name, "primitives": [{"attributes": attributes, "indices": ia, "material": materials.len() - 1}]}));
        let first = &poses[o][0];
        let q0 = DQuat::from_mat3(&rotation_to_gl(first.rotation)).normalize();
        nodes.push(serde_json::json!({
            "name": name, "mesh": meshes.len() - 1,
            "translation": to_gl(first.translation),
            "rotation": quat(q0),
        }));
        let node = nodes.len() - 1;
        let tr: Vec<f32> = poses[o].iter().flat_map(|p| to_gl(p.translation)).collect();
        let rot = continuous_quats(poses[o].iter().map(|p| rotation_to_gl(p.rotation)));
        let ta = bin.floats(&tr, "VEC3", 3, None, false);
        let ra = bin.floats(&rot, "VEC4", 4, None, false);
        samplers
            .push(serde_json::json!({"input": time_acc, "output": ta, "interpolation": "LINEAR"}));
        channels.push(serde_json::json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": "translation"}}));
        samplers
            .push(serde_json::json!({"input": time_acc, "output": ra, "interpolation": "LINEAR"}));
        channels.push(serde_json::json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": "rotation"}}));
    }

    for (hi, h) in bundle.humans.iter().enumerate() {
        let name = one_line(&h.name);
        if let Some(sp) = skinnable(bundle, hi) {
            let model = &sp.body.model;
            let rest = model.shape(&[]).joints;
            // The person's frame (declared world → internal OpenCV → glTF) goes into the root
            // joint's animation, so the rig's rest pose stays the body's own, upright in y up.
            let world = DQuat::from_mat3(&rotation_to_gl(bundle.axes.to_internal)).normalize();
            let mut node_of = Vec::with_capacity(rest.len());
            let person_node = nodes.len();
            nodes.push(serde_json::json!({"name": name, "children": []}));
            let joint_names = body::Skeleton::HoipageBody.joint_names();
            for (j, p) in model.parents.iter().enumerate() {
                let offset = if *p < 0 {
                    rest[j]
                } else {
                    rest[j] - rest[*p as usize]
                };
                node_of.push(nodes.len());
                nodes.push(serde_json::json!({
                    "name": bone_name(&options.bone_prefix, joint_names[j]),
                    "translation": [offset.x as f32, offset.y as f32, offset.z as f32],
                    "children": [],
                }));
                let parent = if *p < 0 {
                    person_node
                } else {
                    node_of[*p as usize]
                };
                nodes[parent]["children"]
                    .as_array_mut()
                    .expect("array")
                    .push(node_of[j].into());
            }
            // skin: inverse bind matrices take the mesh (model frame) to each rest joint's frame
            let ibm: Vec<f32> = rest
                .iter()
                .flat_map(|j| {
                    glam::DMat4::from_translation(-*j)
                        .to_cols_array()
                        .map(|x| x as f32)
                })
                .collect();
            let ibm_acc = bin.floats(&ibm, "MAT4", 16, None, false);
            // vertices in the model frame with up to 8 influences (two JOINTS/WEIGHTS sets)
            let vcount = model.template.len();
            let pos: Vec<f32> = model.template.iter().flat_map(|p| p.to_array()).collect();
            let template = &model.template;
            let normals: Vec<f32> = shading::vertex_normals(template, &model.faces)
                .iter()
                .flat_map(|n| n.to_array())
                .collect();
            let mut joints = [vec![0u16; vcount * 4], vec![0u16; vcount * 4]];
            let mut weights = [vec![0f32; vcount * 4], vec![0f32; vcount * 4]];
            for vi in 0..vcount {
                let mut w: Vec<(u16, f32)> = model.vertex_weights(vi).to_vec();
                w.sort_by(|a, b| b.1.total_cmp(&a.1));
                w.truncate(8);
                let sum: f32 = w.iter().map(|x| x.1).sum();
                for (k, (j, x)) in w.iter().enumerate() {
                    joints[k / 4][vi * 4 + k % 4] = *j;
                    weights[k / 4][vi * 4 + k % 4] = x / sum;
                }
            }
            let pa = bin.floats(&pos, "VEC3", 3, Some(34962), true);
            let na = bin.floats(&normals, "VEC3", 3, Some(34962), false);
            let mut attributes = serde_json::json!({"POSITION": pa, "NORMAL": na});
            for set in 0..2 {
                let jb: Vec<u8> = joints[set].iter().flat_map(|x| x.to_le_bytes()).collect();
                let view = bin.view(&jb, Some(34962));
                bin.accessors.push(serde_json::json!({"bufferView": view, "componentType": 5123, "count": vcount, "type": "VEC4"}));
                attributes[format!("JOINTS_{set}")] = (bin.accessors.len() - 1).into();
                attributes[format!("WEIGHTS_{set}")] = bin
                    .floats(&weights[set], "VEC4", 4, Some(34962), false)
                    .into();
            }
            if options.part_colours {
                let c = part_colours(sp.body.part_labels.iter().copied());
                attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
            }
            let idx: Vec<u32> = model.faces.iter().flatten().copied().collect();
            let ia = bin.indices(&idx);
            materials.push(material(format!("{name} skin"), base_colour(PERSON_COLOUR)));
            meshes.push(serde_json::json!({"name": name, "primitives": [{"attributes": attributes, "indices": ia, "material": materials.len() - 1}]}));
            skins.push(serde_json::json!({"name": name, "inverseBindMatrices": ibm_acc, "skeleton": node_of[0], "joints": node_of}));
            nodes.push(serde_json::json!({"name": format!("{name} mesh"), "mesh": meshes.len() - 1, "skin": skins.len() - 1}));
            // animation: every joint's rotation, the root's translation; the root's carry the
            // person's frame
            let rt = body::Retarget::new(model, body::Skeleton::HoipageBody);
            let per_frame: Vec<Vec<glam::DVec3>> = (0..t_count)
                .map(|t| rt.joint_rotations(&sp.motion.smplx_pose(t)))
                .collect();
            for (j, &node) in node_of.iter().enumerate() {
                let frame = if j == 0 { world } else { DQuat::IDENTITY };
                let r = continuous_quats(per_frame.iter().map(|f| {
                    let a = f[j];
                    let local = if a.length() < 1e-12 {
                        DQuat::IDENTITY
                    } else {
                        DQuat::from_axis_angle(a.normalize(), a.length())
                    };
                    DMat3::from_quat(frame * local)
                }));
                let ra = bin.floats(&r, "VEC4", 4, None, false);
                samplers.push(
                    serde_json::json!({"input": time_acc, "output": ra, "interpolation": "LINEAR"}),
                );
                channels.push(serde_json::json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": "rotation"}}));
            }
            let tr: Vec<f32> = sp
                .motion
                .transl
                .iter()
                .take(t_count)
                .flat_map(|t| {
                    let x = world * (rest[0] + *t);
                    [x.x as f32, x.y as f32, x.z as f32]
                })
                .collect();
            let ta = bin.floats(&tr, "VEC3", 3, None, false);
            samplers.push(
                serde_json::json!({"input": time_acc, "output": ta, "interpolation": "LINEAR"}),
            );
            channels.push(serde_json::json!({"sampler": samplers.len() - 1, "target": {"node": node_of[0], "path": "translation"}}));
            continue;
        }
        let v = h.vertex_count;
        let frame = |t: usize| -> Vec<Vec3> {
            h.vertices[t * v..(t + 1) * v]
                .iter()
                .map(|&p| Vec3::from(to_gl(p)))
                .collect()
        };
        let base = frame(0);
        let faces = h.faces.clone().unwrap_or_default();
        let normals_of = |p: &[Vec3]| shading::vertex_normals(p, &faces);
        let base_normals = normals_of(&base);
        // Shared vertices (smooth shading), so that morph targets stay per vertex.
        let p: Vec<f32> = base.iter().flat_map(|x| x.to_array()).collect();
        let pa = bin.floats(&p, "VEC3", 3, Some(34962), true);
        let mut attributes = serde_json::json!({"POSITION": pa});
        if !faces.is_empty() {
            let n: Vec<f32> = base_normals.iter().flat_map(|x| x.to_array()).collect();
            attributes["NORMAL"] = bin.floats(&n, "VEC3", 3, Some(34962), false).into();
        }
        if options.part_colours {
            let c = part_colours(h.part_labels.iter().copied());
            attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
        }
        let mut targets = Vec::new();
        for t in 1..t_count {
            let f = frame(t);
            let d: Vec<f32> = f
                .iter()
                .zip(&base)
                .flat_map(|(a, b)| (*a - *b).to_array())
                .collect();
            let mut target =
                serde_json::json!({"POSITION": bin.floats(&d, "VEC3", 3, Some(34962), true)});
            if !faces.is_empty() {
                let dn: Vec<f32> = normals_of(&f)
                    .iter()
                    .zip(&base_normals)
                    .flat_map(|(a, b)| (*a - *b).to_array())
                    .collect();
                target["NORMAL"] = bin.floats(&dn, "VEC3", 3, Some(34962), false).into();
            }
            targets.push(target);
        }
        materials.push(material(format!("{name} skin"), base_colour(PERSON_COLOUR)));
        let mut prim =
            serde_json::json!({"attributes": attributes, "material": materials.len() - 1});
        if faces.is_empty() {
            prim["mode"] = 0.into(); // points
        } else {
            let idx: Vec<u32> = faces.iter().flatten().copied().collect();
            prim["indices"] = bin.indices(&idx).into();
        }
        if !targets.is_empty() {
            prim["targets"] = targets.into();
        }
        let mut mesh = serde_json::json!({"name": name, "primitives": [prim]});
        if t_count > 1 {
            mesh["weights"] = serde_json::json!(vec![0.0f32; t_count - 1]);
        }
        meshes.push(mesh);
        nodes.push(serde_json::json!({"name": name, "mesh": meshes.len() - 1}));
        let node = nodes.len() - 1;
        if t_count > 1 {
            // frame t shows target t−1 alone (frame 0 is the base); STEP keeps frames exact
            let mut w = vec![0.0f32; t_count * (t_count - 1)];
            for t in 1..t_count {
                w[t * (t_count - 1) + (t - 1)] = 1.0;
            }
            let wa = bin.floats(&w, "SCALAR", 1, None, false);
            samplers.push(
                serde_json::json!({"input": time_acc, "output": wa, "interpolation": "STEP"}),
            );
            channels.push(serde_json::json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": "weights"}}));
        }
    }

    // The video camera at the origin; OpenCV's camera axes are OpenGL's with y and z flipped,
    // which the world conversion already did, so the node needs no rotation.
    let cam = bundle.cameras.first();
    let mut cameras = Vec::new();
    if let (Some(k), [w, h]) = (cam, bundle.manifest.image_size) {
        let yfov = 2.0 * ((h as f64 / 2.0) / k.fy).atan();
        cameras.push(serde_json::json!({"name": "video camera", "type": "perspective", "perspective": {"yfov": yfov, "aspectRatio": w as f64 / h as f64, "znear": 0.05, "zfar": 100.0}}));
        nodes.push(serde_json::json!({"name": "video camera", "camera": 0}));
    }

    // scene roots: nodes nobody lists as a child; empty child lists are left out (glTF wants none)
    let mut is_child = vec![false; nodes.len()];
    for n in &nodes {
        for c in n["children"].as_array().into_iter().flatten() {
            if let Some(i) = c.as_u64() {
                is_child[i as usize] = true;
            }
        }
    }
    for n in nodes.iter_mut() {
        if n["children"].as_array().is_some_and(|c| c.is_empty()) {
            n.as_object_mut().expect("object").remove("children");
        }
    }
    let roots: Vec<usize> = (0..nodes.len()).filter(|&i| !is_child[i]).collect();
    let extras = scene_extras(bundle, t_count);
    let mut doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": format!("hoipage {}", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"name": one_line(bundle.manifest.name.as_deref().unwrap_or("hoipage")), "nodes": roots, "extras": extras}],
        "nodes": nodes,
        "meshes": meshes,
        "buffers": [{"byteLength": 0}],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    if !materials.is_empty() {
        doc["materials"] = materials.into();
    }
    if !cameras.is_empty() {
        doc["cameras"] = cameras.into();
    }
    if !skins.is_empty() {
        doc["skins"] = skins.into();
    }
    if t_count > 1 && !channels.is_empty() {
        doc["animations"] = serde_json::json!([{"name": "interaction", "channels": channels, "samplers": samplers, "extras": extras}]);
    }
    while !bin.bytes.len().is_multiple_of(4) {
        bin.bytes.push(0);
    }
    doc["buffers"][0]["byteLength"] = bin.bytes.len().into();
    let mut json = serde_json::to_vec(&doc).expect("JSON serialises");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.bytes.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.bytes);
    out
}

/// Rotations as xyzw quaternions, each in the hemisphere of the one before, so that linear
/// interpolation between keys takes the short way.
fn continuous_quats(rotations: impl Iterator<Item = DMat3>) -> Vec<f32> {
    let mut prev = DQuat::IDENTITY;
    let mut first = true;
    rotations
        .flat_map(|r| {
            let mut q = DQuat::from_mat3(&r).normalize();
            if !first && q.dot(prev) < 0.0 {
                q = -q;
            }
            first = false;
            prev = q;
            quat(q)
        })
        .collect()
}

/// One OBJ per frame with every object (posed) and person, in glTF's axes (y up, −z forward:
/// what Blender's and most tools' OBJ import expects by default), with smooth normals and the
/// same names as the glTF; file `t` is `frame_{t:05}.obj`. Returns `(file name, text)` per
/// frame.
pub fn obj_sequence(
    bundle: &LoadedBundle,
    poses: &Poses,
    crease_deg: f32,
) -> Vec<(String, String)> {
    use std::fmt::Write;
    let t_count = poses.first().map_or(0, Vec::len);
    let shaded: Vec<shading::ShadedMesh> = bundle
        .objects
        .iter()
        .map(|obj| {
            let pos: Vec<[f32; 3]> = obj.mesh.positions().iter().map(|p| p.to_array()).collect();
            shading::shade(&pos, obj.mesh.triangles(), crease_deg, |_| 0)
        })
        .collect();
    (0..t_count)
        .map(|t| {
            let mut s = format!(
                "# hoipage frame {t} of {t_count}; metres; axes y up, -z forward (glTF's, and \
                 the OBJ import defaults of Blender: forward -Z, up Y)\n"
            );
            let (mut base_v, mut base_n) = (1usize, 1usize);
            for (o, obj) in bundle.objects.iter().enumerate() {
                let p = &poses[o][t];
                let r = rotation_to_gl(p.rotation);
                let m = &shaded[o];
                let _ = writeln!(s, "o {}", one_line(&obj.name));
                for v in &m.welded {
                    let w = to_gl(p.rotation * Vec3::from(*v).as_dvec3() + p.translation);
                    let _ = writeln!(s, "v {:.6} {:.6} {:.6}", w[0], w[1], w[2]);
                }
                for n in &m.normals {
                    let w = r * Vec3::from(*n).as_dvec3();
                    let _ = writeln!(s, "vn {:.6} {:.6} {:.6}", w.x, w.y, w.z);
                }
                s.push_str("s 1\n");
                for (tri, wtri) in m.indices.iter().zip(&m.welded_indices) {
                    let _ = writeln!(
                        s,
                        "f {}//{} {}//{} {}//{}",
                        wtri[0] as usize + base_v,
                        tri[0] as usize + base_n,
                        wtri[1] as usize + base_v,
                        tri[1] as usize + base_n,
                        wtri[2] as usize + base_v,
                        tri[2] as usize + base_n,
                    );
                }
                base_v += m.welded.len();
                base_n += m.normals.len();
            }
            for h in &bundle.humans {
                let _ = writeln!(s, "o {}", one_line(&h.name));
                let frame: Vec<Vec3> = h.vertices[t * h.vertex_count..(t + 1) * h.vertex_count]
                    .iter()
                    .map(|v| Vec3::from(to_gl(*v)))
                    .collect();
                for w in &frame {
                    let _ = writeln!(s, "v {:.6} {:.6} {:.6}", w.x, w.y, w.z);
                }
                let faces = h.faces.as_deref().unwrap_or_default();
                if !faces.is_empty() {
                    for n in shading::vertex_normals(&frame, faces) {
                        let _ = writeln!(s, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z);
                    }
                    s.push_str("s 1\n");
                }
                for f in faces {
                    let [a, b, c] = f.map(|i| i as usize);
                    let _ = writeln!(
                        s,
                        "f {}//{} {}//{} {}//{}",
                        a + base_v,
                        a + base_n,
                        b + base_v,
                        b + base_n,
                        c + base_v,
                        c + base_n
                    );
                }
                base_v += h.vertex_count;
                if !faces.is_empty() {
                    base_n += h.vertex_count;
                }
            }
            (format!("frame_{t:05}.obj"), s)
        })
        .collect()
}

/// A Python script for Blender that imports the `.glb` beside it (or the one named after `--`
/// on Blender's command line) and sets the scene up around it: frame rate, frames 0 to T − 1,
/// the video camera as the active camera, the image size; with a second `.blend` argument it
/// saves the scene there. `glb_name` is the file name the script looks for by default.
pub fn blend_script(bundle: &LoadedBundle, t_count: usize, glb_name: &str) -> String {
    let [w, h] = bundle.manifest.image_size;
    let settings = serde_json::json!({
        "glb": glb_name,
        "fps": bundle.manifest.fps,
        "frame_count": t_count,
        "image_size": [w, h],
        "camera": "video camera",
    });
    BLEND_SCRIPT.replace(
        "SETTINGS = {}",
        &format!(
            "SETTINGS = {}",
            serde_json::to_string(&settings).expect("JSON serialises")
        ),
    )
}

const BLEND_SCRIPT: &str = include_str!("blend_script.py");
