//! `nocontact` (part-level contact continuity) and `contact_drift` (contact dynamics), driven by
//! the PAG's edges (HOI-PAGE §3.4 "Part-Level Contact", docs/reference.md §5c).
//!
//! Each edge becomes a [`ContactGroup`]: an object part and either a set of body vertices or
//! another object's part. Per frame, d_t = reduction over the query points of NN² to the object
//! part (the reference's mean for hands and feet, which wrap around what they hold; by default
//! the closest few for a palm on a surface and the centroid to the part's axis for a hand closed
//! around a handle; min — the paper's MD — for other body parts and for object–object contact). `nocontact` is the mean over frames of d_t
//! for continuous edges and the minimum over frames otherwise, averaged over edges.
//! `contact_drift` moves the query points into the object's canonical frame and penalises their
//! velocity (relatively static edges) or acceleration (the others), averaged over edges.

use super::{Context, Term, squared_distance_below, squared_distance_from};
use crate::problem::{ContactEdge, ContactOther};
use crate::settings::{ContactSide, ObjectiveSettings, StaticContact};
use crate::state::PoseGradient;
use glam::DVec3;
use pag::{BodyPart, Side};

/// What touches an edge's object part.
#[derive(Debug, Clone, PartialEq)]
pub enum ContactQuery {
    /// A person's vertices.
    Body {
        /// The person.
        human: usize,
        /// Vertex indices.
        vertices: Vec<u32>,
        /// How the vertices' distances become the frame's distance.
        reduction: BodyReduction,
    },
    /// Another object's part: its points are the query set when its part is the smaller one.
    Object {
        /// The other object.
        object: usize,
        /// Its part.
        part: usize,
        /// Whether the other part queries the edge's part (true) or the reverse.
        other_queries: bool,
    },
}

/// How a body part's vertices give an edge's distance in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyReduction {
    /// The closest vertex (the paper's MD): head, hips, arms, legs, shoulders.
    Min,
    /// The mean over this fraction of the vertices closest to the part (1: all of them, the
    /// reference's reduction for hands and feet): a palm or sole on a surface.
    ClosestMean(f64),
    /// The vertices' centroid to the part's axis, as if the part were a bar, free within the
    /// bar's radius: a hand closed around a handle has the handle through its centre.
    Centroid,
}

/// One edge, resolved to point sets.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactGroup {
    /// The object of the edge's object-part end (node 1).
    pub object: usize,
    /// Its part.
    pub part: usize,
    /// The other end.
    pub query: ContactQuery,
    /// Continuous contact.
    pub is_continuous: bool,
    /// Relatively static contact.
    pub is_rel_static: bool,
}

/// Per-frame distance and what its gradient needs.
struct FrameDistance {
    value: f64,
    /// (object, Σ g, Σ g × q) over the canonical query points of the searched object.
    canonical: Option<(usize, DVec3, DVec3)>,
    /// For object–object edges: the querying object's (object, canonical point, world gradient).
    world: Option<(usize, DVec3, DVec3)>,
}

/// Resolves the PAG edges into contact groups, choosing body sides as the settings say.
pub fn contact_groups(ctx: &Context) -> Vec<ContactGroup> {
    match ctx.contact_cache {
        Some(cache) => cache.get_or_init(|| resolve_groups(ctx)).clone(),
        None => resolve_groups(ctx),
    }
}

/// Whether `contact_drift` holds edge `e`'s parts still (else it pays the sliding form).
fn holds_still(settings: &ObjectiveSettings, e: &ContactEdge) -> bool {
    e.is_rel_static && (e.is_continuous || settings.static_contact == StaticContact::AsFlagged)
}

