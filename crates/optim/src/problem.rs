//! The optimisation problem: everything the objective reads, already in memory and in the world
//! frame (OpenCV axes, metres). Built by the `bundle` crate from files, or directly by tests.
//!
//! Static acceleration structures (k-d trees and distance grids over each object's canonical
//! points, chunk spheres over each person's vertices) are built once here; the objective then
//! moves queries into each object's canonical frame and never moves geometry.

pub use geom::Similarity;
use geom::query::KdTree;
use geom::{DistanceGrid, PinholeCamera};
use glam::DVec3;
use pag::BodyPart;

/// Per-frame observations of one object, in the world frame (point-map alignment applied): the
/// bundle's own type, so that loading hands the solver its observations without a copy into a
/// look-alike struct.
pub use bundle::ObjectObservation as ObjectFrame;

/// A rigid object: canonical points with part labels, its SDF, motion flags and observations.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    /// The PAG name.
    pub name: String,
    /// Part names (indices of `point_part` and of the observations' part labels).
    pub parts: Vec<String>,
    /// Canonical surface points (the reference's `<obj>_pcd.ply`), metres.
    pub points: Vec<DVec3>,
    /// Part index of each point, `-1` unlabeled.
    pub point_part: Vec<i32>,
    /// Signed distance in the canonical frame, negative inside.
    pub sdf: DistanceGrid,
    /// Whether the object moves as a whole (PAG motion flag).
    pub is_translational: bool,
    /// Whether the object turns as a whole (PAG motion flag).
    pub is_rotational: bool,
    /// Observations, one entry per frame.
    pub frames: Vec<ObjectFrame>,
    pub(crate) index: ObjectIndex,
}

/// Static queries over an object's canonical points.
#[derive(Debug, Clone)]
pub(crate) struct ObjectIndex {
    pub(crate) all: KdTree<3>,
    pub(crate) part_points: Vec<Vec<DVec3>>,
    pub(crate) part_trees: Vec<KdTree<3>>,
    /// Squared-distance grids (whole object, then each part) for the fast backend.
    pub(crate) all_grid: Option<DistanceGrid>,
    pub(crate) part_grids: Vec<Option<DistanceGrid>>,
    /// Bounding-box diagonal of each part's canonical points.
    pub(crate) part_diagonal: Vec<f64>,
    /// Girth of each part at a hand's scale ([`local_girth`]): a handle's or a bent bar's
    /// diameter; a tray's or a board's hand-sized width, not its thickness, since a hand cannot
    /// close around a slab. Metres.
    pub(crate) part_girth: Vec<f64>,
    /// The axis of each part as if it were a bar ([`BarAxis::of`]): what a closed hand's centre
    /// is measured to when it grips the part.
    pub(crate) part_axis: Vec<BarAxis>,
    /// Bounding-box centre of all canonical points (the reference's S).
    pub(crate) centre: DVec3,
    /// Evenly spread subsets of the points (and of each part's) projected by the 2D terms when
    /// a budget is set; the full sets otherwise.
    pub(crate) projected_points: Vec<DVec3>,
    pub(crate) projected_part_points: Vec<Vec<DVec3>>,
    /// Per frame, the observed points' (and each part's) order along a space-filling curve.
    pub(crate) observed_order: Vec<ObservedOrder>,
    /// Per frame, the depth (m) at which the 2D terms turn pixels into metres
    /// ([`observed_depths`]).
    pub(crate) observed_depth: Vec<f64>,
}

/// One frame's observed points in a spatially coherent order: indices into the frame's
/// `points` and `part_points`.
#[derive(Debug, Clone, Default)]
pub(crate) struct ObservedOrder {
    pub(crate) points: Vec<u32>,
    pub(crate) part_points: Vec<Vec<u32>>,
}

/// One person: fixed per-frame vertices and a body-part label per vertex.
#[derive(Debug, Clone)]
pub struct HumanTrack {
    /// The PAG name ("person 1").
    pub name: String,
    /// Vertices per frame: frame `t` is `vertices[t * vertex_count .. (t + 1) * vertex_count]`.
    pub vertices: Vec<DVec3>,
    /// Number of vertices per frame.
    pub vertex_count: usize,
    /// Body-part code of every vertex (`pag::BodyPart::code`, 12 torso, 255 unlabeled).
    pub part_labels: Vec<u8>,
    pub(crate) chunks: HumanChunks,
}

/// Vertices grouped into small spatial chunks with per-frame bounding spheres, so that
/// penetration tests can skip chunks far from an object with one SDF sample; and the chunks
/// into groups of [`CHUNKS_PER_GROUP`] neighbours with spheres of their own, so that most of a
/// body far from an object is skipped a group at a time.
#[derive(Debug, Clone, Default)]
pub(crate) struct HumanChunks {
    pub(crate) members: Vec<Vec<u32>>,
    /// Per frame, per chunk: centre and radius.
    pub(crate) spheres: Vec<Vec<(DVec3, f64)>>,
    /// Per frame, per group of chunks `[g·CHUNKS_PER_GROUP, (g + 1)·CHUNKS_PER_GROUP)`: the
    /// centre and radius of a sphere holding all their vertices.
    pub(crate) group_spheres: Vec<Vec<(DVec3, f64)>>,
}

