//! Skinned body models with SMPL-X's layout (docs/bodies.md §2): a template, optional shape and
//! pose-corrective blend shapes, a joint regressor, skin weights and a kinematic tree; the
//! forward pass (shape → joints → rotations → pose correctives → linear blend skinning →
//! translation), batched over frames; and the 12 PAG body parts from the skin weights.
//!
//! Arrays are f32 as in the model files; joint chains are composed in f64.

use glam::{DMat3, DMat4, DVec3, Vec3};
use rayon::prelude::*;

/// Why arrays do not make a body model; each names the array.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{array}: {message}")]
pub struct BodyModelError {
    /// The array (SMPL-X name).
    pub array: &'static str,
    /// What is wrong.
    pub message: String,
}

fn err(array: &'static str, message: impl Into<String>) -> BodyModelError {
    BodyModelError {
        array,
        message: message.into(),
    }
}

/// A body model.
#[derive(Debug, Clone)]
pub struct BodyModel {
    /// Rest vertices (V).
    pub template: Vec<Vec3>,
    /// Triangles.
    pub faces: Vec<[u32; 3]>,
    /// Shape blend shapes, `[k][3V]` (k-major so a shape is one contiguous vector).
    shape_dirs: Vec<Vec<f32>>,
    /// Pose correctives, `[3V][9(J−1)]` row-major (as in the file): one row per vertex
    /// coordinate, so a frame's correctives are 3V dot products with its 9(J−1) features.
    pose_dirs: Vec<f32>,
    /// Where the rest joints come from.
    joints: JointSource,
    /// Skin weights, the non-zero `(joint, weight)` of each vertex.
    weights: Vec<Vec<(u16, f32)>>,
    /// Parent of each joint (`-1` for the root, which must be joint 0).
    pub parents: Vec<i32>,
}

/// How a model's rest joints are found: regressed from the shaped vertices (SMPL-X's
/// `J_regressor`, so joints follow the shape) or given as fixed positions (`joints`, as the
/// shipped body has: it has no shape space).
#[derive(Debug, Clone)]
enum JointSource {
    /// Sparse rows `(vertex, weight)` per joint.
    Regressor(Vec<Vec<(u32, f32)>>),
    /// Rest joint positions.
    Fixed(Vec<DVec3>),
}

/// The rest joints given to [`BodyModel::new`].
#[derive(Debug, Clone, Copy)]
pub enum RestJoints<'a> {
    /// A (J,V) regressor, row-major (SMPL-X's `J_regressor`).
    Regressor(&'a [f32]),
    /// (J,3) joint positions, row-major.
    Positions(&'a [f32]),
}

/// A body's shape in rest pose: vertices and joints.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapedBody {
    /// Shaped rest vertices.
    pub vertices: Vec<Vec3>,
    /// Rest joints.
    pub joints: Vec<DVec3>,
}