fn resolve_groups(ctx: &Context) -> Vec<ContactGroup> {
    let problem = ctx.problem;
    let mut groups = Vec::new();
    let mut visited = vec![false; problem.edges.len()];
    for (i, e) in problem.edges.iter().enumerate() {
        if visited[i] {
            continue;
        }
        visited[i] = true;
        match e.other {
            ContactOther::ObjectPart { object, part } => {
                let d_edge = problem.objects[e.object].index.part_diagonal[e.part];
                let d_other = problem.objects[object].index.part_diagonal[part];
                groups.push(ContactGroup {
                    object: e.object,
                    part: e.part,
                    query: ContactQuery::Object {
                        object,
                        part,
                        other_queries: d_other <= d_edge,
                    },
                    is_continuous: e.is_continuous,
                    is_rel_static: holds_still(ctx.settings, e),
                });
            }
            ContactOther::Body { human, part } => {
                let h = &problem.humans[human];
                let kind = part.kind();
                let uses_mean = kind.contact_uses_mean();
                let group = |vertices: Vec<u32>| ContactGroup {
                    object: e.object,
                    part: e.part,
                    query: ContactQuery::Body {
                        human,
                        reduction: if uses_mean {
                            body_reduction(
                                problem,
                                ctx.settings,
                                e.object,
                                e.part,
                                human,
                                &vertices,
                            )
                        } else {
                            BodyReduction::Min
                        },
                        vertices,
                    },
                    is_continuous: e.is_continuous,
                    is_rel_static: holds_still(ctx.settings, e),
                };
                let vertices = match ctx.settings.contact_side {
                    ContactSide::Named => h.part_vertices(part),
                    ContactSide::Closer if !kind.is_sided() => h.part_vertices(part),
                    ContactSide::Closer => {
                        let left = BodyPart::from_kind(kind, Some(Side::Left));
                        let right = BodyPart::from_kind(kind, Some(Side::Right));
                        // Both sides named on this object part: one group of both, as the reference.
                        let both = problem.edges.iter().enumerate().filter(|(j, f)| {
                            *j != i && f.object == e.object && f.part == e.part && matches!(f.other, ContactOther::Body { human: hh, part: p } if hh == human && p.kind() == kind && p != part)
                        });
                        let mut union = None;
                        for (j, _) in both {
                            visited[j] = true;
                            let mut v = h.part_vertices(left);
                            v.extend(h.part_vertices(right));
                            union = Some(v);
                        }
                        match union {
                            Some(v) => v,
                            None => {
                                let stat = |vs: Vec<u32>| {
                                    let g = group(vs.clone());
                                    let d: Vec<f64> = (0..problem.frame_count)
                                        .map(|t| frame_distance(ctx, &g, t, false).value)
                                        .collect();
                                    let s = if e.is_continuous {
                                        d.iter().sum::<f64>() / d.len() as f64
                                    } else {
                                        d.iter().copied().fold(f64::INFINITY, f64::min)
                                    };
                                    (s, vs)
                                };
                                let (sl, vl) = stat(h.part_vertices(left));
                                let (sr, vr) = stat(h.part_vertices(right));
                                if vr.is_empty() || (!vl.is_empty() && sl < sr) {
                                    vl
                                } else {
                                    vr
                                }
                            }
                        }
                    }
                };
                groups.push(group(vertices));
            }
        }
    }
    groups
}

/// How a hand or foot edge reduces its vertices' distances. With `grip_ratio` > 0 it follows
/// the object part's shape: a part whose girth (middle principal extent) is below `grip_ratio` ×
/// the hand's width is one a hand closes around (a handle, a bar, a shaft), whose axis passes
/// through the hand's centre ([`BodyReduction::Centroid`]); anything wider, a box side or a thin
/// but wide tray or board, is a surface a palm rests on, touched by the closest
/// `contact_fraction`. With `grip_ratio` = 0 every edge takes `contact_fraction`.
pub(crate) fn body_reduction(
    problem: &crate::problem::Problem,
    settings: &crate::settings::ObjectiveSettings,
    object: usize,
    part: usize,
    human: usize,
    vertices: &[u32],
) -> BodyReduction {
    let surface = BodyReduction::ClosestMean(settings.contact_fraction);
    if settings.grip_ratio <= 0.0 {
        return surface;
    }
    let girth = problem.objects[object].index.part_girth[part];
    let h = &problem.humans[human];
    if h.vertex_count == 0 || vertices.is_empty() {
        return surface;
    }
    let first = h.frame(0);
    let hand: Vec<DVec3> = vertices.iter().map(|&v| first[v as usize]).collect();
    // The hand's width: its middle principal extent (thickness < width < length).
    let width = geom::principal::PrincipalAxes::of(&hand).map_or(0.0, |a| a.extents[1]);
    if girth < settings.grip_ratio * width {
        BodyReduction::Centroid
    } else {
        surface
    }
}