/// Chunks per group: consecutive chunks are a subtree of the median split, so a group is a
/// compact piece of the body (about 160 vertices of a 10,475-vertex SMPL-X mesh).
pub(crate) const CHUNKS_PER_GROUP: usize = 16;

impl HumanTrack {
    /// Vertices of frame `t`.
    pub fn frame(&self, t: usize) -> &[DVec3] {
        &self.vertices[t * self.vertex_count..(t + 1) * self.vertex_count]
    }

    /// Indices of the vertices labelled with `part`.
    pub fn part_vertices(&self, part: BodyPart) -> Vec<u32> {
        let code = part.code();
        (0..self.vertex_count as u32)
            .filter(|&v| self.part_labels[v as usize] == code)
            .collect()
    }
}

/// What an edge's object part touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactOther {
    /// A body part of a person (index into [`Problem::humans`]).
    Body {
        /// The person.
        human: usize,
        /// The body part the PAG names.
        part: BodyPart,
    },
    /// A part of another object.
    ObjectPart {
        /// The object.
        object: usize,
        /// Its part.
        part: usize,
    },
}

/// A PAG contact edge resolved to indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContactEdge {
    /// The object whose part is the first end.
    pub object: usize,
    /// That part.
    pub part: usize,
    /// The other end.
    pub other: ContactOther,
    /// Contact throughout the interaction.
    pub is_continuous: bool,
    /// The two ends keep still relative to each other.
    pub is_rel_static: bool,
}

/// Everything the objective needs.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Number of frames T.
    pub frame_count: usize,
    /// Camera intrinsics per frame.
    pub cameras: Vec<PinholeCamera>,
    /// Point-map alignment per frame (already applied to the observations; kept for the
    /// reference's projection quirk).
    pub alignment: Vec<Similarity>,
    /// The objects, in bundle order.
    pub objects: Vec<ObjectModel>,
    /// The people, in bundle order.
    pub humans: Vec<HumanTrack>,
    /// Contact edges.
    pub edges: Vec<ContactEdge>,
    /// Video width and height in pixels, where known: projected points beyond it cannot be in
    /// a mask.
    pub image_size: Option<[u32; 2]>,
    /// What the two-sided 2D term builds from the masks and people on first use; a new
    /// problem starts with `SilhouetteCache::default()`, and so does a clone. Changing the
    /// observations of a problem already evaluated needs a fresh one.
    pub silhouettes: crate::silhouette::SilhouetteCache,
}

