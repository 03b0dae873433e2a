//! Switches between hoipage's defaults and the reference code's behaviour. Each default that
//! differs from the reference is argued in `docs/objective.md`; [`ObjectiveSettings::reference`]
//! reproduces the reference term by term (checked by the conformance test).

use geom::Outside;
use serde::{Deserialize, Serialize};

/// How nearest-neighbour distances to an object's points are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistanceBackend {
    /// Exact nearest neighbour (k-d tree in the canonical frame), as the reference.
    Exact,
    /// Trilinear squared-distance grids in the canonical frame: approximate, several times
    /// faster; falls back to exact where no grid was built.
    Grid,
}

/// Which hand (or foot, arm, …) a contact edge uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSide {
    /// The side the PAG names.
    Named,
    /// The reference: the closer side, whatever the PAG says (and both sides as one set when
    /// the PAG names both on the same object part).
    Closer,
}

/// Which edges the PAG's `is_rel_static` flag holds the two parts still on (`contact_drift`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StaticContact {
    /// Continuous edges only: a non-continuous edge is in contact for part of the clip, and
    /// holding its parts still over every frame drags the object along with a hand that is
    /// still reaching for it; such an edge pays the sliding form (docs/objective.md).
    ContinuousEdges,
    /// The reference: every edge flagged `is_rel_static`, whether continuous or not.
    AsFlagged,
}

/// What a translating object's acceleration (`object_smooth_trans`) is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SmoothFrame {
    /// The object's holder where it has one (the default): a translating object with
    /// continuous, relatively static body contacts pays the acceleration of its position
    /// relative to the mean centre of those body parts. A carried suitcase swings with the hand;
    /// smoothing it in the world pulls it off the hand at every step (docs/objective.md).
    Holder,
    /// The acceleration in the world (the reference; `--smooth-frame world`).
    World,
}

/// How a posed object point is projected for the 2D terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// World points are camera-frame points: project them as they are.
    Direct,
    /// The reference: apply the frame's point-map alignment to the posed points first.
    ReferenceAlignment,
}

/// The unit in which the 2D terms measure a mask pixel's distance to the projected object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PixelUnit {
    /// Metres at the frame's observed depth (the default): the pixel distance times the
    /// object's observed depth over the focal length. The 2D terms then pull alike at any image
    /// resolution and distance, on the 3D terms' scale (docs/objective.md).
    ObservedDepth,
    /// Pixels, as the reference: the 2D terms' pull grows with the square of the resolution and
    /// shrinks with the square of the object's distance.
    Pixel,
}

/// Results written before the unit was a setting measured in pixels.
fn pixel_unit_before_setting() -> PixelUnit {
    PixelUnit::Pixel
}

/// How term weights move from their start to their end value over the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightRamp {
    /// `w0 + (w1 − w0)·i/(n − 1)`: the last step gets `w1`.
    EndInclusive,
    /// The reference: `w0 + (w1 − w0)·i/n`, never reaching `w1`.
    Reference,
}

/// The rotation smoothness of objects the PAG says do not rotate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotationVelocity {
    /// Squared geodesic angle between consecutive rotations (the paper's formula).
    Geodesic,
    /// The reference: squared difference of rotation vectors, which depends on the world frame.
    RotationVector,
}

/// The robust kernel of the 3D fitting terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitKernel {
    /// Geman–McClure on each point's squared distance, ρ²d²/(d² + ρ²) with ρ in metres, then
    /// the mean: quadratic near the optimum like a plain Chamfer distance, bounded for outliers.
    PointwiseGemanMcClure {
        /// Scale in metres.
        rho: f64,
    },
    /// The reference: Geman–McClure (ρ = `robust_rho` m²) on each frame's *mean* squared
    /// distance, which is quartic in distance near the optimum and so pulls very weakly.
    ReferenceMeanGemanMcClure,
}