/// A squared contact distance `v` with `tolerance` (metres) taken off the distance: the value
/// `(√v − τ)²` (0 within τ) and its derivative with respect to `v`.
pub(crate) fn tolerated(v: f64, tolerance: f64) -> (f64, f64) {
    if tolerance <= 0.0 {
        return (v, 1.0);
    }
    let d = v.max(0.0).sqrt();
    if d <= tolerance {
        (0.0, 0.0)
    } else {
        ((d - tolerance).powi(2), 1.0 - tolerance / d)
    }
}

/// The distance (metres) within which an edge costs nothing: for a grip (`grip_radius`: the
/// radius of the gripped part's [`BarAxis`](crate::problem::BarAxis)) that radius, so that a hand
/// centre anywhere inside the handle, where a closed hand has it, is a kept grip and one outside
/// pays its distance to the handle's surface; else the contact tolerance.
pub(crate) fn contact_tolerance(settings: &ObjectiveSettings, grip_radius: Option<f64>) -> f64 {
    match grip_radius {
        Some(radius) => radius,
        None => settings.contact_tolerance,
    }
}

/// The frame's distance of an edge, less its tolerance ([`contact_tolerance`]).
fn frame_distance(ctx: &Context, g: &ContactGroup, t: usize, want_grad: bool) -> FrameDistance {
    let mut out = raw_frame_distance(ctx, g, t, want_grad);
    let grip = matches!(&g.query, ContactQuery::Body { reduction, .. } if *reduction == BodyReduction::Centroid);
    let radius = grip.then(|| ctx.problem.objects[g.object].index.part_axis[g.part].radius);
    let tolerance = contact_tolerance(ctx.settings, radius);
    let (value, factor) = tolerated(out.value, tolerance);
    out.value = value;
    if let Some((_, sum_g, sum_gq)) = out.canonical.as_mut() {
        *sum_g *= factor;
        *sum_gq *= factor;
    }
    if let Some((_, _, g)) = out.world.as_mut() {
        *g *= factor;
    }
    out
}

fn raw_frame_distance(ctx: &Context, g: &ContactGroup, t: usize, want_grad: bool) -> FrameDistance {
    let problem = ctx.problem;
    let mut out = FrameDistance {
        value: 0.0,
        canonical: None,
        world: None,
    };
    match &g.query {
        ContactQuery::Body {
            human,
            vertices,
            reduction,
        } => {
            let verts = problem.humans[*human].frame(t);
            let pose = &ctx.poses[g.object][t];
            if vertices.is_empty() {
                return out;
            }
            if *reduction == BodyReduction::Centroid {
                let c = vertices.iter().map(|&v| verts[v as usize]).sum::<DVec3>()
                    / vertices.len() as f64;
                let q = pose.apply_inverse(c);
                let (d, grad) = problem.objects[g.object].index.part_axis[g.part]
                    .squared_distance(q)
                    .expect("edge parts have points");
                out.value = d;
                if want_grad {
                    out.canonical = Some((g.object, grad, grad.cross(q)));
                }
                return out;
            }
            let mean = matches!(reduction, BodyReduction::ClosestMean(_));
            // A hand's vertices in mesh order are neighbours: each search starts from the
            // previous answer.
            let nearest = |q: DVec3, hint: &mut Option<_>| {
                squared_distance_from(problem, ctx.settings, g.object, Some(g.part), q, hint)
                    .expect("edge parts have points")
            };
            if let BodyReduction::ClosestMean(fraction) = *reduction
                && fraction < 1.0
            {
                // The mean over the closest ⌈f·n⌉ vertices (the selection is piecewise constant,
                // like the nearest neighbour, so its gradient is the selected ones').
                let mut hint = None;
                let mut all: Vec<(f64, DVec3, DVec3)> = vertices
                    .iter()
                    .map(|&v| {
                        let q = pose.apply_inverse(verts[v as usize]);
                        let (d, grad) = nearest(q, &mut hint);
                        (d, q, grad)
                    })
                    .collect();
                let k =
                    ((fraction.max(0.0) * all.len() as f64).ceil() as usize).clamp(1, all.len());
                all.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
                let (mut sum_g, mut sum_gq) = (DVec3::ZERO, DVec3::ZERO);
                for (d, q, grad) in &all[..k] {
                    out.value += d / k as f64;
                    sum_g += *grad / k as f64;
                    sum_gq += grad.cross(*q) / k as f64;
                }
                if want_grad {
                    out.canonical = Some((g.object, sum_g, sum_gq));
                }
                return out;
            }
            let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::ZERO);
            let (mut sum_g, mut sum_gq) = (DVec3::ZERO, DVec3::ZERO);
            let n = vertices.len() as f64;
            let mut hint = None;
            for &v in vertices {
                let q = pose.apply_inverse(verts[v as usize]);
                if mean {
                    let (d, grad) = nearest(q, &mut hint);
                    out.value += d / n;
                    sum_g += grad / n;
                    sum_gq += grad.cross(q) / n;
                } else if let Some((d, grad)) =
                    squared_distance_below(problem, ctx.settings, g.object, Some(g.part), q, best.0)
                {
                    best = (d, q, grad);
                }
            }
            if !mean {
                out.value = best.0;
                sum_g = best.2;
                sum_gq = best.2.cross(best.1);
            }
            if want_grad {
                out.canonical = Some((g.object, sum_g, sum_gq));
            }
        }
        ContactQuery::Object {
            object,
            part,
            other_queries,
        } => {
            // Query part points move with their object; the target is searched in its canonical frame.
            let (qo, qp, to, tp) = if *other_queries {
                (*object, *part, g.object, g.part)
            } else {
                (g.object, g.part, *object, *part)
            };
            let (qpose, tpose) = (&ctx.poses[qo][t], &ctx.poses[to][t]);
            let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            for x in problem.objects[qo].part_points(qp) {
                let q = tpose.apply_inverse(qpose.apply(*x));
                if let Some((d, grad)) =
                    squared_distance_below(problem, ctx.settings, to, Some(tp), q, best.0)
                {
                    best = (d, *x, q, grad);
                }
            }
            out.value = best.0;
            if want_grad && best.0.is_finite() {
                out.canonical = Some((to, best.3, best.3.cross(best.2)));
                out.world = Some((qo, best.1, tpose.rotation * best.3));
            }
        }
    }
    out
}