/// Why a problem cannot be built, by what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// An object's model or observations are inconsistent.
    #[error("object \"{name}\": {message}")]
    Object {
        /// The object.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A person's vertices or labels are inconsistent.
    #[error("person \"{name}\": {message}")]
    Person {
        /// The person.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A contact edge names something that is not there.
    #[error("edge {index}: {message}")]
    Edge {
        /// The edge, in problem order.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Per-frame arrays disagree on the number of frames.
    #[error("{0}")]
    FrameCount(String),
}

/// Settings for the static structures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct IndexSettings {
    /// Least resolution (nodes along the longest axis) of the squared-distance grids of the
    /// fast backend; 0 builds none (exact k-d tree queries only).
    pub distance_grid_nodes: usize,
    /// Largest cell of those grids, metres, where `distance_grid_nodes` gives coarser ones (a
    /// large object): trilinear interpolation across a part thinner than a cell moves the
    /// field's minimum towards the part's middle, which biases the fit of thin tubes, rims and
    /// grips by up to their radius (docs/objective.md, "Distance backends"). 0, the default: no
    /// limit (see there why).
    pub distance_grid_max_cell: f64,
    /// At most this many nodes per grid, whatever the cell limit asks (memory: 4 bytes a node).
    pub distance_grid_max_total: usize,
    /// Margin around the canonical points covered by those grids, metres.
    pub distance_grid_margin: f64,
    /// At most this many canonical points (spread evenly) are projected by the 2D terms; 0
    /// projects all of them (the reference).
    pub max_projected_points: usize,
}

impl Default for IndexSettings {
    fn default() -> Self {
        IndexSettings {
            distance_grid_nodes: 96,
            distance_grid_max_cell: 0.0,
            distance_grid_max_total: 1 << 22,
            distance_grid_margin: 0.15,
            max_projected_points: 1500,
        }
    }
}

impl IndexSettings {
    /// No approximations: exact queries, every point projected (what the reference does).
    pub fn exact() -> IndexSettings {
        IndexSettings {
            distance_grid_nodes: 0,
            max_projected_points: 0,
            ..IndexSettings::default()
        }
    }
}

/// Radius of the neighbourhoods [`local_girth`] measures, metres: about half a hand's width
/// (13.8 cm for the shipped body), so that a slab measures well above the grip threshold
/// (0.6 × the width) and a bar well below it.
pub const GIRTH_RADIUS: f64 = 0.07;

/// How wide a part is where a hand would hold it: the median, over up to 256 of its points, of
/// the middle principal extent of the part's points within [`GIRTH_RADIUS`] of each. A bar,
/// straight or bent, is as wide as its diameter everywhere; a slab (a tray, a board, a box side)
/// as wide as the neighbourhood. A part too sparse to measure counts as its whole middle extent.
pub fn local_girth(points: &[DVec3]) -> f64 {
    local_extents(points).0
}

/// How thick a part is where a hand would hold it: as [`local_girth`], with the least principal
/// extent. A bar, straight or bent (a J-shaped umbrella grip), is as thick as its diameter where
/// the girth of a bend counts both its arms.
pub fn local_thickness(points: &[DVec3]) -> f64 {
    local_extents(points).1
}

/// The points within `radius` of `c` (a brute-force scan: parts are measured once, at load).
fn points_within(points: &[DVec3], c: DVec3, radius: f64) -> Vec<DVec3> {
    let r2 = radius * radius;
    points
        .iter()
        .filter(|p| (**p - c).length_squared() <= r2)
        .copied()
        .collect()
}

/// The medians of [`local_girth`] and [`local_thickness`].
fn local_extents(points: &[DVec3]) -> (f64, f64) {
    let sorted = |pts: &[DVec3]| {
        geom::principal::PrincipalAxes::of(pts).map(|a| {
            let mut e = a.extents;
            e.sort_by(f64::total_cmp);
            e
        })
    };
    let n = points.len();
    let step = n.div_ceil(256).max(1);
    let (mut middle, mut least): (Vec<f64>, Vec<f64>) = (0..n)
        .step_by(step)
        .filter_map(|i| {
            let near = points_within(points, points[i], GIRTH_RADIUS);
            (near.len() >= 8).then(|| sorted(&near)).flatten()
        })
        .map(|e| (e[1], e[0]))
        .unzip();
    if middle.is_empty() {
        return sorted(points).map_or((0.0, 0.0), |e| (e[1], e[0]));
    }
    let median = |v: &mut Vec<f64>| {
        let k = v.len() / 2;
        *v.select_nth_unstable_by(k, f64::total_cmp).1
    };
    (median(&mut middle), median(&mut least))
}

/// A part's axis, as if it were a bar: where the centre of a hand closed around it is. A grip is
/// kept while the hand's centre is within [`BarAxis::radius`] of the axis, inside the bar.
#[derive(Debug, Clone)]
pub(crate) struct BarAxis {
    /// Points on the axis, one across from each of up to 256 of the part's points.
    pub(crate) tree: KdTree<3>,
    /// The same points, kept for the tests.
    #[cfg(test)]
    pub(crate) points: Vec<DVec3>,
    /// The median distance from those part points to their axis points: the bar's radius, or
    /// between its half-thickness and its half-diagonal for a flat or square section. Metres.
    pub(crate) radius: f64,
}

impl BarAxis {
    /// The axis of a part `thickness` thick ([`local_thickness`]). Around each of up to 256 of
    /// its points, the points within 1.5 × `thickness` (a short stretch of bar, longer than it
    /// is thick) give a line, their centroid along their principal axis, and the point is
    /// projected onto it; twice more, the stretch within `thickness` of that projection, now
    /// centred on the bar, gives the line and the point. A bend counts as straight over the
    /// stretch, so the axis runs a little inside a tight bend (0.30 of the radius on the
    /// median, 0.32 at most, for a J bent round 3.5 radii). A part too sparse for this is its
    /// own axis, radius 0: a grip of it is measured to its points.
    pub(crate) fn of(points: &[DVec3], thickness: f64) -> BarAxis {
        let thickness = thickness.max(0.005);
        let line_at = |c: DVec3, reach: f64| -> Option<DVec3> {
            let near = points_within(points, c, reach);
            if near.len() < 6 {
                return None;
            }
            let axes = geom::principal::PrincipalAxes::of(&near)?;
            let along = axes.axes[2];
            Some(axes.centre + along * (c - axes.centre).dot(along))
        };
        let mut axis = Vec::new();
        let mut radii = Vec::new();
        for p in geom::sample::even_point_subset(points, 256) {
            if let Some(c) = line_at(p, 1.5 * thickness)
                .and_then(|c| line_at(c, thickness))
                .and_then(|c| line_at(c, thickness))
            {
                axis.push(c);
                radii.push((p - c).length());
            }
        }
        let radius = if axis.is_empty() {
            axis = points.to_vec();
            0.0
        } else {
            let k = radii.len() / 2;
            *radii.select_nth_unstable_by(k, f64::total_cmp).1
        };
        BarAxis {
            tree: KdTree::new(&axis.iter().map(|p| p.to_array()).collect::<Vec<_>>()),
            #[cfg(test)]
            points: axis,
            radius,
        }
    }

    /// The squared distance of `q` (canonical coordinates) to the axis, and its gradient.
    pub(crate) fn squared_distance(&self, q: DVec3) -> Option<(f64, DVec3)> {
        let hit = self.tree.closest(q)?;
        Some((hit.distance_squared, (q - hit.position()) * 2.0))
    }
}

impl ObjectModel {
    /// Builds an object; checks lengths and labels, and builds its static queries.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: String,
        parts: Vec<String>,
        points: Vec<DVec3>,
        point_part: Vec<i32>,
        sdf: DistanceGrid,
        is_translational: bool,
        is_rotational: bool,
        frames: Vec<ObjectFrame>,
        settings: IndexSettings,
    ) -> Result<ObjectModel, ProblemError> {
        let err = |m: String| ProblemError::Object {
            name: name.clone(),
            message: m,
        };
        if points.is_empty() {
            return Err(err("has no canonical points".into()));
        }
        if point_part.len() != points.len() {
            return Err(err(format!(
                "{} part labels for {} points",
                point_part.len(),
                points.len()
            )));
        }
        if let Some(bad) = point_part
            .iter()
            .find(|&&l| l < -1 || l >= parts.len() as i32)
        {
            return Err(err(format!(
                "point part label {bad} is not -1 or a part index below {}",
                parts.len()
            )));
        }
        for (t, f) in frames.iter().enumerate() {
            if f.part_points.len() != parts.len() || f.part_pixels.len() != parts.len() {
                return Err(err(format!(
                    "frame {t}: observations for {} parts, expected {}",
                    f.part_points.len(),
                    parts.len()
                )));
            }
            let finite3 = f
                .points
                .iter()
                .chain(f.part_points.iter().flatten())
                .all(|p| p.is_finite());
            let finite2 = f
                .pixels
                .iter()
                .chain(f.part_pixels.iter().flatten())
                .all(|p| p.is_finite());
            if !finite3 || !finite2 {
                return Err(err(format!(
                    "frame {t}: observations hold NaN or infinite values"
                )));
            }
        }
        let mut index = ObjectIndex::build(&points, &point_part, parts.len(), settings);
        index.observed_order = frames
            .iter()
            .map(|f| ObservedOrder {
                points: geom::query::spatial_order(&f.points),
                part_points: f
                    .part_points
                    .iter()
                    .map(|p| geom::query::spatial_order(p))
                    .collect(),
            })
            .collect();
        index.observed_depth = observed_depths(&frames);
        Ok(ObjectModel {
            name,
            parts,
            points,
            point_part,
            sdf,
            is_translational,
            is_rotational,
            frames,
            index,
        })
    }

    /// Canonical points of part `p`.
    pub fn part_points(&self, p: usize) -> &[DVec3] {
        &self.index.part_points[p]
    }

    /// Bounding-box centre of the canonical points.
    pub fn centre(&self) -> DVec3 {
        self.index.centre
    }
}