impl BodyModel {
    /// Checks and builds a model. `shape_dirs` is (V,3,K) flattened, `pose_dirs` (V,3,9(J−1)),
    /// `joints` a regressor or positions, `weights` (V,J), `parents` (J) with −1 (or any out-of-range value) at
    /// the root.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        template: Vec<Vec3>,
        faces: Vec<[u32; 3]>,
        shape_dirs: Option<(&[f32], usize)>,
        pose_dirs: Option<&[f32]>,
        joints: RestJoints<'_>,
        weights: &[f32],
        parents: &[i64],
    ) -> Result<BodyModel, BodyModelError> {
        let v = template.len();
        let j = parents.len();
        if v == 0 {
            return Err(err("v_template", "has no vertices"));
        }
        if j == 0 {
            return Err(err("kintree_table", "has no joints"));
        }
        if let Some(i) = template.iter().position(|p| !p.is_finite()) {
            return Err(err("v_template", format!("vertex {i} is not finite")));
        }
        if let Some(f) = faces
            .iter()
            .position(|f| f.iter().any(|&i| i as usize >= v))
        {
            return Err(err("f", format!("face {f} indexes past the {v} vertices")));
        }
        let parents: Vec<i32> = parents
            .iter()
            .map(|&p| {
                if p < 0 || p as usize >= j {
                    -1
                } else {
                    p as i32
                }
            })
            .collect();
        if parents[0] != -1
            || parents
                .iter()
                .skip(1)
                .enumerate()
                .any(|(i, &p)| p < 0 || p as usize > i)
        {
            return Err(err(
                "kintree_table",
                "joint 0 must be the root and every other joint's parent must come before it",
            ));
        }
        let joints = match joints {
            RestJoints::Regressor(r) => {
                if r.len() != j * v {
                    return Err(err(
                        "J_regressor",
                        format!("has {} values, expected ({j}, {v})", r.len()),
                    ));
                }
                JointSource::Regressor(
                    (0..j)
                        .map(|row| {
                            (0..v)
                                .filter_map(|c| {
                                    let w = r[row * v + c];
                                    (w != 0.0).then_some((c as u32, w))
                                })
                                .collect()
                        })
                        .collect(),
                )
            }
            RestJoints::Positions(p) => {
                if p.len() != j * 3 {
                    return Err(err(
                        "joints",
                        format!("has {} values, expected ({j}, 3)", p.len()),
                    ));
                }
                if let Some(i) = p.iter().position(|x| !x.is_finite()) {
                    return Err(err("joints", format!("joint {} is not finite", i / 3)));
                }
                JointSource::Fixed(
                    p.chunks_exact(3)
                        .map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
                        .collect(),
                )
            }
        };
        if weights.len() != v * j {
            return Err(err(
                "weights",
                format!("has {} values, expected ({v}, {j})", weights.len()),
            ));
        }
        let shape_dirs = match shape_dirs {
            None => Vec::new(),
            Some((s, k)) => {
                if s.len() != v * 3 * k {
                    return Err(err(
                        "shapedirs",
                        format!("has {} values, expected ({v}, 3, {k})", s.len()),
                    ));
                }
                (0..k)
                    .map(|b| (0..v * 3).map(|i| s[i * k + b]).collect())
                    .collect()
            }
        };
        let pose_dirs = match pose_dirs {
            None => Vec::new(),
            Some(p) => {
                let n = 9 * (j - 1);
                if p.len() != v * 3 * n {
                    return Err(err(
                        "posedirs",
                        format!("has {} values, expected ({v}, 3, {n})", p.len()),
                    ));
                }
                p.to_vec()
            }
        };
        let weights: Vec<Vec<(u16, f32)>> = (0..v)
            .map(|r| {
                (0..j)
                    .filter_map(|c| {
                        let w = weights[r * j + c];
                        (w != 0.0).then_some((c as u16, w))
                    })
                    .collect()
            })
            .collect();
        if let Some(i) = weights.iter().position(|w| w.is_empty()) {
            return Err(err("weights", format!("vertex {i} has no skin weight")));
        }
        Ok(BodyModel {
            template,
            faces,
            shape_dirs,
            pose_dirs,
            joints,
            weights,
            parents,
        })
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.parents.len()
    }

    /// Number of shape coefficients the model has.
    pub fn shape_count(&self) -> usize {
        self.shape_dirs.len()
    }

    /// The non-zero skin weights of vertex `v`.
    pub fn vertex_weights(&self, v: usize) -> &[(u16, f32)] {
        &self.weights[v]
    }

    /// Shaped rest vertices and joints; extra coefficients beyond the model's are ignored.
    pub fn shape(&self, betas: &[f64]) -> ShapedBody {
        let mut flat: Vec<f32> = self.template.iter().flat_map(|p| p.to_array()).collect();
        for (dir, &b) in self.shape_dirs.iter().zip(betas) {
            let b = b as f32;
            for (x, d) in flat.iter_mut().zip(dir) {
                *x += b * d;
            }
        }
        let vertices: Vec<Vec3> = flat
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        let joints = match &self.joints {
            JointSource::Regressor(rows) => rows
                .iter()
                .map(|row| {
                    row.iter().fold(DVec3::ZERO, |s, &(i, w)| {
                        s + vertices[i as usize].as_dvec3() * w as f64
                    })
                })
                .collect(),
            JointSource::Fixed(j) => j.clone(),
        };
        ShapedBody { vertices, joints }
    }

    /// Posed vertices for one frame: `pose` holds one axis-angle per joint (joint 0 is the
    /// global orientation; missing joints stay at rest), then `translation` is added.
    pub fn pose(&self, shaped: &ShapedBody, pose: &[DVec3], translation: DVec3) -> Vec<Vec3> {
        let rot = self.rotations(pose);
        let posed = self
            .corrected(&[shaped], std::slice::from_ref(&rot))
            .pop()
            .expect("one frame");
        self.skin(shaped, &rot, &posed, translation)
    }

    fn rotations(&self, pose: &[DVec3]) -> Vec<DMat3> {
        (0..self.joint_count())
            .map(|i| pose.get(i).map_or(DMat3::IDENTITY, |&a| rodrigues(a)))
            .collect()
    }

    /// Shaped vertices plus pose correctives from (R_j − I), j ≥ 1, row-major, for a batch of
    /// frames at once: the correctives (486 × 3V floats, far more than a cache holds) are read
    /// once per batch of up to 8 frames rather than once per frame, which is what bounds the
    /// speed.
    fn corrected(&self, shaped: &[&ShapedBody], rots: &[Vec<DMat3>]) -> Vec<Vec<f32>> {
        let mut posed: Vec<Vec<f32>> = shaped
            .iter()
            .map(|s| s.vertices.iter().flat_map(|p| p.to_array()).collect())
            .collect();
        if self.pose_dirs.is_empty() {
            return posed;
        }
        let features: Vec<Vec<f32>> = rots
            .iter()
            .map(|rot| {
                rot[1..]
                    .iter()
                    .flat_map(|r| {
                        let m = *r - DMat3::IDENTITY;
                        (0..3).flat_map(move |row| (0..3).map(move |col| m.col(col)[row] as f32))
                    })
                    .collect()
            })
            .collect();
        corrective::add(
            &self.pose_dirs,
            9 * (self.joint_count() - 1),
            &features,
            &mut posed,
        );
        posed
    }

    /// Linear blend skinning of corrected rest vertices, then the translation.
    fn skin(
        &self,
        shaped: &ShapedBody,
        rot: &[DMat3],
        posed: &[f32],
        translation: DVec3,
    ) -> Vec<Vec3> {
        let transforms = self.joint_transforms(&shaped.joints, rot);
        let mats: Vec<[f32; 12]> = transforms
            .iter()
            .map(|a| {
                let c = a.to_cols_array();
                [
                    c[0] as f32,
                    c[1] as f32,
                    c[2] as f32,
                    c[4] as f32,
                    c[5] as f32,
                    c[6] as f32,
                    c[8] as f32,
                    c[9] as f32,
                    c[10] as f32,
                    (c[12] + translation.x) as f32,
                    (c[13] + translation.y) as f32,
                    (c[14] + translation.z) as f32,
                ]
            })
            .collect();
        posed
            .chunks_exact(3)
            .zip(&self.weights)
            .map(|(p, w)| {
                let mut m = [0.0f32; 12];
                for &(jt, wt) in w {
                    for (a, b) in m.iter_mut().zip(&mats[jt as usize]) {
                        *a += wt * b;
                    }
                }
                Vec3::new(
                    m[0] * p[0] + m[3] * p[1] + m[6] * p[2] + m[9],
                    m[1] * p[0] + m[4] * p[1] + m[7] * p[2] + m[10],
                    m[2] * p[0] + m[5] * p[1] + m[8] * p[2] + m[11],
                )
            })
            .collect()
    }

    /// `A_j = G_j · [I | −J_j]`: each joint's skinning transform, world-from-rest.
    fn joint_transforms(&self, joints: &[DVec3], rot: &[DMat3]) -> Vec<DMat4> {
        let mut global: Vec<DMat4> = Vec::with_capacity(joints.len());
        for (i, &p) in self.parents.iter().enumerate() {
            let offset = if p < 0 {
                joints[i]
            } else {
                joints[i] - joints[p as usize]
            };
            let local = DMat4::from_mat3_translation(rot[i], offset);
            global.push(if p < 0 {
                local
            } else {
                global[p as usize] * local
            });
        }
        global
            .iter()
            .zip(joints)
            .map(|(g, &j)| *g * DMat4::from_translation(-j))
            .collect()
    }

    /// Posed joints for one frame.
    pub fn posed_joints(
        &self,
        shaped: &ShapedBody,
        pose: &[DVec3],
        translation: DVec3,
    ) -> Vec<DVec3> {
        let rot: Vec<DMat3> = (0..self.joint_count())
            .map(|i| pose.get(i).map_or(DMat3::IDENTITY, |&a| rodrigues(a)))
            .collect();
        self.joint_transforms(&shaped.joints, &rot)
            .iter()
            .zip(&shaped.joints)
            .map(|(a, &j)| a.transform_point3(j) + translation)
            .collect()
    }

    /// Posed vertices for every frame, in parallel batches of frames: per-frame shape
    /// coefficients (or one set for all), per-frame joint rotations and translations.
    pub fn pose_frames(
        &self,
        betas: &[Vec<f64>],
        poses: &[Vec<DVec3>],
        translations: &[DVec3],
    ) -> Vec<Vec<Vec3>> {
        const BATCH: usize = 8;
        let shared =
            (betas.len() <= 1).then(|| self.shape(betas.first().map_or(&[][..], |b| b.as_slice())));
        let frames: Vec<usize> = (0..poses.len()).collect();
        frames
            .par_chunks(BATCH)
            .flat_map_iter(|chunk| {
                let own: Vec<ShapedBody> = match &shared {
                    Some(_) => Vec::new(),
                    None => chunk
                        .iter()
                        .map(|&t| self.shape(&betas[t.min(betas.len() - 1)]))
                        .collect(),
                };
                let shaped: Vec<&ShapedBody> = match &shared {
                    Some(s) => vec![s; chunk.len()],
                    None => own.iter().collect(),
                };
                let rots: Vec<Vec<DMat3>> =
                    chunk.iter().map(|&t| self.rotations(&poses[t])).collect();
                let posed = self.corrected(&shaped, &rots);
                chunk
                    .iter()
                    .enumerate()
                    .map(|(i, &t)| {
                        self.skin(
                            shaped[i],
                            &rots[i],
                            &posed[i],
                            translations.get(t).copied().unwrap_or(DVec3::ZERO),
                        )
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}

/// The pose-corrective product `posed[b][i] += Σ_k dirs[i][k] · features[b][k]`, in batches of
/// 8 frames that share each row of `dirs`; with AVX2 and FMA when the CPU has them (checked at
/// run time, so the binary stays portable). The one place in the library crates that needs
/// `unsafe`: calling a function compiled for CPU features detected at run time.
#[allow(unsafe_code)]
mod corrective {
    /// Adds the correctives of every frame in `features` to the matching `posed` vector.
    pub fn add(dirs: &[f32], n: usize, features: &[Vec<f32>], posed: &mut [Vec<f32>]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the features the function is compiled for (checked above).
            unsafe { add_fma(dirs, n, features, posed) };
            return;
        }
        add_rows::<false>(dirs, n, features, posed);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn add_fma(dirs: &[f32], n: usize, f: &[Vec<f32>], p: &mut [Vec<f32>]) {
        add_rows::<true>(dirs, n, f, p);
    }

    /// Each row of `dirs` is streamed from memory once for all frames (it stays in L1 while
    /// groups of 8 frames use it). Batches larger than 8 frames were slower here: their
    /// features no longer fit in L1.
    #[inline(always)]
    fn add_rows<const FMA: bool>(dirs: &[f32], n: usize, f: &[Vec<f32>], p: &mut [Vec<f32>]) {
        for (i, row) in dirs.chunks_exact(n).enumerate() {
            let mut start = 0;
            while start < f.len() {
                if f.len() - start >= 8 {
                    let sums = dots::<8, FMA>(row, &f[start..start + 8]);
                    for (b, s) in sums.iter().enumerate() {
                        p[start + b][i] += s;
                    }
                    start += 8;
                } else {
                    let [s] = dots::<1, FMA>(row, &f[start..start + 1]);
                    p[start][i] += s;
                    start += 1;
                }
            }
        }
    }

    /// `row · f[b]` for `B` frames, with `B` independent 8-lane accumulators so the
    /// multiply-add units stay busy.
    #[inline(always)]
    fn dots<const B: usize, const FMA: bool>(row: &[f32], f: &[Vec<f32>]) -> [f32; B] {
        let n = row.len();
        let lanes = n / 8 * 8;
        let mut acc = [[0.0f32; 8]; B];
        for k in (0..lanes).step_by(8) {
            let x: &[f32; 8] = row[k..k + 8].try_into().expect("8 lanes");
            for (a, fb) in acc.iter_mut().zip(f) {
                let y: &[f32; 8] = fb[k..k + 8].try_into().expect("8 lanes");
                for l in 0..8 {
                    a[l] = if FMA {
                        x[l].mul_add(y[l], a[l])
                    } else {
                        x[l] * y[l] + a[l]
                    };
                }
            }
        }
        let mut out = [0.0f32; B];
        for (b, a) in acc.iter().enumerate() {
            let mut sum = ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]));
            for k in lanes..n {
                sum += row[k] * f[b][k];
            }
            out[b] = sum;
        }
        out
    }
}

/// The rotation of an axis-angle vector.
pub fn rodrigues(a: DVec3) -> DMat3 {
    let theta = a.length();
    if theta < 1e-12 {
        return DMat3::IDENTITY;
    }
    DMat3::from_axis_angle(a / theta, theta)
}

#[cfg(test)]
#[path = "model_tests.rs"]
mod tests;
