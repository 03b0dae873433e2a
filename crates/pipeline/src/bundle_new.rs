//! `hoipage bundle new`: a valid bundle from the pieces a user has (a PAG, meshes and their
//! labels, motions or built-in clips, a camera), and `hoipage bundle check`: everything the
//! loader would refuse or a fit would stumble on, without fitting (docs/bundle.md §11).

use crate::error::{PipelineError, Result};
use crate::fs::open_output;
use crate::progress::Progress;
use bundle::audit::{Finding, Severity, audit};
use bundle::manifest::{
    BodyModelSpec, CameraSpec, ClipSpec, HumanSpec, Intrinsics, Manifest, MotionSpec, ObjectSpec,
    ObservationsSpec, PartsSpec,
};
use bundle::{LoadOptions, LoadedBundle};
use std::path::{Path, PathBuf};

/// How one person moves in a new bundle.
#[derive(Debug, Clone, PartialEq)]
pub enum PersonMotion {
    /// A GVHMR-style motion `.npz` (copied into the bundle).
    File(PathBuf),
    /// A built-in clip placed in the world.
    Clip(ClipSpec),
}

/// One object of a new bundle.
#[derive(Debug, Clone, PartialEq)]
pub struct NewObject {
    /// The PAG object's name.
    pub name: String,
    /// Its mesh (.obj, .ply or .glb; copied).
    pub mesh: PathBuf,
    /// Per-vertex part labels (.json or .npy, docs/bundle.md §3; copied); the mesh's group
    /// names otherwise.
    pub labels: Option<PathBuf>,
    /// Canonical up axis (`+y` when `None`).
    pub up: Option<String>,
    /// File units to metres.
    pub scale: f64,
}

/// What `hoipage bundle new` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct BundleNewOptions {
    /// The new bundle folder.
    pub output: PathBuf,
    /// Replace an earlier bundle hoipage wrote there.
    pub force: bool,
    /// The PAG (checked; copied as `pag.json`).
    pub pag: PathBuf,
    /// One per PAG object.
    pub objects: Vec<NewObject>,
    /// One per PAG person: name and motion.
    pub people: Vec<(String, PersonMotion)>,
    /// The user's SMPL-X `.npz` to pose the people with (referenced, never copied: the files
    /// are licensed); the shipped body when `None`.
    pub smplx: Option<PathBuf>,
    /// Frames of the video.
    pub frames: usize,
    /// Its frame rate.
    pub fps: f64,
    /// Its width and height in pixels.
    pub image_size: (u32, u32),
    /// Focal length in pixels (the principal point is the image centre).
    pub focal_px: f64,
}

