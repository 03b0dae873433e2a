//! Results into the tools people animate with (`docs/export.md`): one glTF 2.0 binary with
//! every object as an animated node, every person as a mesh whose frames are morph targets, part
//! colours and the video camera; one OBJ per frame; an npz of poses and body parameters.
//!
//! Every exporter takes the loaded bundle (meshes, people, axes) and the result's poses in the
//! internal (OpenCV) frame. glTF's world is y up, −z forward (OpenGL): a point `(x, y, z)` of
//! the OpenCV camera frame is `(x, −y, −z)` there. OBJ and npz are written in the bundle's axes.

use body::parts::PART_PALETTE as PALETTE;
use bundle::LoadedBundle;
use geom::Poses;
use glam::{DMat3, DQuat, DVec3};

/// Options of the glTF exporter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlbOptions {
    /// Colour vertices by object part and body part.
    pub part_colours: bool,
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

/// Flat-shaded triangle soup: positions, normals and (optionally) colours, one vertex per
/// corner so that each face keeps its own part colour.
fn soup(
    positions: &[[f32; 3]],
    tris: &[[u32; 3]],
    colour: impl Fn(usize) -> [f32; 3],
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (mut p, mut n, mut c) = (Vec::new(), Vec::new(), Vec::new());
    for (f, t) in tris.iter().enumerate() {
        let v = t.map(|i| glam::Vec3::from(positions[i as usize]));
        let nn = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or(glam::Vec3::Y);
        for q in v {
            p.extend_from_slice(&q.to_array());
            n.extend_from_slice(&nn.to_array());
            c.extend_from_slice(&colour(f));
        }
    }
    (p, n, c)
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
    let motion = bundle::body::read_motion(&bundle.dir.join(spec.motion.as_ref()?)).ok()?;
    (motion.frame_count() == bundle.manifest.frame_count).then_some(SkinnedPerson { body, motion })
}

