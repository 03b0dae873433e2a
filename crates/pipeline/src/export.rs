//! A result into files animation tools read (docs/export.md): one glTF binary, a Blender set-up
//! script for it, an OBJ sequence folder, or npz poses with AMASS-like body files.

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::Progress;
use bundle::LoadOptions;
use bundle::npy::NpzWriter;
use bundle::{OutputFile, OutputRules};
use std::path::{Path, PathBuf};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// One glTF 2.0 binary: animated object nodes, people as skinned rigs (the shipped body)
    /// or morph-target meshes, the camera.
    Glb,
    /// A Python script for Blender that imports the glb of the same name and sets the frame
    /// rate, frame range, active camera and image size.
    BlendScript,
    /// A folder with one OBJ per frame (objects and people).
    Obj,
    /// Object poses, and for people with motion parameters AMASS-like files beside them.
    Npz,
}

/// What to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// The format.
    pub format: ExportFormat,
    /// Colour vertices by object part and body part (glb).
    pub part_colours: bool,
    /// Faces of an object meeting at more than this angle (degrees) get a hard edge (glb, obj).
    pub crease_deg: f32,
    /// Put before every bone name (glb).
    pub bone_prefix: String,
    /// The glTF file a blend script imports by default (its file name, beside the script);
    /// `None`: the script's own name with `.glb`.
    pub glb_name: Option<String>,
    /// Replace an earlier OBJ sequence folder hoipage wrote at the output.
    pub force: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        let glb = export::GlbOptions::default();
        Self {
            format: ExportFormat::Glb,
            part_colours: glb.part_colours,
            crease_deg: glb.crease_deg,
            bone_prefix: glb.bone_prefix,
            glb_name: None,
            force: false,
        }
    }
}

/// What [`export()`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOutcome {
    /// Every file or folder written, the main output first.
    pub written: Vec<PathBuf>,
    /// Bytes written in all.
    pub bytes: usize,
}

/// Exports the result at `result` (its folder or `result.json`) to `output`. The output is
/// checked (and an OBJ folder claimed) before the work; every file goes into place atomically.
pub fn export(
    result: &Path,
    output: &Path,
    options: &ExportOptions,
    progress: &dyn Progress,
) -> Result<ExportOutcome> {
    let inputs = [result.to_path_buf()];
    let file_rules = OutputRules::new(options.force, inputs.clone());
    let (obj_out, file_out) = if options.format == ExportFormat::Obj {
        let dir = open_output(
            output,
            bundle::OutputKind::ObjSequence,
            options.force,
            &inputs,
            progress,
        )?;
        (Some(dir), None)
    } else {
        (None, Some(OutputFile::create(output, &file_rules)?))
    };
    let main_file =
        || file_out.ok_or_else(|| PipelineError::Failed("the output file was not opened".into()));
    let opened = bundle::open_result(result, &LoadOptions::default())?;
    let (bundle, poses) = (&opened.bundle, &opened.poses);
    let mut written = vec![output.to_path_buf()];
    let bytes = match options.format {
        ExportFormat::Obj => {
            let out = obj_out
                .ok_or_else(|| PipelineError::Failed("the OBJ folder was not opened".into()))?;
            let mut total = 0;
            for (name, text) in export::obj_sequence(bundle, poses, options.crease_deg) {
                total += text.len();
                out.write(&name, text.as_bytes())?;
            }
            out.commit()?;
            total
        }
        ExportFormat::Glb => {
            let bytes = export::glb(
                bundle,
                poses,
                &export::GlbOptions {
                    part_colours: options.part_colours,
                    crease_deg: options.crease_deg,
                    bone_prefix: options.bone_prefix.clone(),
                },
            );
            main_file()?.commit(&bytes)?;
            bytes.len()
        }
        ExportFormat::BlendScript => {
            let glb_name = match &options.glb_name {
                Some(n) => n.clone(),
                None => output
                    .with_extension("glb")
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "scene.glb".into()),
            };
            let text = export::blend_script(bundle, poses.first().map_or(0, Vec::len), &glb_name);
            main_file()?.commit(text.as_bytes())?;
            text.len()
        }
        ExportFormat::Npz => {
            let t = bundle.manifest.frame_count;
            let mut w = NpzWriter::new();
            let (shape, flat) = bundle::result::pose_array(bundle, poses);
            w.add("object_poses", &shape, &flat);
            w.add("mocap_framerate", &[], &[bundle.manifest.fps]);
            let main = w.finish();
            let mut total = main.len();
            // People with motion parameters: one AMASS-like file each, checked before any is
            // written.
            let mut people = Vec::new();
            for h in &bundle.humans {
                let Some(m) = &h.motion else { continue };
                let name = PathBuf::from(format!(
                    "{}_{}.npz",
                    output.with_extension("").display(),
                    h.name.replace(|c: char| !c.is_ascii_alphanumeric(), "_")
                ));
                let file = OutputFile::create(&name, &file_rules)?;
                people.push((file, amass_like(m, t, bundle.manifest.fps)));
            }
            main_file()?.commit(&main)?;
            for (file, bytes) in people {
                total += bytes.len();
                written.push(file.commit(&bytes)?);
            }
            total
        }
    };
    Ok(ExportOutcome { written, bytes })
}

/// A motion as an AMASS-like npz: `trans`, `root_orient`, `poses` (T × 165, body joints after
/// the root, hands and face zero), `betas`, `mocap_framerate`.
fn amass_like(m: &body::SmplxMotion, t: usize, fps: f64) -> Vec<u8> {
    let mut poses165 = vec![0.0f64; t * 165];
    for f in 0..t.min(m.frame_count()) {
        poses165[f * 165..f * 165 + 3].copy_from_slice(&m.global_orient[f].to_array());
        for (j, b) in m.body_pose[f].iter().enumerate() {
            poses165[f * 165 + 3 + 3 * j..f * 165 + 6 + 3 * j].copy_from_slice(&b.to_array());
        }
    }
    let trans: Vec<f64> = m.transl.iter().flat_map(|v| v.to_array()).collect();
    let root: Vec<f64> = m.global_orient.iter().flat_map(|v| v.to_array()).collect();
    let betas: Vec<f64> = m.betas.first().cloned().unwrap_or_else(|| vec![0.0; 10]);
    let mut pw = NpzWriter::new();
    pw.add("trans", &[t, 3], &trans)
        .add("root_orient", &[t, 3], &root)
        .add("poses", &[t, 165], &poses165)
        .add("betas", &[betas.len()], &betas)
        .add("mocap_framerate", &[], &[fps]);
    pw.finish()
}
