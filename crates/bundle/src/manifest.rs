//! `scene.json`, the bundle's manifest, as serde types (docs/bundle.md §2–§8).

use crate::axes::AxesSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The version of the bundle format this build reads and writes.
pub const BUNDLE_VERSION: u32 = 1;
/// The version of the result format this build writes.
pub const RESULT_VERSION: u32 = 1;

/// The manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Format version.
    pub hoipage_bundle: u32,
    /// A label for people.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Number of frames.
    pub frame_count: usize,
    /// Frames per second.
    pub fps: f64,
    /// Video width and height in pixels.
    pub image_size: [u32; 2],
    /// World axes.
    #[serde(default)]
    pub axes: AxesSpec,
    /// The PAG file.
    pub pag: String,
    /// Camera intrinsics.
    pub camera: CameraSpec,
    /// Objects.
    pub objects: Vec<ObjectSpec>,
    /// People.
    pub humans: Vec<HumanSpec>,
    /// Observations.
    pub observations: ObservationsSpec,
    /// Per-frame point-map alignment (T,4,4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<String>,
    /// Initial rotations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<InitSpec>,
    /// Ground-truth poses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<GroundTruthSpec>,
    /// The reference video's RGB frames, for overlays (`hoipage render --overlay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub video: Option<VideoSpec>,
    /// Follow paths that are absolute or leave the bundle folder (meshes kept in a shared
    /// library, say); refused by default (docs/bundle.md §2).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_outside_paths: bool,
}

/// The reference video as image files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VideoSpec {
    /// One PNG or JPEG per frame, a `{frame}` / `{frame:05}` template relative to the bundle.
    pub frames: String,
}

/// Camera intrinsics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// A (T,3,3) array file, or one inline matrix.
    pub intrinsics: Intrinsics,
    /// `"pixels"` (default) or `"normalized"`.
    #[serde(default = "pixels", skip_serializing_if = "is_pixels")]
    pub units: String,
}

fn pixels() -> String {
    "pixels".into()
}

fn is_pixels(s: &String) -> bool {
    s == "pixels"
}

/// Intrinsics as a file or inline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Intrinsics {
    /// One matrix for every frame.
    Inline([[f64; 3]; 3]),
    /// A (T,3,3) array file.
    File(String),
}

/// One object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// PAG object name.
    pub name: String,
    /// Mesh file.
    pub mesh: String,
    /// File units to metres.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub scale: f64,
    /// Canonical up axis.
    #[serde(default = "plus_y", skip_serializing_if = "is_plus_y")]
    pub up: String,
    /// Canonical forward axis (the object's front), perpendicular to `up`; default from `up`
    /// ([`crate::axes::default_forward`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forward: Option<String>,
    /// Where part labels come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<PartsSpec>,
    /// Pre-sampled points.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<PointsSpec>,
    /// Precomputed SDF grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sdf: Option<SdfSpec>,
    /// The object's symmetries, for pose errors that forgive them (docs/metrics.md): `"none"`,
    /// `"detect"` (the default: found from the points), or a list of generators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symmetry: Option<SymmetrySpec>,
}

/// `symmetry` of an object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SymmetrySpec {
    /// `"none"` or `"detect"`.
    Keyword(String),
    /// Generators of the group, in canonical axes.
    Generators(Vec<SymmetryGeneratorSpec>),
}

/// One generator: `{"revolution": [x, y, z]}` or `{"axis": [x, y, z], "fold": n}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum SymmetryGeneratorSpec {
    /// Any turn about the axis.
    Revolution {
        /// The axis.
        revolution: [f64; 3],
    },
    /// Turns by multiples of 360°/fold about the axis.
    Discrete {
        /// The axis.
        axis: [f64; 3],
        /// The order.
        fold: u32,
    },
}

fn one() -> f64 {
    1.0
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

fn plus_y() -> String {
    "+y".into()
}

fn is_plus_y(s: &String) -> bool {
    s == "+y"
}

/// Part labels of an object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "from", rename_all = "snake_case", deny_unknown_fields)]
pub enum PartsSpec {
    /// From OBJ group or glTF node names.
    Names,
    /// From a per-face label array.
    FaceLabels {
        /// (F,) int array file.
        labels: String,
        /// Names of the labels.
        parts: Vec<String>,
    },
    /// From per-vertex labels of the mesh file: a (V,) int array indexing `parts`, or a JSON
    /// object `{"part": [vertex indices]}` whose keys are the parts.
    VertexLabels {
        /// `.npy` or `.json` file.
        labels: String,
        /// Names of the labels (the `.npy` form only).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        parts: Vec<String>,
    },
    /// From the labels of `points`.
    PointLabels,
}

/// Pre-sampled surface points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointsSpec {
    /// (N,3) float file in mesh coordinates (before `scale`).
    pub positions: String,
    /// (N,) int file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<String>,
    /// Names of the labels.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<String>,
}

/// A precomputed SDF grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdfSpec {
    /// (D,D,D) float file, metres, negative inside.
    pub path: String,
    /// Lower corner, metres.
    pub min: [f64; 3],
    /// Upper corner, metres.
    pub max: [f64; 3],
}

/// One person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanSpec {
    /// PAG person name.
    pub name: String,
    /// (T,V,3) float file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<String>,
    /// (F,3) int file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faces: Option<String>,
    /// (V,) int file of body-part codes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part_labels: Option<String>,
    /// A body model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_model: Option<BodyModelSpec>,
    /// Motion for the body model: a parameter file or a built-in clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<MotionSpec>,
}