fn quat(q: DQuat) -> [f32; 4] {
    [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
}

/// The whole result as one `.glb`.
pub fn glb(bundle: &LoadedBundle, poses: &Poses, options: GlbOptions) -> Vec<u8> {
    let t_count = poses.first().map_or(0, Vec::len);
    let fps = bundle.manifest.fps;
    let mut bin = Bin::default();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut skins: Vec<serde_json::Value> = Vec::new();
    let times: Vec<f32> = (0..t_count).map(|t| (t as f64 / fps) as f32).collect();
    let time_acc = bin.floats(&times, "SCALAR", 1, None, true);
    let material = serde_json::json!([{"name": "hoipage", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8}, "doubleSided": true}]);

    for (o, obj) in bundle.objects.iter().enumerate() {
        let pos: Vec<[f32; 3]> = obj.mesh.positions().iter().map(|p| p.to_array()).collect();
        let groups = &obj.mesh.face_groups;
        let (p, n, c) = soup(&pos, obj.mesh.triangles(), |f| {
            PALETTE[groups.get(f).copied().unwrap_or(0) as usize % PALETTE.len()]
        });
        let pa = bin.floats(&p, "VEC3", 3, Some(34962), true);
        let na = bin.floats(&n, "VEC3", 3, Some(34962), false);
        let mut attributes = serde_json::json!({"POSITION": pa, "NORMAL": na});
        if options.part_colours {
            attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
        }
        meshes.push(serde_json::json!({"name": obj.name, "primitives": [{"attributes": attributes, "material": 0}]}));
        let first = &poses[o][0];
        let q0 = DQuat::from_mat3(&rotation_to_gl(first.rotation)).normalize();
        nodes.push(serde_json::json!({
            "name": obj.name, "mesh": meshes.len() - 1,
            "translation": to_gl(first.translation),
            "rotation": [q0.x as f32, q0.y as f32, q0.z as f32, q0.w as f32],
        }));
        let node = nodes.len() - 1;
        let tr: Vec<f32> = poses[o].iter().flat_map(|p| to_gl(p.translation)).collect();
        // keep consecutive quaternions in one hemisphere so interpolation takes the short way
        let mut prev = q0;
        let rot: Vec<f32> = poses[o]
            .iter()
            .flat_map(|p| {
                let mut q = DQuat::from_mat3(&rotation_to_gl(p.rotation)).normalize();
                if q.dot(prev) < 0.0 {
                    q = -q;
                }
                prev = q;
                [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
            })
            .collect();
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
        if let Some(sp) = skinnable(bundle, hi) {
            let model = &sp.body.model;
            let rest = model.shape(&[]).joints;
            // the person's frame: declared world → internal (OpenCV) → glTF
            let world = rotation_to_gl(bundle.axes.to_internal);
            let wq = DQuat::from_mat3(&world).normalize();
            let mut node_of = Vec::with_capacity(rest.len());
            let person_node = nodes.len();
            nodes.push(serde_json::json!({"name": h.name, "rotation": quat(wq), "children": []}));
            for (j, p) in model.parents.iter().enumerate() {
                let offset = if *p < 0 {
                    rest[j]
                } else {
                    rest[j] - rest[*p as usize]
                };
                node_of.push(nodes.len());
                nodes.push(serde_json::json!({
                    "name": format!("{} {}", h.name, body::Skeleton::HoipageBody.joint_names()[j]),
                    "translation": [offset.x as f32, offset.y as f32, offset.z as f32],
                    "children": [],
                }));
                if *p < 0 {
                    nodes[person_node]["children"]
                        .as_array_mut()
                        .expect("array")
                        .push(node_of[j].into());
                } else {
                    nodes[node_of[*p as usize]]["children"]
                        .as_array_mut()
                        .expect("array")
                        .push(node_of[j].into());
                }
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
            let pos: Vec<f32> = model.template.iter().flat_map(|p| p.to_array()).collect();
            let mut joints = [
                vec![0u16; model.template.len() * 4],
                vec![0u16; model.template.len() * 4],
            ];
            let mut weights = [
                vec![0f32; model.template.len() * 4],
                vec![0f32; model.template.len() * 4],
            ];
            for vi in 0..model.template.len() {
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
            let mut attributes = serde_json::json!({"POSITION": pa});
            for set in 0..2 {
                let jb: Vec<u8> = joints[set].iter().flat_map(|x| x.to_le_bytes()).collect();
                let view = bin.view(&jb, Some(34962));
                bin.accessors.push(serde_json::json!({"bufferView": view, "componentType": 5123, "count": model.template.len(), "type": "VEC4"}));
                attributes[format!("JOINTS_{set}")] = (bin.accessors.len() - 1).into();
                attributes[format!("WEIGHTS_{set}")] = bin
                    .floats(&weights[set], "VEC4", 4, Some(34962), false)
                    .into();
            }
            if options.part_colours {
                let c: Vec<f32> = sp
                    .body
                    .part_labels
                    .iter()
                    .flat_map(|&l| PALETTE[(l as usize).min(PALETTE.len() - 1)])
                    .collect();
                attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
            }
            let idx: Vec<u32> = model.faces.iter().flatten().copied().collect();
            let ia = bin.indices(&idx);
            meshes.push(serde_json::json!({"name": h.name, "primitives": [{"attributes": attributes, "indices": ia, "material": 0}]}));
            skins.push(serde_json::json!({"name": h.name, "inverseBindMatrices": ibm_acc, "skeleton": node_of[0], "joints": node_of}));
            nodes.push(serde_json::json!({"name": format!("{} mesh", h.name), "mesh": meshes.len() - 1, "skin": skins.len() - 1}));
            // animation: every joint's rotation, the root's translation
            let rt = body::Retarget::new(model, body::Skeleton::HoipageBody);
            let per_frame: Vec<Vec<glam::DVec3>> = (0..t_count)
                .map(|t| rt.joint_rotations(&sp.motion.smplx_pose(t)))
                .collect();
            for (j, &node) in node_of.iter().enumerate() {
                let mut prev = DQuat::IDENTITY;
                let r: Vec<f32> = per_frame
                    .iter()
                    .flat_map(|f| {
                        let a = f[j];
                        let mut q = if a.length() < 1e-12 {
                            DQuat::IDENTITY
                        } else {
                            DQuat::from_axis_angle(a.normalize(), a.length())
                        };
                        if q.dot(prev) < 0.0 {
                            q = -q;
                        }
                        prev = q;
                        quat(q)
                    })
                    .collect();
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
                .flat_map(|t| {
                    let x = rest[0] + *t;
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
        let frame = |t: usize| -> Vec<[f32; 3]> {
            h.vertices[t * v..(t + 1) * v]
                .iter()
                .map(|&p| to_gl(p))
                .collect()
        };
        let base = frame(0);
        let faces = h.faces.clone().unwrap_or_default();
        let labels = &h.part_labels;
        // Smooth vertices (shared between faces) so that morph targets stay per vertex.
        let p: Vec<f32> = base.iter().flatten().copied().collect();
        let pa = bin.floats(&p, "VEC3", 3, Some(34962), true);
        let mut attributes = serde_json::json!({"POSITION": pa});
        if options.part_colours {
            let c: Vec<f32> = labels
                .iter()
                .flat_map(|&l| PALETTE[(l as usize).min(PALETTE.len() - 1)])
                .collect();
            attributes["COLOR_0"] = bin.floats(&c, "VEC3", 3, Some(34962), false).into();
        }
        let mut targets = Vec::new();
        for t in 1..t_count {
            let f = frame(t);
            let d: Vec<f32> = f
                .iter()
                .zip(&base)
                .flat_map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
                .collect();
            targets.push(
                serde_json::json!({"POSITION": bin.floats(&d, "VEC3", 3, Some(34962), true)}),
            );
        }
        let mut prim = serde_json::json!({"attributes": attributes, "material": 0});
        if faces.is_empty() {
            prim["mode"] = 0.into(); // points
        } else {
            let idx: Vec<u32> = faces.iter().flatten().copied().collect();
            prim["indices"] = bin.indices(&idx).into();
        }
        if !targets.is_empty() {
            prim["targets"] = targets.into();
        }
        let mut mesh = serde_json::json!({"name": h.name, "primitives": [prim]});
        if t_count > 1 {
            mesh["weights"] = serde_json::json!(vec![0.0f32; t_count - 1]);
        }
        meshes.push(mesh);
        nodes.push(serde_json::json!({"name": h.name, "mesh": meshes.len() - 1}));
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
    let mut doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": format!("hoipage {}", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"name": bundle.manifest.name.clone().unwrap_or_else(|| "hoipage".into()), "nodes": roots}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": material,
        "buffers": [{"byteLength": 0}],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    if !cameras.is_empty() {
        doc["cameras"] = cameras.into();
    }
    if !skins.is_empty() {
        doc["skins"] = skins.into();
    }
    if t_count > 1 && !channels.is_empty() {
        doc["animations"] = serde_json::json!([{"name": "interaction", "channels": channels, "samplers": samplers}]);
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

/// One OBJ per frame with every object (posed) and person, in the bundle's axes; file `t` is
/// `frame_{t:05}.obj`. Returns `(file name, text)` per frame.
pub fn obj_sequence(bundle: &LoadedBundle, poses: &Poses) -> Vec<(String, String)> {
    let t_count = poses.first().map_or(0, Vec::len);
    (0..t_count)
        .map(|t| {
            let mut s = format!("# hoipage frame {t} of {t_count}, metres, bundle axes\n");
            let mut base = 1usize;
            for (o, obj) in bundle.objects.iter().enumerate() {
                let p = &poses[o][t];
                s.push_str(&format!("o {}\n", obj.name.replace(' ', "_")));
                for v in obj.mesh.positions() {
                    let w = bundle
                        .axes
                        .point_out(p.rotation * v.as_dvec3() + p.translation);
                    s.push_str(&format!("v {:.6} {:.6} {:.6}\n", w.x, w.y, w.z));
                }
                for f in obj.mesh.triangles() {
                    s.push_str(&format!(
                        "f {} {} {}\n",
                        f[0] as usize + base,
                        f[1] as usize + base,
                        f[2] as usize + base
                    ));
                }
                base += obj.mesh.positions().len();
            }
            for h in &bundle.humans {
                s.push_str(&format!("o {}\n", h.name.replace(' ', "_")));
                for v in &h.vertices[t * h.vertex_count..(t + 1) * h.vertex_count] {
                    let w = bundle.axes.point_out(*v);
                    s.push_str(&format!("v {:.6} {:.6} {:.6}\n", w.x, w.y, w.z));
                }
                for f in h.faces.iter().flatten() {
                    s.push_str(&format!(
                        "f {} {} {}\n",
                        f[0] as usize + base,
                        f[1] as usize + base,
                        f[2] as usize + base
                    ));
                }
                base += h.vertex_count;
            }
            (format!("frame_{t:05}.obj"), s)
        })
        .collect()
}
