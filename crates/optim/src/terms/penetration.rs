//! `intersect`: penetration of people into objects, from each object's signed distance at every
//! human vertex moved into the object's canonical frame.
//!
//! Per (person, object) pair: pen = relu(−sdf(Rᵀ(v − t))) over all vertices of all frames; the
//! pair's value is Σ pen / #(pen > 0), skipped when nothing penetrates; the term is the mean over
//! pairs that penetrate (as the reference). Vertices are tested in chunks, and chunks in groups:
//! one SDF sample at a group's or a chunk's centre proves all its vertices outside when it
//! exceeds its radius times the grid's Lipschitz bound.

use super::contact::{BodyReduction, ContactQuery, contact_groups};
use super::{Context, Term};
use crate::problem::CHUNKS_PER_GROUP;
use crate::state::PoseGradient;
use glam::DVec3;
use pag::{BodyPart, BodyPartKind};

/// Lipschitz bound of a trilinearly interpolated 1-Lipschitz field (√3), plus 1 for the
/// outside extension: a chunk whose centre value exceeds this × radius has no vertex inside.
const LIPSCHITZ: f64 = 2.75;

/// The penetration term.
#[derive(Debug, Clone, Copy, Default)]
pub struct Penetration;

/// One penetrating (person, object) pair: the object, Σ pen, and each penetrating vertex as
/// (frame, world position, SDF gradient in the canonical frame).
struct PenetratingPair {
    object: usize,
    depth: f64,
    hits: Vec<(usize, DVec3, DVec3)>,
}

/// The body-part code of the torso (the spine's vertices, in no PAG part; `body::code::TORSO`).
const TORSO: u8 = 12;

/// The codes of a contact's body part and of the parts joined to it, which rest on or press
/// into an object with it: a person sitting on a seat the PAG gives the hips sits on the thighs
/// and leans back with the torso; a forearm rests where the hand does.
fn resting_codes(part: BodyPart) -> Vec<u8> {
    let side = part.side();
    let sided = |kind| BodyPart::from_kind(kind, side).code();
    let mut codes = vec![part.code()];
    match part.kind() {
        BodyPartKind::Hips => {
            codes.extend([BodyPart::LeftLeg.code(), BodyPart::RightLeg.code(), TORSO])
        }
        BodyPartKind::Leg => codes.extend([BodyPart::Hips.code(), sided(BodyPartKind::Foot)]),
        BodyPartKind::Foot => codes.push(sided(BodyPartKind::Leg)),
        BodyPartKind::Hand => codes.push(sided(BodyPartKind::Arm)),
        BodyPartKind::Arm => {
            codes.extend([sided(BodyPartKind::Hand), sided(BodyPartKind::Shoulder)])
        }
        BodyPartKind::Shoulder => codes.extend([sided(BodyPartKind::Arm), TORSO]),
        BodyPartKind::Head => {}
    }
    codes
}

/// Per (person, object): how deep each of the person's vertices may be inside the object
/// before it adds depth and a push. A hand gripping one of the object's parts on a continuous
/// edge has no limit: a tracked hand is open (GVHMR and most captures do not close the fingers),
/// so where the PAG says a hand holds a handle it passes through it in the truth itself, and
/// pushing the handle out of the palm would move the object off the hand it is in. The body
/// part of any other contact edge with the object, and the parts joined to it
/// ([`resting_codes`]), may be `contact_penetration` deep: a tracked body knows no scene and sits
/// into a seat or presses into what it leans on. Such vertices stay in the pair's count, so the
/// rest of the body (a leg swinging through a carried suitcase) pushes as hard as it did. Pairs
/// without an allowance are absent.
fn vertex_allowances(ctx: &Context) -> Vec<(usize, usize, Vec<f64>)> {
    let mut out: Vec<(usize, usize, Vec<f64>)> = Vec::new();
    let surface = ctx.settings.contact_penetration;
    for g in contact_groups(ctx) {
        let ContactQuery::Body {
            human,
            vertices,
            reduction,
        } = &g.query
        else {
            continue;
        };
        let grip = *reduction == BodyReduction::Centroid && g.is_continuous;
        if !grip && surface <= 0.0 {
            continue;
        }
        let person = &ctx.problem.humans[*human];
        let i = match out.iter().position(|e| e.0 == *human && e.1 == g.object) {
            Some(i) => i,
            None => {
                out.push((*human, g.object, vec![0.0; person.vertex_count]));
                out.len() - 1
            }
        };
        let allowed = &mut out[i].2;
        if grip {
            for &v in vertices {
                if let Some(a) = allowed.get_mut(v as usize) {
                    *a = f64::INFINITY;
                }
            }
            continue;
        }
        // The group's part as its vertices are labelled (the side the contact chose).
        let Some(part) = vertices
            .first()
            .and_then(|&v| person.part_labels.get(v as usize))
            .and_then(|&code| BodyPart::from_code(code))
        else {
            continue;
        };
        let codes = resting_codes(part);
        for (a, code) in allowed.iter_mut().zip(&person.part_labels) {
            if codes.contains(code) {
                *a = a.max(surface);
            }
        }
    }
    out
}