/// All switches of the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveSettings {
    /// Distance computation.
    pub distance: DistanceBackend,
    /// Robust kernel of the 3D fitting terms.
    pub fit_kernel: FitKernel,
    /// Geman–McClure scale of the reference kernel (m²; the reference's 0.2).
    pub robust_rho: f64,
    /// Contact side choice.
    pub contact_side: ContactSide,
    /// 2D projection.
    pub projection: Projection,
    /// The 2D terms' unit of distance.
    #[serde(default = "pixel_unit_before_setting")]
    pub pixel_unit: PixelUnit,
    /// Mask pixels within this many pixels of the projected object, and projected points within
    /// it of the mask, cost nothing in the 2D terms (0: the reference): a mask's boundary is only
    /// about a pixel accurate, and its grown or shrunk rim would otherwise pull the projection.
    #[serde(default)]
    pub mask_tolerance_px: f64,
    /// Whether the object-level 2D term also measures the projected model against the mask
    /// (false: the reference's mask-to-model side only). That side is what stops a projection
    /// from growing past the mask; model points the video hides (behind a person or another
    /// object, beyond the image) are left out.
    #[serde(default)]
    pub two_sided_masks: bool,
    /// Whether the object-level 3D term measures an observed point against the model's surface
    /// that faces the camera (false: the nearest model point, the reference; the part-level
    /// term always takes the nearest). A point map only sees
    /// surfaces facing the camera; where the nearest one to an observed point faces away (a
    /// dumbbell plate's inner side, a box's far wall, the back of a thin bar the depth noise put
    /// the point behind), the point is measured along its line of sight to where that line
    /// leaves the model towards the camera. Without it, a model slid by its own thickness fits
    /// the front face's points with its back face at no cost (docs/objective.md).
    #[serde(default)]
    pub line_of_sight: bool,
    /// Whether each object's observed 3D points of a frame are taken at a scale about the
    /// camera centre that the solver fits with the poses, under the `observation_scale` prior
    /// (false: as observed, the reference and a result written before it). A monocular point
    /// map is metric only up to a per-frame scale; at 9 m a 0.5 % drift moves an object 4.5 cm
    /// along the line of sight, which contacts with the people and the masks' size can correct
    /// and a fixed scale cannot (docs/objective.md, "Observation scale").
    #[serde(default)]
    pub observation_scale: bool,
    /// Whether the observed 3D points of the objects a continuous contact ties to a person are
    /// also taken at a per-frame offset `o` (camera frame, metres) that the solver fits under the
    /// `observation_offset` prior (false: as observed, the reference and a result written before
    /// it). The alignment of a point
    /// map to the people leaves a per-frame shift of a few millimetres; where a contact pins the
    /// object, the points and the contact otherwise disagree about where it is, and the pose takes
    /// the difference in whatever direction the points constrain least (a turn about an
    /// umbrella's shaft).
    #[serde(default)]
    pub observation_offset: bool,
    /// Weight ramp.
    pub ramp: WeightRamp,
    /// Rotation smoothness of non-rotating objects.
    pub rotation_velocity: RotationVelocity,
    /// Signed distance outside each object's grid box.
    pub sdf_outside: Outside,
    /// Ignore the PAG's motion flags (treat every object as translating and rotating): the
    /// paper's "w/o OMS" ablation.
    pub ignore_motion_flags: bool,
    /// At most this many mask pixels per frame (and part) enter the 2D terms, taken evenly;
    /// 0 uses all (the reference).
    pub max_2d_pixels: usize,
    /// At most this many observed points per frame (and part) enter the 3D terms, taken evenly
    /// along the frame's order; 0 uses all (the reference, and a result written before it).
    #[serde(default)]
    pub max_3d_points: usize,
    /// At most this many of the object's (or part's) projected model points per frame enter
    /// the 2D terms, taken evenly; 0 uses every one the index holds (the default, the
    /// reference, and a result written before it).
    #[serde(default)]
    pub max_2d_model_points: usize,
    /// Hand and foot contacts: the frame's distance is the mean over this fraction of the part's
    /// vertices closest to the object part (1: all of them, the reference). Below 1 a flat palm
    /// on a surface is not pulled into it by the knuckles and the back of the hand.
    pub contact_fraction: f64,
    /// Hand and foot contacts with a part whose girth (middle principal extent) is below this
    /// times the hand's width are grips:
    /// every vertex counts, whatever `contact_fraction` says (0: `contact_fraction` for every
    /// edge). See `docs/objective.md`.
    pub grip_ratio: f64,
    /// Surface, closest-vertex and object–object contacts closer than this (metres) cost
    /// nothing: tracked people and planned contacts are only this accurate, a rigid object cannot
    /// touch every vertex a tracked hand puts near it, and a part's sampled points and distance
    /// grid have a floor of about a centimetre (0: the reference).
    #[serde(default)]
    pub contact_tolerance: f64,
    /// A body–object contact edge's body-part vertices may be this deep (metres) inside the
    /// edge's object before they push it out: a tracked body knows no scene and sits into a
    /// seat or presses into what it leans on, and pushing the object out from under the hips
    /// moves it off its observations (0: the reference, every vertex pushes; a hand gripping a
    /// part never pushes it, whatever this is).
    #[serde(default)]
    pub contact_penetration: f64,
    /// Which edges `is_rel_static` holds still.
    pub static_contact: StaticContact,
    /// What translation smoothness is measured against.
    pub smooth_frame: SmoothFrame,
}

