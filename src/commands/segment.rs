//! `hoipage segment`: ground PAG part names on an object mesh, from multi-view part masks or from
//! the mesh's own group names (docs/segment.md).

use anyhow::Result;
use clap::Args;
use pipeline::{SegmentOptions, SegmentOutcome};
use std::path::PathBuf;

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
    #[arg(long, value_name = "DIR", conflicts_with_all = ["masks", "from_names", "from_vertex_labels"])]
    pub render: Option<PathBuf>,
    /// Vote the part masks in DIR/masks/PART/view_NNN.png onto the points of a folder that
    /// --render wrote.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["from_names", "from_vertex_labels"])]
    pub masks: Option<PathBuf>,
    /// Label parts by the mesh's OBJ group or glTF node names instead of masks.
    #[arg(long, conflicts_with = "from_vertex_labels")]
    pub from_names: bool,
    /// Label parts from per-vertex labels of an OBJ or PLY mesh file: a JSON
    /// {"part": [vertex indices]} (PHOSA's layout; 0-based, in the file's `v` order) or a (V,)
    /// int .npy indexing --parts. Faces take their vertices' majority label.
    #[arg(long, value_name = "FILE")]
    pub from_vertex_labels: Option<PathBuf>,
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

/// Runs the command.
pub fn run(args: SegmentArgs) -> Result<u8> {
    let options = SegmentOptions {
        mesh: args.mesh.clone(),
        parts: args.parts.clone(),
        render: args.render.clone(),
        masks: args.masks.clone(),
        from_names: args.from_names,
        from_vertex_labels: args.from_vertex_labels.clone(),
        output: args.output.clone(),
        force: args.force,
        bundle: args.bundle.clone(),
        object: args.object.clone(),
        size: super::render::parse_size(&args.size)?,
        samples: args.samples,
        seed: args.seed,
        allow_outside_paths: args.allow_outside_paths,
        up: args.up.clone(),
    };
    match pipeline::segment(&options, &crate::progress::Bars::new(false, false))? {
        SegmentOutcome::Views {
            dir,
            views,
            points,
            adapter,
        } => eprintln!(
            "wrote {views} views of {points} sampled points to {} on {adapter}; put the detector's masks in {}/masks/<part>/view_NNN.png and run with --masks",
            dir.display(),
            dir.display()
        ),
        SegmentOutcome::Labels {
            counts,
            unlabeled,
            labels_dir,
            bundle_manifest,
        } => {
            if let Some(d) = labels_dir {
                eprintln!("wrote {}", d.display());
            }
            if let (Some(m), Some(name)) = (bundle_manifest, &args.object) {
                eprintln!("wrote the labelled points of {name:?} into {}", m.display());
            }
            for (p, n) in &counts {
                println!("{p:<24} {n:>7} points");
            }
            println!("{:<24} {unlabeled:>7} points", "(unlabeled)");
        }
    }
    Ok(crate::exit::OK)
}