fn apply(ctx: &Context, t: usize, fd: &FrameDistance, s: f64, grad: &mut PoseGradient) {
    if let Some((o, sum_g, sum_gq)) = fd.canonical {
        grad.add_canonical_sums(o, t, &ctx.poses[o][t], sum_g, sum_gq, s);
    }
    if let Some((o, x, g)) = fd.world {
        grad.add_world_point(o, t, &ctx.poses[o][t], x, g, s);
    }
}

/// Part-level contact continuity.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoContact;

impl Term for NoContact {
    fn name(&self) -> &'static str {
        "nocontact"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let groups = contact_groups(ctx);
        if groups.is_empty() {
            return 0.0;
        }
        let frames = ctx.problem.frame_count;
        let per_group = scale / groups.len() as f64;
        let mut total = 0.0;
        for g in &groups {
            let d: Vec<FrameDistance> = (0..frames)
                .map(|t| frame_distance(ctx, g, t, true))
                .collect();
            if g.is_continuous {
                total += d.iter().map(|f| f.value).sum::<f64>() / frames as f64;
                for (t, f) in d.iter().enumerate() {
                    apply(ctx, t, f, per_group / frames as f64, grad);
                }
            } else {
                let (t, f) = d
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1.value.total_cmp(&b.1.value))
                    .expect("at least one frame");
                total += f.value;
                apply(ctx, t, f, per_group, grad);
            }
        }
        total / groups.len() as f64
    }
}

/// A drifting point of one frame: its world position and, when it belongs to an object, that
/// object and its canonical position.
type DriftSource = (DVec3, Option<(usize, DVec3)>);

/// Part-level contact dynamics.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactDrift;