/// A person's motion (docs/bundle.md §4): a GVHMR-style `.npz` of SMPL-X parameters, or one of
/// the built-in clips (docs/bodies.md §6) placed in the world.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MotionSpec {
    /// The `.npz` file, relative to the bundle.
    File(String),
    /// A built-in clip.
    Clip(ClipSpec),
}

impl MotionSpec {
    /// The parameter file, when the motion is one.
    pub fn file(&self) -> Option<&str> {
        match self {
            MotionSpec::File(f) => Some(f),
            MotionSpec::Clip(_) => None,
        }
    }
}

impl<'de> Deserialize<'de> for MotionSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<MotionSpec, D::Error> {
        use serde::de::Error;
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::String(s) => Ok(MotionSpec::File(s)),
            v @ serde_json::Value::Object(_) => serde_json::from_value(v)
                .map(MotionSpec::Clip)
                .map_err(|e| D::Error::custom(format!("a clip motion: {e}"))),
            other => Err(D::Error::custom(format!(
                "expected the path of a motion .npz or a clip {{\"clip\": \"walk\", \"start\": [x, y, z], …}}, found {other}"
            ))),
        }
    }
}

/// A built-in clip placed in the world: the person starts standing at `start` (the floor point
/// under the pelvis, in the bundle's axes, metres) facing the camera, turned by `heading_deg`
/// about world up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipSpec {
    /// The clip's name (`walk`, `stand-hold`, `lift`, `push`, `sit`).
    pub clip: String,
    /// The floor point under the pelvis at frame 0, world frame in the bundle's axes, metres.
    pub start: [f64; 3],
    /// Turn about world up from facing the camera, degrees, right-handed about up.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub heading_deg: f64,
    /// Turn about world up spread evenly over the clip, degrees: a walk along a curve.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub turn_deg: f64,
    /// Start this many seconds into the clip's periodic movements.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub start_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// A body model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyModelSpec {
    /// The `.npz`; optional for `"hoipage-body"` (the built-in copy is used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// `"smplx"` or `"hoipage-body"`.
    pub kind: String,
}

/// Observations: raw, lifted, or both.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationsSpec {
    /// Lifted per-object sets.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub objects: BTreeMap<String, LiftedObjectSpec>,
    /// Lifted per-person sets.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub humans: BTreeMap<String, LiftedHumanSpec>,
    /// Raw point maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point_maps: Option<PointMapSpec>,
    /// Raw depth maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<DepthSpec>,
    /// Raw masks, one PNG per frame and object, part or person.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masks: Option<MaskSpec>,
    /// Raw label masks, one PNG per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label_masks: Option<LabelMaskSpec>,
}

impl ObservationsSpec {
    /// Whether the raw form (point maps or depth, with masks) is given.
    pub fn has_raw(&self) -> bool {
        (self.point_maps.is_some() || self.depth.is_some())
            && (self.masks.is_some() || self.label_masks.is_some())
    }

    /// Whether the lifted form is given.
    pub fn has_lifted(&self) -> bool {
        !self.objects.is_empty() || !self.humans.is_empty()
    }
}

/// Per-frame point maps (H,W,3) in the camera's OpenCV axes (MoGe's `points`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointMapSpec {
    /// Path template with `{frame}` or `{frame:05}`.
    pub path: String,
}

/// Per-frame depth maps, back-projected with the camera intrinsics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthSpec {
    /// Path template with `{frame}` or `{frame:05}`.
    pub path: String,
    /// `"png16_mm"` (16-bit grey PNG, millimetres, 0 invalid) or `"npy_m"` ((H,W) float metres).
    pub format: String,
}

/// One mask PNG per frame and per object, part or person (path templates).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskSpec {
    /// Object name → template.
    #[serde(default)]
    pub objects: BTreeMap<String, String>,
    /// Object name → part name → template.
    #[serde(default)]
    pub parts: BTreeMap<String, BTreeMap<String, String>>,
    /// Person name → template.
    #[serde(default)]
    pub humans: BTreeMap<String, String>,
}

/// One grey label PNG per frame whose values name objects, `"<object>, <part>"` nodes or people.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelMaskSpec {
    /// Path template with `{frame}` or `{frame:05}`.
    pub path: String,
    /// Pixel value (as a decimal string) → the name it stands for; 0 is background.
    pub values: BTreeMap<String, String>,
}

/// Lifted observations of an object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftedObjectSpec {
    /// The `.npz`.
    pub path: String,
    /// Names of the part labels.
    #[serde(default)]
    pub parts: Vec<String>,
}

/// Lifted observations of a person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftedHumanSpec {
    /// The `.npz`.
    pub path: String,
}

/// Initial rotations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitSpec {
    /// Yaw candidates, for all objects or per object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<YawSpec>,
    /// (K,O,3,3) float file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotations: Option<String>,
}

/// Yaw candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum YawSpec {
    /// One list for every object.
    All(Vec<f64>),
    /// A list per object name.
    PerObject(BTreeMap<String, Vec<f64>>),
}

/// Ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundTruthSpec {
    /// (O,T,4,4) float file.
    pub poses: String,
    /// (T,4,4) float file: the true point-map alignment (synthetic scenes), to grade `hoipage
    /// align`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<String>,
}