/// Writes the bundle and returns its manifest path and the audit of the bundle as written.
pub fn bundle_new(
    o: &BundleNewOptions,
    progress: &dyn Progress,
) -> Result<(PathBuf, Vec<Finding>)> {
    let bad = |m: String| PipelineError::Options(m);
    if o.frames == 0 {
        return Err(bad("--frames must be at least 1".into()));
    }
    if !(o.fps.is_finite() && o.fps > 0.0) {
        return Err(bad(format!("--fps {}: expected a positive number", o.fps)));
    }
    if !(o.focal_px.is_finite() && o.focal_px > 0.0) {
        return Err(bad(format!(
            "--focal {}: expected a positive number of pixels",
            o.focal_px
        )));
    }
    // The loader's own check: the PAG a bundle may name.
    let graph = &bundle::load::read_pag(&o.pag)?;
    // Every PAG object and person needs its piece, and nothing else is accepted.
    for obj in &graph.objects {
        if !o.objects.iter().any(|n| n.name == obj.name) {
            return Err(bad(format!(
                "the PAG's object {:?} has no --mesh; give --mesh \"{}=PATH\"",
                obj.name, obj.name
            )));
        }
    }
    for n in &o.objects {
        if graph.object_index(&n.name).is_none() {
            let names: Vec<&str> = graph.objects.iter().map(|x| x.name.as_str()).collect();
            return Err(bad(format!(
                "--mesh {:?}: the PAG has no object of that name; its objects: {}",
                n.name,
                names.join(", ")
            )));
        }
    }
    for p in &graph.people {
        if !o.people.iter().any(|(n, _)| *n == p.name) {
            return Err(bad(format!(
                "the PAG's {:?} has no motion; give --clip \"{}=walk\" --start \"{}=X,Y,Z\" or --motion \"{}=FILE\"",
                p.name, p.name, p.name, p.name
            )));
        }
    }
    for (n, _) in &o.people {
        if graph.person_index(n).is_none() {
            return Err(bad(format!("{n:?}: the PAG has no person of that name")));
        }
    }
    let mut inputs = vec![o.pag.clone()];
    inputs.extend(o.objects.iter().map(|n| n.mesh.clone()));
    inputs.extend(o.objects.iter().filter_map(|n| n.labels.clone()));
    let dir = open_output(
        &o.output,
        bundle::OutputKind::Bundle,
        o.force,
        &inputs,
        progress,
    )?;
    let copy = |from: &Path, rel: &str| -> Result<()> {
        let bytes = geom::file::read(from)
            .map_err(|e| bad(format!("{}: cannot read: {e}", from.display())))?;
        Ok(dir.write(rel, &bytes)?)
    };
    copy(&o.pag, "pag.json")?;
    let mut objects = Vec::new();
    for obj in &graph.objects {
        let n = o
            .objects
            .iter()
            .find(|n| n.name == obj.name)
            .expect("checked above");
        let ext = extension(&n.mesh)?;
        if ext == "gltf" {
            return Err(bad(format!(
                "{}: a .gltf usually keeps its buffers in other files; convert it to .glb (one file) first",
                n.mesh.display()
            )));
        }
        let stem = bundle::write::file_stem(&n.name);
        let mesh_rel = format!("objects/{stem}.{ext}");
        copy(&n.mesh, &mesh_rel)?;
        if ext == "obj" {
            copy_material_libraries(&n.mesh, &dir, progress)?;
        }
        let parts = match &n.labels {
            None => PartsSpec::Names,
            Some(l) => {
                let lext = extension(l)?;
                let rel = format!("objects/{stem}_labels.{lext}");
                copy(l, &rel)?;
                PartsSpec::VertexLabels {
                    labels: rel,
                    // An .npy indexes the PAG's parts of the object, in PAG order.
                    parts: if lext == "npy" {
                        obj.parts.clone()
                    } else {
                        Vec::new()
                    },
                }
            }
        };
        objects.push(ObjectSpec {
            name: n.name.clone(),
            mesh: mesh_rel,
            scale: n.scale,
            up: n.up.clone().unwrap_or_else(|| "+y".into()),
            forward: None,
            parts: Some(parts),
            points: None,
            sdf: None,
            symmetry: None,
        });
    }
    let body_model = match &o.smplx {
        None => BodyModelSpec {
            path: None,
            kind: "hoipage-body".into(),
        },
        Some(p) => BodyModelSpec {
            path: Some(
                std::path::absolute(p)
                    .unwrap_or_else(|_| p.clone())
                    .display()
                    .to_string(),
            ),
            kind: "smplx".into(),
        },
    };
    let mut humans = Vec::new();
    for person in &graph.people {
        let (_, motion) = o
            .people
            .iter()
            .find(|(n, _)| *n == person.name)
            .expect("checked");
        let motion = match motion {
            PersonMotion::Clip(c) => MotionSpec::Clip(c.clone()),
            PersonMotion::File(f) => {
                let rel = format!(
                    "humans/{}_motion.npz",
                    bundle::write::file_stem(&person.name)
                );
                copy(f, &rel)?;
                MotionSpec::File(rel)
            }
        };
        humans.push(HumanSpec {
            name: person.name.clone(),
            vertices: None,
            faces: None,
            part_labels: None,
            body_model: Some(body_model.clone()),
            motion: Some(motion),
        });
    }
    let (w, h) = o.image_size;
    let manifest = Manifest {
        hoipage_bundle: bundle::manifest::BUNDLE_VERSION,
        name: None,
        frame_count: o.frames,
        fps: o.fps,
        image_size: [w, h],
        axes: Default::default(),
        pag: "pag.json".into(),
        camera: CameraSpec {
            intrinsics: Intrinsics::Inline([
                [o.focal_px, 0.0, w as f64 / 2.0],
                [0.0, o.focal_px, h as f64 / 2.0],
                [0.0, 0.0, 1.0],
            ]),
            units: "pixels".into(),
        },
        objects,
        humans,
        observations: ObservationsSpec::default(),
        alignment: None,
        init: None,
        ground_truth: None,
        video: None,
        // The user's SMPL-X file stays where it is, outside the bundle.
        allow_outside_paths: o.smplx.is_some(),
    };
    dir.write_json("scene.json", &manifest)?;
    let staged = dir.path("scene.json");
    // Load what was written before it appears: a bundle new writes is one optimize can read.
    let loaded = LoadedBundle::load(&staged, &LoadOptions::default())?;
    let findings = audit(&loaded);
    let root = dir.commit()?;
    Ok((root.join("scene.json"), findings))
}

/// Loads the bundle at `path` (the folder or its manifest) and audits it; a load error is the
/// first finding, as an error.
pub fn bundle_check(path: &Path) -> Vec<Finding> {
    match LoadedBundle::load(path, &LoadOptions::default()) {
        Ok(b) => audit(&b),
        Err(e) => vec![Finding {
            severity: Severity::Error,
            at: e
                .key
                .clone()
                .unwrap_or_else(|| e.file.display().to_string()),
            message: e.to_string(),
        }],
    }
}

fn extension(p: &Path) -> Result<String> {
    let ext = p
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "obj" | "ply" | "glb" | "gltf" | "json" | "npy" | "npz" => Ok(ext),
        _ => Err(PipelineError::Options(format!(
            "{}: expected a .obj, .ply or .glb mesh, a .json or .npy label file, or an .npz motion",
            p.display()
        ))),
    }
}

/// Copies the `.mtl` files an OBJ names, when they are beside it (textures are not copied).
fn copy_material_libraries(
    mesh: &Path,
    dir: &bundle::AtomicDir,
    progress: &dyn Progress,
) -> Result<()> {
    let Ok(bytes) = geom::file::read(mesh) else {
        return Ok(());
    };
    let folder = mesh.parent().unwrap_or(Path::new("."));
    for line in String::from_utf8_lossy(&bytes).lines() {
        let Some(name) = line.strip_prefix("mtllib ") else {
            continue;
        };
        let name = name.trim();
        if geom::file::escapes_folder(name).is_some() {
            progress.warn(&format!(
                "warning: {}: material library {name:?} is outside the mesh's folder; not copied",
                mesh.display()
            ));
            continue;
        }
        let from = folder.join(name);
        if let Ok(b) = geom::file::read(&from) {
            dir.write(&format!("objects/{name}"), &b)?;
        }
    }
    Ok(())
}