impl Term for ContactDrift {
    fn name(&self) -> &'static str {
        "contact_drift"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let groups = contact_groups(ctx);
        if groups.is_empty() {
            return 0.0;
        }
        let problem = ctx.problem;
        let frames = problem.frame_count;
        let mut total = 0.0;
        for g in &groups {
            // The drifting points, per frame: world positions and, for object ends, canonical ones.
            let (o1, sources): (usize, Vec<Vec<DriftSource>>) = match &g.query {
                ContactQuery::Body {
                    human, vertices, ..
                } => {
                    let h = &problem.humans[*human];
                    (
                        g.object,
                        (0..frames)
                            .map(|t| {
                                vertices
                                    .iter()
                                    .map(|&v| (h.frame(t)[v as usize], None))
                                    .collect()
                            })
                            .collect(),
                    )
                }
                ContactQuery::Object { object, part, .. } => {
                    let pts = problem.objects[*object].part_points(*part);
                    (
                        g.object,
                        (0..frames)
                            .map(|t| {
                                pts.iter()
                                    .map(|x| (ctx.poses[*object][t].apply(*x), Some((*object, *x))))
                                    .collect()
                            })
                            .collect(),
                    )
                }
            };
            let n = sources.first().map_or(0, |s| s.len());
            if n == 0 {
                continue;
            }
            let p: Vec<Vec<DVec3>> = (0..frames)
                .map(|t| {
                    sources[t]
                        .iter()
                        .map(|(y, _)| ctx.poses[o1][t].apply_inverse(*y))
                        .collect()
                })
                .collect();
            let mut gp = vec![vec![DVec3::ZERO; n]; frames];
            let mut value = 0.0;
            if g.is_rel_static {
                if frames < 2 {
                    continue;
                }
                let w = 1.0 / ((frames - 1) * n) as f64;
                for t in 0..frames - 1 {
                    for i in 0..n {
                        let d = p[t + 1][i] - p[t][i];
                        value += w * d.length_squared();
                        gp[t + 1][i] += d * (2.0 * w);
                        gp[t][i] -= d * (2.0 * w);
                    }
                }
            } else {
                if frames < 3 {
                    continue;
                }
                let w = 1.0 / ((frames - 2) * n) as f64;
                for t in 1..frames - 1 {
                    for i in 0..n {
                        let a = p[t][i] - (p[t - 1][i] + p[t + 1][i]) * 0.5;
                        value += w * a.length_squared();
                        gp[t][i] += a * (2.0 * w);
                        gp[t - 1][i] -= a * w;
                        gp[t + 1][i] -= a * w;
                    }
                }
            }
            total += value;
            let s = scale / groups.len() as f64;
            for t in 0..frames {
                let pose1 = &ctx.poses[o1][t];
                for (i, (y, src)) in sources[t].iter().enumerate() {
                    grad.add_canonical_point(o1, t, pose1, *y, gp[t][i], s);
                    if let Some((o2, x)) = src {
                        // p = R₁ᵀ(y − t₁) with y = R₂x + t₂: ∂p/∂y = R₁ᵀ, so ∂L/∂y = R₁·∂L/∂p.
                        grad.add_world_point(
                            *o2,
                            t,
                            &ctx.poses[*o2][t],
                            *x,
                            pose1.rotation * gp[t][i],
                            s,
                        );
                    }
                }
            }
        }
        total / groups.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{IndexSettings, Problem};
    use crate::terms::testing::random_problem;

    fn drift(problem: &Problem, poses: &crate::state::Poses, settings: &ObjectiveSettings) -> f64 {
        crate::terms::testing::term_value(&ContactDrift, problem, poses, settings)
    }