/// Per frame, the median depth (camera z, metres) of the frame's observed 3D points; a frame
/// without any takes the temporally nearest frame's (the earlier one on a tie), and an object
/// never observed in 3D takes 1 m. The 2D terms measure pixel distances at this depth.
pub(crate) fn observed_depths(frames: &[ObjectFrame]) -> Vec<f64> {
    let own: Vec<Option<f64>> = frames
        .iter()
        .map(|f| {
            let mut z: Vec<f64> = f.points.iter().map(|p| p.z).filter(|z| *z > 0.0).collect();
            if z.is_empty() {
                return None;
            }
            let k = z.len() / 2;
            Some(*z.select_nth_unstable_by(k, f64::total_cmp).1)
        })
        .collect();
    (0..frames.len())
        .map(|t| {
            (0..frames.len())
                .flat_map(|d| [t.checked_sub(d), Some(t + d)])
                .flatten()
                .find_map(|u| own.get(u).copied().flatten())
                .unwrap_or(1.0)
        })
        .collect()
}

impl ObjectIndex {
    fn build(
        points: &[DVec3],
        labels: &[i32],
        parts: usize,
        settings: IndexSettings,
    ) -> ObjectIndex {
        let arr: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
        let part_points: Vec<Vec<DVec3>> = (0..parts as i32)
            .map(|p| {
                points
                    .iter()
                    .zip(labels)
                    .filter(|(_, l)| **l == p)
                    .map(|(x, _)| *x)
                    .collect()
            })
            .collect();
        let part_trees = part_points
            .iter()
            .map(|pp| KdTree::new(&pp.iter().map(|p| p.to_array()).collect::<Vec<_>>()))
            .collect();
        let bounds = |pp: &[DVec3]| {
            pp.iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), &p| (lo.min(p), hi.max(p)),
            )
        };
        let part_diagonal = part_points
            .iter()
            .map(|pp| {
                if pp.is_empty() {
                    0.0
                } else {
                    let (lo, hi) = bounds(pp);
                    (hi - lo).length()
                }
            })
            .collect();
        let (part_girth, part_thickness): (Vec<f64>, Vec<f64>) =
            part_points.iter().map(|pp| local_extents(pp)).unzip();
        let part_axis = part_points
            .iter()
            .zip(&part_thickness)
            .map(|(pp, &t)| BarAxis::of(pp, t))
            .collect();
        let (lo, hi) = bounds(points);
        // Every grid (the object's and each part's) covers the object's box and the margin.
        let margin = DVec3::splat(settings.distance_grid_margin);
        let cell = grid_cell(&settings, hi - lo + 2.0 * margin);
        let grid_of = |pp: &[DVec3]| -> Option<DistanceGrid> {
            if settings.distance_grid_nodes < 2 || pp.is_empty() {
                return None;
            }
            squared_distance_grid(pp, lo - margin, hi + margin, cell)
        };
        ObjectIndex {
            projected_points: geom::sample::even_point_subset(
                points,
                settings.max_projected_points,
            ),
            projected_part_points: part_points
                .iter()
                .map(|pp| {
                    geom::sample::even_point_subset(
                        pp,
                        settings.max_projected_points * pp.len() / points.len().max(1),
                    )
                })
                .collect(),
            observed_order: Vec::new(),
            observed_depth: Vec::new(),
            all: KdTree::new(&arr),
            all_grid: grid_of(points),
            part_grids: part_points.iter().map(|pp| grid_of(pp)).collect(),
            part_points,
            part_trees,
            part_diagonal,
            part_girth,
            part_axis,
            centre: (lo + hi) * 0.5,
        }
    }
}