impl Default for ObjectiveSettings {
    fn default() -> Self {
        ObjectiveSettings {
            distance: DistanceBackend::Grid,
            fit_kernel: FitKernel::PointwiseGemanMcClure { rho: 0.05 },
            robust_rho: 0.2,
            contact_side: ContactSide::Named,
            projection: Projection::Direct,
            pixel_unit: PixelUnit::ObservedDepth,
            mask_tolerance_px: 1.0,
            two_sided_masks: true,
            line_of_sight: true,
            observation_scale: true,
            observation_offset: true,
            ramp: WeightRamp::EndInclusive,
            rotation_velocity: RotationVelocity::Geodesic,
            sdf_outside: Outside::Extend,
            ignore_motion_flags: false,
            max_2d_pixels: 500,
            max_3d_points: 0,
            max_2d_model_points: 0,
            contact_fraction: 0.02,
            grip_ratio: 0.6,
            contact_tolerance: 0.015,
            contact_penetration: 0.03,
            static_contact: StaticContact::ContinuousEdges,
            smooth_frame: SmoothFrame::Holder,
        }
    }
}

/// A setting out of its range: which one, and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{setting} is {value}; expected {expected}")]
pub struct SettingsError {
    /// The setting's name (as in result.json).
    pub setting: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub expected: &'static str,
}

/// `Err` naming `setting` unless `ok`.
pub(crate) fn check(
    ok: bool,
    setting: &'static str,
    value: f64,
    expected: &'static str,
) -> Result<(), SettingsError> {
    if ok {
        Ok(())
    } else {
        Err(SettingsError {
            setting,
            value,
            expected,
        })
    }
}

impl ObjectiveSettings {
    /// Checks every numeric switch (settings from flags or files reach the objective only
    /// through this).
    pub fn validate(&self) -> Result<(), SettingsError> {
        let f = self.contact_fraction;
        check(
            f > 0.0 && f <= 1.0,
            "contact_fraction",
            f,
            "a fraction in (0, 1]",
        )?;
        let g = self.grip_ratio;
        check(g.is_finite() && g >= 0.0, "grip_ratio", g, "a number ≥ 0")?;
        let c = self.contact_tolerance;
        check(
            c.is_finite() && (0.0..=0.5).contains(&c),
            "contact_tolerance",
            c,
            "a length in [0, 0.5] m",
        )?;
        let p = self.contact_penetration;
        check(
            p.is_finite() && (0.0..=0.5).contains(&p),
            "contact_penetration",
            p,
            "a depth in [0, 0.5] m",
        )?;
        let m = self.mask_tolerance_px;
        check(
            m.is_finite() && (0.0..=50.0).contains(&m),
            "mask_tolerance_px",
            m,
            "a distance in [0, 50] pixels",
        )?;

        let r = self.robust_rho;
        check(
            r.is_finite() && r > 0.0,
            "robust_rho",
            r,
            "a positive number",
        )?;
        if let FitKernel::PointwiseGemanMcClure { rho } = self.fit_kernel {
            check(
                rho.is_finite() && rho > 0.0,
                "fit_kernel.rho",
                rho,
                "a positive length",
            )?;
        }
        Ok(())
    }

    /// The reference code's behaviour in every switch.
    pub fn reference() -> ObjectiveSettings {
        ObjectiveSettings {
            distance: DistanceBackend::Exact,
            fit_kernel: FitKernel::ReferenceMeanGemanMcClure,
            robust_rho: 0.2,
            contact_side: ContactSide::Closer,
            projection: Projection::ReferenceAlignment,
            pixel_unit: PixelUnit::Pixel,
            mask_tolerance_px: 0.0,
            two_sided_masks: false,
            line_of_sight: false,
            observation_scale: false,
            observation_offset: false,
            ramp: WeightRamp::Reference,
            rotation_velocity: RotationVelocity::RotationVector,
            sdf_outside: Outside::Clamp,
            ignore_motion_flags: false,
            max_2d_pixels: 0,
            max_3d_points: 0,
            max_2d_model_points: 0,
            contact_fraction: 1.0,
            grip_ratio: 0.0,
            contact_tolerance: 0.0,
            contact_penetration: 0.0,
            static_contact: StaticContact::AsFlagged,
            smooth_frame: SmoothFrame::World,
        }
    }
}