    #[test]
    fn a_hand_grips_what_is_narrow_in_two_directions_and_rests_on_what_is_wide() {
        let (mut problem, _) = random_problem(1, 1, 2, IndexSettings::default());
        // Three parts: a bar 2 cm across, a tray 2 cm thick but 30 cm wide, two faces of a 30 cm
        // box.
        let grid = |n: [usize; 3], size: [f64; 3], at: f64| -> Vec<DVec3> {
            let mut v = Vec::new();
            for i in 0..n[0] {
                for j in 0..n[1] {
                    for k in 0..n[2] {
                        let f = |i: usize, n: usize, s: f64| {
                            s * (i as f64 / (n.max(2) - 1) as f64 - 0.5)
                        };
                        v.push(DVec3::new(
                            at + f(i, n[0], size[0]),
                            f(j, n[1], size[1]),
                            f(k, n[2], size[2]),
                        ));
                    }
                }
            }
            v
        };
        let shapes = [
            grid([3, 3, 30], [0.02, 0.02, 0.3], -1.0),
            grid([3, 20, 20], [0.02, 0.3, 0.3], 0.0),
            grid([20, 20, 2], [0.3, 0.3, 0.3], 1.0),
        ];
        let points: Vec<DVec3> = shapes.concat();
        let labels: Vec<i32> = (0..3)
            .flat_map(|p| std::iter::repeat_n(p as i32, shapes[p].len()))
            .collect();
        let old = &problem.objects[0];
        let frames = (0..problem.frame_count)
            .map(|_| crate::problem::ObjectFrame::from_labelled(3, &[], &[], &[], &[]))
            .collect();
        problem.objects[0] = crate::problem::ObjectModel::new(
            "things".into(),
            vec!["bar".into(), "tray".into(), "cube".into()],
            points,
            labels,
            old.sdf.clone(),
            true,
            true,
            frames,
            IndexSettings::default(),
        )
        .unwrap();
        // A hand 9 cm wide (the test person's hands are 20 cm blobs): shrink it about its centre.
        let h = &problem.humans[0];
        let hand = h.part_vertices(BodyPart::RightHand);
        let mut vertices = h.vertices.clone();
        for t in 0..problem.frame_count {
            let frame = &mut vertices[t * h.vertex_count..(t + 1) * h.vertex_count];
            let c = hand.iter().map(|&v| frame[v as usize]).sum::<DVec3>() / hand.len() as f64;
            for &v in &hand {
                frame[v as usize] = c + (frame[v as usize] - c) * 0.45;
            }
        }
        problem.humans[0] = crate::problem::HumanTrack::new(
            h.name.clone(),
            vertices,
            h.vertex_count,
            h.part_labels.clone(),
        )
        .unwrap();
        let settings = ObjectiveSettings::default();
        let reduction = |part| body_reduction(&problem, &settings, 0, part, 0, &hand);
        assert_eq!(reduction(0), BodyReduction::Centroid);
        assert_eq!(
            reduction(1),
            BodyReduction::ClosestMean(settings.contact_fraction)
        );
        assert_eq!(
            reduction(2),
            BodyReduction::ClosestMean(settings.contact_fraction)
        );
    }

    #[test]
    fn a_tolerance_takes_its_length_off_the_distance_and_nothing_within_it() {
        assert_eq!(tolerated(0.04 * 0.04, 0.0), (0.04 * 0.04, 1.0));
        assert_eq!(tolerated(0.01 * 0.01, 0.015), (0.0, 0.0));
        let (v, dv) = tolerated(0.04 * 0.04, 0.015);
        assert!((v - 0.025 * 0.025).abs() < 1e-15, "{v}");
        // d/dv (√v − τ)² = 1 − τ/√v, by central differences.
        let h = 1e-9;
        let fd = (tolerated(0.0016 + h, 0.015).0 - tolerated(0.0016 - h, 0.015).0) / (2.0 * h);
        assert!((fd - dv).abs() < 1e-6, "{fd} vs {dv}");
        assert!((dv - (1.0 - 0.015 / 0.04)).abs() < 1e-12);
    }

    #[test]
    fn a_static_flag_on_a_non_continuous_edge_holds_still_only_in_the_reference() {
        let (mut problem, poses) = random_problem(3, 2, 6, IndexSettings::default());
        let with = |problem: &mut Problem, rel: bool, cont: bool| {
            for e in &mut problem.edges {
                e.is_rel_static = rel;
                e.is_continuous = cont;
            }
        };
        let default = ObjectiveSettings::default();
        let reference = ObjectiveSettings {
            static_contact: StaticContact::AsFlagged,
            ..default
        };
        with(&mut problem, false, false);
        let sliding = drift(&problem, &poses, &default);
        with(&mut problem, true, true);
        let still = drift(&problem, &poses, &default);
        assert!(sliding > 0.0 && still > 0.0 && (sliding - still).abs() > 1e-6 * still);
        // Flagged static but not continuous: the sliding form by default, still as flagged.
        with(&mut problem, true, false);
        assert_eq!(drift(&problem, &poses, &default), sliding);
        assert_eq!(drift(&problem, &poses, &reference), still);
        // Continuous edges hold still under both.
        with(&mut problem, true, true);
        assert_eq!(drift(&problem, &poses, &reference), still);
    }
}