/// The cell of a squared-distance grid over a box of `extent`: `distance_grid_nodes` along its
/// longest axis, finer where that leaves cells over `distance_grid_max_cell`, but never more
/// than `distance_grid_max_total` nodes.
fn grid_cell(settings: &IndexSettings, extent: DVec3) -> f64 {
    let nodes = settings.distance_grid_nodes.max(2);
    let mut h = extent.max_element() / (nodes - 1) as f64;
    if settings.distance_grid_max_cell > 0.0 {
        h = h.min(settings.distance_grid_max_cell);
    }
    let total = |h: f64| {
        [0, 1, 2]
            .map(|a| (extent[a] / h).ceil() + 1.0)
            .iter()
            .product::<f64>()
    };
    let cap = (settings.distance_grid_max_total.max(8)) as f64;
    if total(h) > cap {
        // Grow the cell until the node count fits (the count falls as the cube of h).
        h *= (total(h) / cap).cbrt();
        while total(h) > cap {
            h *= 1.01;
        }
    }
    h
}

/// A squared-distance grid to a point set with cubic cells of side `h`.
fn squared_distance_grid(points: &[DVec3], min: DVec3, max: DVec3, h: f64) -> Option<DistanceGrid> {
    let extent = max - min;
    let dims = [0, 1, 2].map(|a| ((extent[a] / h).ceil() as usize + 1).max(2));
    let max = min
        + DVec3::new(
            (dims[0] - 1) as f64,
            (dims[1] - 1) as f64,
            (dims[2] - 1) as f64,
        ) * h;
    // Outside the box the value keeps growing (the grid's default extension).
    DistanceGrid::squared_from_points(points, min, max, dims)
        .ok()
        .map(|(g, _)| g)
}

impl HumanTrack {
    /// Builds a person from per-frame vertices (T × V, frame-major) and labels.
    pub fn new(
        name: String,
        vertices: Vec<DVec3>,
        vertex_count: usize,
        part_labels: Vec<u8>,
    ) -> Result<HumanTrack, ProblemError> {
        let err = |m: String| ProblemError::Person {
            name: name.clone(),
            message: m,
        };
        if vertex_count == 0 || vertices.is_empty() {
            return Err(err("has no vertices".into()));
        }
        if !vertices.len().is_multiple_of(vertex_count) {
            return Err(err(format!(
                "{} vertices is not a whole number of frames of {vertex_count}",
                vertices.len()
            )));
        }
        if part_labels.len() != vertex_count {
            return Err(err(format!(
                "{} part labels for {vertex_count} vertices",
                part_labels.len()
            )));
        }
        if let Some(i) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(err(format!(
                "vertex {} of frame {} is not finite",
                i % vertex_count,
                i / vertex_count
            )));
        }
        let mut h = HumanTrack {
            name,
            vertices,
            vertex_count,
            part_labels,
            chunks: HumanChunks::default(),
        };
        h.chunks = build_chunks(&h, 16);
        Ok(h)
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.vertices.len() / self.vertex_count
    }
}