impl Term for Penetration {
    fn name(&self) -> &'static str {
        "intersect"
    }

    fn evaluate(&self, ctx: &Context, scale: f64, grad: &mut PoseGradient) -> f64 {
        let problem = ctx.problem;
        let mode = ctx.settings.sdf_outside;
        let allowances = vertex_allowances(ctx);
        let mut pairs: Vec<PenetratingPair> = Vec::new();
        for (hi, h) in problem.humans.iter().enumerate() {
            for (o, obj) in problem.objects.iter().enumerate() {
                let allowed = allowances
                    .iter()
                    .find(|g| g.0 == hi && g.1 == o)
                    .map(|g| &g.2);
                let mut pair = PenetratingPair {
                    object: o,
                    depth: 0.0,
                    hits: Vec::new(),
                };
                // Whether a sphere in the world is proved free of the object's inside.
                let outside = |pose: &crate::so3::Pose, (centre, radius): (DVec3, f64)| {
                    let c = pose.apply_inverse(centre);
                    // Wholly outside the box: every vertex samples the border (clamped) or
                    // more (extended), which is never negative when the border is not.
                    let gap = (obj.sdf.min() - c)
                        .max(c - obj.sdf.max())
                        .max(DVec3::ZERO)
                        .length();
                    (gap > radius && obj.sdf.min_border_value() >= 0.0)
                        || obj.sdf.sample_with_gradient_in(c, mode).0 > LIPSCHITZ * radius
                };
                for t in 0..problem.frame_count {
                    let pose = &ctx.poses[o][t];
                    let verts = h.frame(t);
                    let (members, spheres) = (&h.chunks.members, &h.chunks.spheres[t]);
                    for (g, &group) in h.chunks.group_spheres[t].iter().enumerate() {
                        if outside(pose, group) {
                            continue;
                        }
                        let first = g * CHUNKS_PER_GROUP;
                        let last = (first + CHUNKS_PER_GROUP).min(members.len());
                        for (chunk, &sphere) in
                            members[first..last].iter().zip(&spheres[first..last])
                        {
                            if outside(pose, sphere) {
                                continue;
                            }
                            for &v in chunk {
                                let allowance = allowed.map_or(0.0, |a| a[v as usize]);
                                let y = verts[v as usize];
                                let (s, g) =
                                    obj.sdf.sample_with_gradient_in(pose.apply_inverse(y), mode);
                                if s < 0.0 {
                                    if -s <= allowance {
                                        // Counted, as the reference counts it, but no depth
                                        // and no push.
                                        pair.hits.push((t, y, DVec3::ZERO));
                                    } else {
                                        // The depth beyond the allowance (all of it for most
                                        // vertices).
                                        pair.depth += -s - allowance;
                                        pair.hits.push((t, y, g));
                                    }
                                }
                            }
                        }
                    }
                }
                if !pair.hits.is_empty() {
                    pairs.push(pair);
                }
            }
        }
        let n_pairs = pairs.len() as f64;
        let mut total = 0.0;
        for pair in &pairs {
            let count = pair.hits.len() as f64;
            total += pair.depth / count / n_pairs;
            // ∂(−sdf)/∂q = −∇sdf, spread over the count (held fixed, as in the reference).
            let s = -scale / count / n_pairs;
            for &(t, y, g) in &pair.hits {
                grad.add_canonical_point(pair.object, t, &ctx.poses[pair.object][t], y, g, s);
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::IndexSettings;
    use crate::settings::ObjectiveSettings;
    use crate::terms::testing::{random_problem, term_value};

    /// The term by brute force: every vertex of every frame; `skip`'s vertices count inside
    /// object 0 but add no depth.
    fn brute(problem: &crate::problem::Problem, poses: &crate::state::Poses, skip: &[u32]) -> f64 {
        brute_allowing(problem, poses, &|v| match skip.contains(&(v as u32)) {
            true => f64::INFINITY,
            false => 0.0,
        })
    }

    /// The term by brute force, vertex `v` of the person allowed `allowance(v)` inside object 0
    /// (counted, adding only the depth beyond it).
    fn brute_allowing(
        problem: &crate::problem::Problem,
        poses: &crate::state::Poses,
        allowance: &dyn Fn(usize) -> f64,
    ) -> f64 {
        let mode = ObjectiveSettings::default().sdf_outside;
        let mut pairs = Vec::new();
        for (o, obj) in problem.objects.iter().enumerate() {
            let (mut depth, mut count) = (0.0, 0usize);
            for (t, pose) in poses[o].iter().enumerate() {
                for (v, y) in problem.humans[0].frame(t).iter().enumerate() {
                    let allowed = if o == 0 { allowance(v) } else { 0.0 };
                    let s = obj
                        .sdf
                        .sample_with_gradient_in(pose.apply_inverse(*y), mode)
                        .0;
                    if s < 0.0 {
                        depth += (-s - allowed).max(0.0);
                        count += 1;
                    }
                }
            }
            if count > 0 {
                pairs.push(depth / count as f64);
            }
        }
        pairs.iter().sum::<f64>() / pairs.len().max(1) as f64
    }

    #[test]
    fn a_large_body_culled_by_groups_and_chunks_gives_the_brute_force_value() {
        // A person of 6,000 vertices spread over 2 m, some of them through object 0 in every
        // frame: most groups are culled whole, some chunks alone, and the rest tested vertex by
        // vertex; the value and gradient must be the brute force's.
        let (mut problem, poses) = random_problem(8, 2, 3, IndexSettings::default());
        let mut r = geom::rng::Rng::new(17);
        let n = 6000;
        let mut vertices = Vec::with_capacity(n * 3);
        for pose in &poses[0] {
            let centre = pose.translation;
            for i in 0..n {
                let u = DVec3::new(
                    r.uniform(-1.0, 1.0),
                    r.uniform(-1.0, 1.0),
                    r.uniform(-1.0, 1.0),
                );
                // A quarter of the vertices in a 0.6 m cube about the object (0.3 m long), so
                // that groups and chunks straddle its surface; the rest anywhere.
                vertices.push(if i % 4 == 0 {
                    centre + u * 0.3
                } else {
                    centre + u
                });
            }
        }
        let labels = vec![BodyPart::Head.code(); n];
        problem.humans =
            vec![crate::problem::HumanTrack::new("big".into(), vertices, n, labels).unwrap()];
        problem.edges.clear();
        let groups = &problem.humans[0].chunks.group_spheres[0];
        assert!(groups.len() >= 16, "{} groups", groups.len());
        let settings = ObjectiveSettings::default();
        for k in 0..4 {
            let mut posed = poses.clone();
            for pose in &mut posed[0] {
                *pose = pose.retract(
                    DVec3::new(0.3 * k as f64, 0.1, 0.0),
                    DVec3::splat(0.02 * k as f64),
                );
            }
            let value = term_value(&Penetration, &problem, &posed, &settings);
            let expected = brute(&problem, &posed, &[]);
            assert!(expected > 0.0);
            assert!((value - expected).abs() < 1e-12, "{value} vs {expected}");
        }
    }

    #[test]
    fn a_hand_gripping_a_part_on_a_continuous_edge_adds_no_depth_to_its_penetration() {
        let (problem, mut poses) = random_problem(3, 1, 4, IndexSettings::exact());
        // Object 0 sits on the right hand (edge 0: its part 1, continuous), so that hand's
        // vertices are inside it; the left hand (edge 1, not continuous) is partly inside too.
        let right = problem.humans[0].part_vertices(BodyPart::RightHand);
        for (t, pose) in poses[0].iter_mut().enumerate() {
            let f = problem.humans[0].frame(t);
            let c = right.iter().map(|&v| f[v as usize]).sum::<DVec3>() / right.len() as f64;
            pose.translation = c - DVec3::new(0.1, 0.0, 0.0);
        }
        let gripping = ObjectiveSettings {
            grip_ratio: 100.0,
            contact_penetration: 0.0,
            ..ObjectiveSettings::default()
        };
        let surfaces = ObjectiveSettings {
            grip_ratio: 0.0,
            contact_penetration: 0.0,
            ..ObjectiveSettings::default()
        };
        let all = brute(&problem, &poses, &[]);
        let without_right = brute(&problem, &poses, &right);
        assert!(
            all > 0.0 && (all - without_right).abs() > 1e-6,
            "{all} {without_right}"
        );
        let p = Penetration;
        let a = term_value(&p, &problem, &poses, &gripping);
        assert!((a - without_right).abs() < 1e-12, "{a} vs {without_right}");
        let b = term_value(&p, &problem, &poses, &surfaces);
        assert!((b - all).abs() < 1e-12, "{b} vs {all}");
    }

    /// A surface contact's body part may sink `contact_penetration` into the edge's object
    /// before it pushes, and then only by the depth beyond; other parts push at any depth. The
    /// person's hands and hips are on edges with object 0, its head on none.
    #[test]
    fn a_contact_part_pushes_only_beyond_its_allowance_and_other_parts_at_any_depth() {
        let (problem, mut poses) = random_problem(3, 1, 4, IndexSettings::exact());
        let person = &problem.humans[0];
        let right = person.part_vertices(BodyPart::RightHand);
        for (t, pose) in poses[0].iter_mut().enumerate() {
            let f = person.frame(t);
            let c = right.iter().map(|&v| f[v as usize]).sum::<DVec3>() / right.len() as f64;
            pose.translation = c - DVec3::new(0.1, 0.0, 0.0);
        }
        let head = BodyPart::Head.code();
        let on_edges = |v: usize| person.part_labels[v] != head;
        // How deep the edge parts' vertices are: the allowances below must fall among them.
        let (mut depths, mut others) = (Vec::new(), 0);
        for (t, pose) in poses[0].iter().enumerate() {
            for (v, y) in person.frame(t).iter().enumerate() {
                let s = problem.objects[0]
                    .sdf
                    .sample_with_gradient_in(
                        pose.apply_inverse(*y),
                        ObjectiveSettings::default().sdf_outside,
                    )
                    .0;
                if s < 0.0 && on_edges(v) {
                    depths.push(-s);
                }
                others += usize::from(s < 0.0 && !on_edges(v));
            }
        }
        depths.sort_by(f64::total_cmp);
        assert!(depths.len() > 20, "{} edge vertices inside", depths.len());
        assert!(others > 0, "no head vertex inside");
        let middle = depths[depths.len() / 2];
        let mut values = Vec::new();
        for allowance in [0.0, middle, 0.5] {
            let settings = ObjectiveSettings {
                grip_ratio: 0.0,
                contact_penetration: allowance,
                ..ObjectiveSettings::default()
            };
            let value = term_value(&Penetration, &problem, &poses, &settings);
            let expected = brute_allowing(&problem, &poses, &|v| match on_edges(v) {
                true => allowance,
                false => 0.0,
            });
            assert!(
                (value - expected).abs() < 1e-12,
                "{allowance}: {value} vs {expected}"
            );
            values.push(value);
        }
        assert_eq!(values[0], brute(&problem, &poses, &[]));
        assert!(values[0] > values[1] && values[1] > values[2], "{values:?}");
    }

    #[test]
    fn a_contact_rests_on_its_part_and_the_parts_joined_to_it() {
        let codes = |p: BodyPart| {
            let mut c = resting_codes(p);
            c.sort_unstable();
            c
        };
        let mut hips = vec![
            BodyPart::Hips.code(),
            BodyPart::LeftLeg.code(),
            BodyPart::RightLeg.code(),
            TORSO,
        ];
        hips.sort_unstable();
        assert_eq!(codes(BodyPart::Hips), hips);
        let mut left_hand = vec![BodyPart::LeftHand.code(), BodyPart::LeftArm.code()];
        left_hand.sort_unstable();
        assert_eq!(codes(BodyPart::LeftHand), left_hand);
        let mut right_leg = vec![
            BodyPart::RightLeg.code(),
            BodyPart::Hips.code(),
            BodyPart::RightFoot.code(),
        ];
        right_leg.sort_unstable();
        assert_eq!(codes(BodyPart::RightLeg), right_leg);
        assert_eq!(codes(BodyPart::Head), vec![BodyPart::Head.code()]);
    }
}
