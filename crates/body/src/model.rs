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
    /// Pose correctives, `[3V][9(J−1)]` row-major as in the file, each row padded with zeros to
    /// [`corrective::stride`] (a multiple of 8 lanes): one row per vertex coordinate, so a
    /// frame's correctives are 3V dot products with its 9(J−1) features.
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
                corrective::pad_rows(p, n)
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
    /// from memory once per batch rather than once per frame, which is what bounds the speed.
    fn corrected(&self, shaped: &[&ShapedBody], rots: &[Vec<DMat3>]) -> Vec<Vec<f32>> {
        let mut posed: Vec<Vec<f32>> = shaped
            .iter()
            .map(|s| s.vertices.iter().flat_map(|p| p.to_array()).collect())
            .collect();
        if self.pose_dirs.is_empty() {
            return posed;
        }
        let n = 9 * (self.joint_count() - 1);
        let features: Vec<Vec<f32>> = rots
            .iter()
            .map(|rot| {
                let mut f: Vec<f32> = rot[1..]
                    .iter()
                    .flat_map(|r| {
                        let m = *r - DMat3::IDENTITY;
                        (0..3).flat_map(move |row| (0..3).map(move |col| m.col(col)[row] as f32))
                    })
                    .collect();
                f.resize(corrective::stride(n), 0.0);
                f
            })
            .collect();
        corrective::add(
            &self.pose_dirs,
            corrective::stride(n),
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

    /// Posed vertices for every frame: per-frame shape coefficients (or one set for all),
    /// per-frame joint rotations and translations. Frames go in batches of [`POSE_BATCH`], each
    /// sharing one pass over the correctives (split across threads by vertex), then skinned in
    /// parallel.
    pub fn pose_frames(
        &self,
        betas: &[Vec<f64>],
        poses: &[Vec<DVec3>],
        translations: &[DVec3],
    ) -> Vec<Vec<Vec3>> {
        let shared =
            (betas.len() <= 1).then(|| self.shape(betas.first().map_or(&[][..], |b| b.as_slice())));
        let frames: Vec<usize> = (0..poses.len()).collect();
        let mut out = Vec::with_capacity(frames.len());
        for chunk in frames.chunks(POSE_BATCH) {
            let own: Vec<ShapedBody> = match &shared {
                Some(_) => Vec::new(),
                None => chunk
                    .par_iter()
                    .map(|&t| self.shape(&betas[t.min(betas.len() - 1)]))
                    .collect(),
            };
            let shaped: Vec<&ShapedBody> = match &shared {
                Some(s) => vec![s; chunk.len()],
                None => own.iter().collect(),
            };
            let rots: Vec<Vec<DMat3>> = chunk.iter().map(|&t| self.rotations(&poses[t])).collect();
            let posed = self.corrected(&shaped, &rots);
            out.par_extend(chunk.par_iter().enumerate().map(|(i, &t)| {
                self.skin(
                    shaped[i],
                    &rots[i],
                    &posed[i],
                    translations.get(t).copied().unwrap_or(DVec3::ZERO),
                )
            }));
        }
        out
    }
}

/// Frames that share one pass over the pose correctives in [`BodyModel::pose_frames`]: their
/// features (64 × 486 floats, 124 kB) stay in the L2 cache while each vertex's corrective rows
/// are read once for all of them. Measured on one thread (2026-12-17, Zen 3): 8 frames per
/// pass 557 frames/s, 16 740, 48 940: the pass is bounded by memory bandwidth, not arithmetic.
pub const POSE_BATCH: usize = 64;

/// The pose-corrective product `posed[b][i] += Σ_k dirs[i][k] · features[b][k]` for a batch of
/// frames that share each row of `dirs`; with AVX2 and FMA when the CPU has them (checked at run
/// time, so the binary stays portable). Rows and features are padded with zeros to a multiple of
/// 8 lanes, so no dot product has a scalar tail. The one place in the library crates that needs
/// `unsafe`: calling a function compiled for CPU features detected at run time, and its
/// intrinsics.
#[allow(unsafe_code)]
mod corrective {
    use rayon::prelude::*;

    /// Lanes per vector.
    const LANES: usize = 8;

    /// A row's length once padded: `n` rounded up to whole vectors.
    pub fn stride(n: usize) -> usize {
        n.div_ceil(LANES) * LANES
    }

    /// `rows` of `n` values each (row-major), each padded with zeros to [`stride`]`(n)`.
    pub fn pad_rows(rows: &[f32], n: usize) -> Vec<f32> {
        let s = stride(n);
        let mut out = vec![0.0f32; rows.len() / n.max(1) * s];
        for (dst, src) in out.chunks_exact_mut(s).zip(rows.chunks_exact(n.max(1))) {
            dst[..n].copy_from_slice(src);
        }
        out
    }

    /// Rows per parallel task: 256 vertices' coordinates.
    const TASK_ROWS: usize = 3 * 256;

    /// Adds the correctives of every frame in `features` (each `stride` long) to the matching
    /// `posed` vector. Threads split the rows, so each row is read once for all frames however
    /// many threads there are.
    pub fn add(dirs: &[f32], stride: usize, features: &[Vec<f32>], posed: &mut [Vec<f32>]) {
        debug_assert!(stride.is_multiple_of(LANES));
        debug_assert!(features.iter().all(|f| f.len() == stride));
        let rows = dirs.len() / stride;
        let frames = features.len();
        let sums: Vec<(usize, Vec<Vec<f32>>)> = (0..rows.div_ceil(TASK_ROWS))
            .into_par_iter()
            .map(|task| {
                let (r0, r1) = (task * TASK_ROWS, ((task + 1) * TASK_ROWS).min(rows));
                let mut part = vec![vec![0.0f32; r1 - r0]; frames];
                add_dispatched(&dirs[r0 * stride..r1 * stride], stride, features, &mut part);
                (r0, part)
            })
            .collect();
        for (r0, part) in sums {
            for (pb, sb) in posed.iter_mut().zip(part) {
                for (p, s) in pb[r0..r0 + sb.len()].iter_mut().zip(sb) {
                    *p += s;
                }
            }
        }
    }

    /// The product on one thread, with the fastest kernel the CPU runs.
    fn add_dispatched(dirs: &[f32], stride: usize, features: &[Vec<f32>], posed: &mut [Vec<f32>]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the features the function is compiled for (checked above).
            unsafe { avx2::add(dirs, stride, features, posed) };
            return;
        }
        add_portable(dirs, stride, features, posed);
    }

    /// The same product in plain Rust, one row at a time: 8 independent lanes per frame.
    fn add_portable(dirs: &[f32], stride: usize, f: &[Vec<f32>], p: &mut [Vec<f32>]) {
        for (i, row) in dirs.chunks_exact(stride).enumerate() {
            for (fb, pb) in f.iter().zip(p.iter_mut()) {
                let mut acc = [0.0f32; LANES];
                for (x, y) in row.chunks_exact(LANES).zip(fb.chunks_exact(LANES)) {
                    for l in 0..LANES {
                        acc[l] += x[l] * y[l];
                    }
                }
                pb[i] += ((acc[0] + acc[4]) + (acc[1] + acc[5]))
                    + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
            }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn both_kernels_match_plain_dot_products_for_any_row_and_frame_count() {
            let mut r = geom::Rng::new(4);
            for (rows, n, frames) in [(1, 3, 1), (7, 54, 5), (8, 486, 9), (31, 17, 4), (2, 8, 12)] {
                let raw: Vec<f32> = (0..rows * n).map(|_| r.uniform(-1.0, 1.0) as f32).collect();
                let dirs = pad_rows(&raw, n);
                let features: Vec<Vec<f32>> = (0..frames)
                    .map(|_| {
                        let mut f: Vec<f32> = (0..n).map(|_| r.uniform(-1.0, 1.0) as f32).collect();
                        f.resize(stride(n), 0.0);
                        f
                    })
                    .collect();
                let start: Vec<Vec<f32>> = (0..frames)
                    .map(|_| (0..rows).map(|_| r.uniform(-1.0, 1.0) as f32).collect())
                    .collect();
                let want: Vec<Vec<f64>> = (0..frames)
                    .map(|b| {
                        (0..rows)
                            .map(|i| {
                                start[b][i] as f64
                                    + (0..n)
                                        .map(|k| raw[i * n + k] as f64 * features[b][k] as f64)
                                        .sum::<f64>()
                            })
                            .collect()
                    })
                    .collect();
                let mut fast = start.clone();
                add(&dirs, stride(n), &features, &mut fast);
                let mut plain = start.clone();
                add_portable(&dirs, stride(n), &features, &mut plain);
                for (got, what) in [(&fast, "dispatched"), (&plain, "portable")] {
                    for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
                        assert!(
                            (*g as f64 - w).abs() < 1e-4 * (1.0 + w.abs()),
                            "{what}: {g} vs {w}"
                        );
                    }
                }
            }
        }
    }

    /// The AVX2 kernel: tiles of 3 rows (one vertex) × 4 frames, 12 accumulators held in
    /// registers, so each step loads 7 vectors for 12 multiply-adds and enough of them are
    /// independent to hide the multiply-add latency. Each vertex's rows are read from memory
    /// once for every frame of the batch.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use std::arch::x86_64::*;

        /// Adds every frame's correctives; see [`super::add`].
        #[target_feature(enable = "avx2,fma")]
        pub unsafe fn add(dirs: &[f32], stride: usize, f: &[Vec<f32>], p: &mut [Vec<f32>]) {
            let rows = dirs.len() / stride;
            let mut i = 0;
            while i + 3 <= rows {
                let r = &dirs[i * stride..(i + 3) * stride];
                let mut b = 0;
                while b + 4 <= f.len() {
                    // SAFETY: AVX2 and FMA are enabled for this function.
                    let s = unsafe { tile::<3, 4>(r, stride, &f[b..b + 4]) };
                    for (k, pb) in p[b..b + 4].iter_mut().enumerate() {
                        for (j, sj) in s.iter().enumerate() {
                            pb[i + j] += sj[k];
                        }
                    }
                    b += 4;
                }
                while b < f.len() {
                    // SAFETY: as above.
                    let s = unsafe { tile::<3, 1>(r, stride, &f[b..b + 1]) };
                    for (j, sj) in s.iter().enumerate() {
                        p[b][i + j] += sj[0];
                    }
                    b += 1;
                }
                i += 3;
            }
            while i < rows {
                let r = &dirs[i * stride..(i + 1) * stride];
                for (fb, pb) in f.iter().zip(p.iter_mut()) {
                    // SAFETY: as above.
                    let s = unsafe { tile::<1, 1>(r, stride, std::slice::from_ref(fb)) };
                    pb[i] += s[0][0];
                }
                i += 1;
            }
        }

        /// `R` rows (consecutive, `stride` apart in `rows`) dotted with `B` frames' features.
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        unsafe fn tile<const R: usize, const B: usize>(
            rows: &[f32],
            stride: usize,
            f: &[Vec<f32>],
        ) -> [[f32; B]; R] {
            assert!(rows.len() >= R * stride && f.len() >= B);
            for fb in &f[..B] {
                assert!(fb.len() >= stride);
            }
            let mut acc = [[_mm256_setzero_ps(); B]; R];
            let mut k = 0;
            while k < stride {
                // SAFETY: k + 8 ≤ stride ≤ every slice's length past its row start (asserted).
                unsafe {
                    let mut x = [_mm256_setzero_ps(); R];
                    for (r, xr) in x.iter_mut().enumerate() {
                        *xr = _mm256_loadu_ps(rows.as_ptr().add(r * stride + k));
                    }
                    for (b, fb) in f[..B].iter().enumerate() {
                        let y = _mm256_loadu_ps(fb.as_ptr().add(k));
                        for r in 0..R {
                            acc[r][b] = _mm256_fmadd_ps(x[r], y, acc[r][b]);
                        }
                    }
                }
                k += 8;
            }
            let mut out = [[0.0f32; B]; R];
            for r in 0..R {
                for b in 0..B {
                    out[r][b] = sum(acc[r][b]);
                }
            }
            out
        }

        /// The sum of a vector's 8 lanes.
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        fn sum(v: __m256) -> f32 {
            let half = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
            let pair = _mm_add_ps(half, _mm_movehl_ps(half, half));
            _mm_cvtss_f32(_mm_add_ss(pair, _mm_shuffle_ps::<1>(pair, pair)))
        }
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