fn build_chunks(h: &HumanTrack, size: usize) -> HumanChunks {
    // Split frame 0's vertices recursively along their longest axis (robust to any vertex order).
    fn split(ids: &mut [u32], pos: &[DVec3], size: usize, out: &mut Vec<Vec<u32>>) {
        if ids.len() <= size {
            out.push(ids.to_vec());
            return;
        }
        let (lo, hi) = ids.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &i| (lo.min(pos[i as usize]), hi.max(pos[i as usize])),
        );
        let e = hi - lo;
        let axis = if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        };
        let mid = ids.len() / 2;
        ids.select_nth_unstable_by(mid, |&a, &b| {
            pos[a as usize][axis].total_cmp(&pos[b as usize][axis])
        });
        let (l, r) = ids.split_at_mut(mid);
        split(l, pos, size, out);
        split(r, pos, size, out);
    }
    let mut ids: Vec<u32> = (0..h.vertex_count as u32).collect();
    let mut members = Vec::new();
    split(&mut ids, h.frame(0), size, &mut members);
    let sphere = |v: &[DVec3], ids: &mut dyn Iterator<Item = u32>| {
        let ids: Vec<u32> = ids.collect();
        let c = ids.iter().fold(DVec3::ZERO, |s, &i| s + v[i as usize]) / ids.len().max(1) as f64;
        let r = ids
            .iter()
            .map(|&i| (v[i as usize] - c).length())
            .fold(0.0, f64::max);
        (c, r)
    };
    let spheres = (0..h.frame_count())
        .map(|t| {
            let v = h.frame(t);
            members
                .iter()
                .map(|m| sphere(v, &mut m.iter().copied()))
                .collect()
        })
        .collect();
    let group_spheres = (0..h.frame_count())
        .map(|t| {
            let v = h.frame(t);
            members
                .chunks(CHUNKS_PER_GROUP)
                .map(|g| sphere(v, &mut g.iter().flatten().copied()))
                .collect()
        })
        .collect();
    HumanChunks {
        members,
        spheres,
        group_spheres,
    }
}

impl Problem {
    /// Whether a continuous contact edge ties object `o` to a person's body part: then every
    /// frame's observed points can be reconciled with a metric body, and the solver fits their
    /// scale ([`crate::ObjectiveSettings::observation_scale`]). Elsewhere nothing but the point
    /// map measures the object's depth, and its points keep their observed scale.
    pub fn has_continuous_body_contact(&self, o: usize) -> bool {
        self.edges.iter().any(|e| {
            e.object == o && e.is_continuous && matches!(e.other, ContactOther::Body { .. })
        })
    }

    /// Whether the solver fits object `o`'s per-frame observation scales: a continuous contact
    /// with a metric body pins them ([`Problem::has_continuous_body_contact`]), or one
    /// translation for the whole clip (`translation_tied`: the PAG says the object does not move)
    /// pins every frame's scale against the others, since a still object cannot explain a frame's
    /// depth shift; the prior then holds their mean at the observed scale.
    pub fn fits_observation_scale(&self, o: usize, translation_tied: bool) -> bool {
        let observed_frames = self.objects.get(o).map_or(0, |obj| {
            obj.frames.iter().filter(|f| !f.points.is_empty()).count()
        });
        self.has_continuous_body_contact(o) || (translation_tied && observed_frames > 1)
    }

    /// Checks that every per-frame array has `frame_count` entries and edges are in range.
    pub fn validate(&self) -> Result<(), ProblemError> {
        let t = self.frame_count;
        if t == 0 {
            return Err(ProblemError::FrameCount(
                "the problem has zero frames".into(),
            ));
        }
        if self.cameras.len() != t || self.alignment.len() != t {
            return Err(ProblemError::FrameCount(format!(
                "{} cameras and {} alignments for {t} frames",
                self.cameras.len(),
                self.alignment.len()
            )));
        }
        for o in &self.objects {
            if o.frames.len() != t {
                return Err(ProblemError::FrameCount(format!(
                    "object \"{}\" has observations for {} frames, expected {t}",
                    o.name,
                    o.frames.len()
                )));
            }
        }
        for h in &self.humans {
            if h.frame_count() != t {
                return Err(ProblemError::FrameCount(format!(
                    "person \"{}\" has vertices for {} frames, expected {t}",
                    h.name,
                    h.frame_count()
                )));
            }
        }
        for (i, e) in self.edges.iter().enumerate() {
            let obj = self
                .objects
                .get(e.object)
                .ok_or_else(|| ProblemError::Edge {
                    index: i,
                    message: format!("no object {}", e.object),
                })?;
            if e.part >= obj.parts.len() || obj.part_points(e.part).is_empty() {
                return Err(ProblemError::Edge {
                    index: i,
                    message: format!(
                        "object \"{}\" has no points labelled with part \"{}\"",
                        obj.name,
                        obj.parts.get(e.part).map_or("?", |s| s.as_str())
                    ),
                });
            }
            match e.other {
                ContactOther::Body { human, part } => {
                    let h = self.humans.get(human).ok_or_else(|| ProblemError::Edge {
                        index: i,
                        message: format!("no person {human}"),
                    })?;
                    if h.part_vertices(part).is_empty()
                        && h.part_vertices(part.mirrored()).is_empty()
                    {
                        return Err(ProblemError::Edge {
                            index: i,
                            message: format!(
                                "person \"{}\" has no vertices labelled \"{part}\"",
                                h.name
                            ),
                        });
                    }
                }
                ContactOther::ObjectPart { object, part } => {
                    let o = self.objects.get(object).ok_or_else(|| ProblemError::Edge {
                        index: i,
                        message: format!("no object {object}"),
                    })?;
                    if part >= o.parts.len() || o.part_points(part).is_empty() {
                        return Err(ProblemError::Edge {
                            index: i,
                            message: format!("object \"{}\" has no points of part {part}", o.name),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bent_bar_is_as_wide_as_its_diameter_and_a_slab_as_a_hand() {
        // An L of two 20 cm arms, 2 cm thick, points every 5 mm on its surface's square section.
        let mut l = Vec::new();
        for i in 0..40 {
            let s = i as f64 * 0.005;
            for (a, b) in [
                (-0.01, -0.01),
                (-0.01, 0.01),
                (0.01, -0.01),
                (0.01, 0.01),
                (0.0, 0.0),
            ] {
                l.push(DVec3::new(s, a, b));
                l.push(DVec3::new(a, s, b));
            }
        }
        let whole = geom::principal::PrincipalAxes::of(&l).unwrap();
        let mut e = whole.extents;
        e.sort_by(f64::total_cmp);
        assert!(e[1] > 0.1, "the L's middle extent is {}", e[1]);
        let g = local_girth(&l);
        assert!(g < 0.03, "the L's girth is {g}");
        // A 40 × 40 × 2 cm tray: its girth is the neighbourhood's width, about 2 × GIRTH_RADIUS.
        let mut tray = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                for y in [-0.01, 0.01] {
                    tray.push(DVec3::new(i as f64 * 0.01, y, j as f64 * 0.01));
                }
            }
        }
        let g = local_girth(&tray);
        assert!(
            g > 1.5 * GIRTH_RADIUS && g <= 2.0 * GIRTH_RADIUS + 1e-9,
            "the tray's girth is {g}"
        );
        // Thickness: the tray's 2 cm; the L's 2 cm square bars measure up to their diagonal
        // where a neighbourhood's axes run across the section's corners.
        let t = local_thickness(&tray);
        assert!((t - 0.02).abs() < 1e-3, "the tray's thickness is {t}");
        let t = local_thickness(&l);
        assert!(
            (0.02..0.02 * 2f64.sqrt()).contains(&t),
            "the L's thickness is {t}"
        );
    }

    #[test]
    fn a_j_grip_is_as_thick_as_its_bar_though_its_bend_is_wider() {
        // A 12 cm straight grip with a 9 cm hook at its foot, 2.4 cm square bars.
        let mut j = Vec::new();
        let h = 0.012;
        for i in 0..=48 {
            let s = i as f64 * 0.0025;
            for (a, b) in [(-h, -h), (-h, h), (h, -h), (h, h)] {
                j.push(DVec3::new(a, -s, b)); // the grip, down from 0
                if s <= 0.09 {
                    j.push(DVec3::new(s, -0.12 + a, b)); // the hook's foot
                }
            }
        }
        let (g, t) = (local_girth(&j), local_thickness(&j));
        assert!((0.024..0.024 * 2f64.sqrt()).contains(&t), "thickness {t}");
        assert!(t <= g + 1e-12, "thickness {t} above girth {g}");
    }

    /// Points on a tube of radius `r` around `centre(s)` (s in [0, 1]) with unit tangent.
    fn tube(r: f64, steps: usize, centre: impl Fn(f64) -> (DVec3, DVec3)) -> Vec<DVec3> {
        let mut out = Vec::new();
        for i in 0..=steps {
            let (c, t) = centre(i as f64 / steps as f64);
            let u = t.any_orthonormal_vector();
            let v = t.cross(u);
            for k in 0..24 {
                let a = k as f64 / 24.0 * std::f64::consts::TAU;
                out.push(c + (u * a.cos() + v * a.sin()) * r);
            }
        }
        out
    }

    #[test]
    fn grid_cells_follow_the_node_count_the_cell_limit_and_the_memory_cap() {
        let s = IndexSettings {
            distance_grid_max_cell: 0.01,
            ..IndexSettings::default()
        };
        // A 60 cm box: 96 nodes along it give 6.3 mm cells, under the 1 cm limit.
        let small = grid_cell(&s, DVec3::new(0.6, 0.3, 0.2));
        assert!((small - 0.6 / 95.0).abs() < 1e-12, "{small}");
        // A 2 m bicycle's box: the limit.
        assert_eq!(grid_cell(&s, DVec3::new(0.9, 1.2, 2.0)), 0.01);
        // A 12 m bus: the cap on nodes, not the limit.
        let big = DVec3::new(2.6, 3.2, 12.0);
        let h = grid_cell(&s, big);
        let nodes: f64 = [0, 1, 2]
            .map(|a| (big[a] / h).ceil() + 1.0)
            .iter()
            .product();
        assert!(
            h > 0.01 && nodes <= s.distance_grid_max_total as f64,
            "{h} {nodes}"
        );
        assert!(
            nodes > 0.9 * s.distance_grid_max_total as f64,
            "{h} {nodes}"
        );
        // No limit (the default): the node count alone.
        let free = IndexSettings::default();
        assert!((grid_cell(&free, DVec3::new(0.9, 1.2, 2.0)) - 2.0 / 95.0).abs() < 1e-12);
    }

    /// A thin ring as large as a bicycle wheel (a 1.6 cm tyre on a 62 cm circle, in a 1.7 m
    /// object): with 1 cm cells the distance near the tyre is the exact one within half a cell
    /// (5 mm), and so is the field's minimum across the tyre from its surface. With the 96 nodes
    /// alone (the default, 2.2 cm cells here) the minimum sits a centimetre inside, near the
    /// tyre's middle, which pulls observed surface points into it: the synthetic bicycle's fit
    /// from its truth on exact observations ends 1 cm off that way.
    #[test]
    fn a_thin_tyre_on_a_large_object_keeps_its_surface_with_1_cm_cells() {
        let (rw, rt) = (0.31, 0.016);
        let ring = |cz: f64| {
            tube(rt, 400, move |s| {
                let a = s * std::f64::consts::TAU;
                (
                    DVec3::new(0.0, rw * a.cos(), cz + rw * a.sin()),
                    DVec3::new(0.0, -a.sin(), a.cos()),
                )
            })
        };
        let mut points = ring(0.0);
        points.extend(ring(1.1));
        let labels = vec![0; points.len()];
        let exact_tree =
            geom::query::KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
        let worst = |settings: IndexSettings| {
            let index = ObjectIndex::build(&points, &labels, 1, settings);
            let grid = index.all_grid.as_ref().unwrap();
            let mut worst_gap = 0.0f64;
            let mut worst_minimum: f64 = 0.0;
            for k in 0..60 {
                // Along the tyre's outward normal through its surface at angle a.
                let a = k as f64 * 0.1047;
                let outward = DVec3::new(0.0, a.cos(), a.sin());
                let surface = outward * (rw + rt);
                for i in -10..=30 {
                    let p = surface + outward * (i as f64 * 0.001);
                    let exact = exact_tree.nearest(&p.to_array()).unwrap().1.sqrt();
                    worst_gap = worst_gap.max((grid.sample(p).max(0.0).sqrt() - exact).abs());
                }
                // Where the field is least along the normal, from 1 cm inside to 3 cm outside.
                let (at, _) = (-10..=30)
                    .map(|i| {
                        (
                            i as f64 * 0.001,
                            grid.sample(surface + outward * (i as f64 * 0.001)),
                        )
                    })
                    .fold((0.0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
                if at.abs() > worst_minimum.abs() {
                    worst_minimum = at;
                }
            }
            (worst_gap, worst_minimum)
        };
        // 1 cm cells: the minimum within half a cell of the surface.
        let (gap, minimum) = worst(IndexSettings {
            distance_grid_max_cell: 0.01,
            ..IndexSettings::default()
        });
        assert!(gap < 0.0055, "distance off by {gap} m");
        assert!(
            minimum.abs() <= 0.0055,
            "minimum {minimum} m from the surface"
        );
        // 2.2 cm cells: a centimetre or more inside (the search's end), the tyre's middle.
        let (gap, minimum) = worst(IndexSettings::default());
        assert!(gap > 0.009 && minimum <= -0.01, "{gap} {minimum}");
    }

    #[test]
    fn a_bars_axis_runs_down_its_middle_and_its_radius_is_the_bars() {
        // A 12 cm straight handle, 2.6 cm thick, along a tilted direction.
        let dir = DVec3::new(1.0, 2.0, -0.5).normalize();
        let origin = DVec3::new(0.3, -0.1, 0.2);
        let bar = tube(0.013, 96, |s| (origin + dir * (0.12 * s), dir));
        let axis = BarAxis::of(&bar, local_thickness(&bar));
        assert!(
            (axis.radius - 0.013).abs() < 0.0005,
            "radius {}",
            axis.radius
        );
        // Every axis point is on the line, away from it by under a millimetre.
        for p in &axis.points {
            let d = *p - origin;
            let off = (d - dir * d.dot(dir)).length();
            assert!(off < 0.001, "axis point {off} m off the line");
        }
        // A hand centre on the axis is inside (free); one 2 cm beside the surface pays 2 cm.
        let mid = origin + dir * 0.06;
        let (d, _) = axis.squared_distance(mid).unwrap();
        assert!(d.sqrt() < 0.001);
        let side = dir.any_orthonormal_vector();
        let (d, _) = axis.squared_distance(mid + side * 0.033).unwrap();
        assert!(
            (d.sqrt() - axis.radius - 0.02).abs() < 0.001,
            "{}",
            d.sqrt()
        );
    }

    #[test]
    fn a_bent_bars_axis_stays_inside_the_bend() {
        // The J of an umbrella: a 2.6 cm bar bent round a 4.5 cm radius through 180°.
        let (rc, r) = (0.045, 0.013);
        let bend = tube(r, 120, |s| {
            let a = s * std::f64::consts::PI;
            (
                DVec3::new(rc * a.cos(), rc * a.sin(), 0.0),
                DVec3::new(-a.sin(), a.cos(), 0.0),
            )
        });
        let axis = BarAxis::of(&bend, local_thickness(&bend));
        assert!((axis.radius - r).abs() < 0.2 * r, "radius {}", axis.radius);
        for &p in &axis.points {
            let off = ((p.x * p.x + p.y * p.y).sqrt() - rc).hypot(p.z);
            assert!(off < 0.35 * r, "axis point {off} m off the bend's axis");
        }
    }
}
