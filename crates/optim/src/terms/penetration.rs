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

/// Per (person, object): the person's vertices that grip one of the object's parts on a
/// continuous edge. A tracked hand is open (GVHMR and most captures do not close the fingers),
/// so where the PAG says a hand holds a handle it passes through it in the truth itself; pushing
/// the handle out of the palm would move the object off the hand it is in. These vertices add no
/// depth and no push but stay in the pair's count, so the rest of the body (a leg swinging
/// through a carried suitcase) pushes as hard as it did.
fn gripping_vertices(ctx: &Context) -> Vec<(usize, usize, Vec<bool>)> {
    let mut out: Vec<(usize, usize, Vec<bool>)> = Vec::new();
    for g in contact_groups(ctx) {
        let ContactQuery::Body {
            human,
            vertices,
            reduction: BodyReduction::Centroid,
        } = &g.query
        else {
            continue;
        };
        if !g.is_continuous {
            continue;
        }
        let n = ctx.problem.humans[*human].vertex_count;
        let i = match out.iter().position(|e| e.0 == *human && e.1 == g.object) {
            Some(i) => i,
            None => {
                out.push((*human, g.object, vec![false; n]));
                out.len() - 1
            }
        };
        for &v in vertices {
            if let Some(m) = out[i].2.get_mut(v as usize) {
                *m = true;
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
        let gripping = gripping_vertices(ctx);
        let mut pairs: Vec<PenetratingPair> = Vec::new();
        for (hi, h) in problem.humans.iter().enumerate() {
            for (o, obj) in problem.objects.iter().enumerate() {
                let skip = gripping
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
                                let gripped = skip.is_some_and(|s| s[v as usize]);
                                let y = verts[v as usize];
                                let (s, g) =
                                    obj.sdf.sample_with_gradient_in(pose.apply_inverse(y), mode);
                                if s < 0.0 {
                                    if gripped {
                                        // Counted, as the reference counts it, but no depth
                                        // and no push.
                                        pair.hits.push((t, y, DVec3::ZERO));
                                    } else {
                                        pair.depth -= s;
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
    use pag::BodyPart;

    /// The term by brute force: every vertex of every frame; `skip`'s vertices count inside
    /// object 0 but add no depth.
    fn brute(problem: &crate::problem::Problem, poses: &crate::state::Poses, skip: &[u32]) -> f64 {
        let mode = ObjectiveSettings::default().sdf_outside;
        let mut pairs = Vec::new();
        for (o, obj) in problem.objects.iter().enumerate() {
            let (mut depth, mut count) = (0.0, 0usize);
            for (t, pose) in poses[o].iter().enumerate() {
                for (v, y) in problem.humans[0].frame(t).iter().enumerate() {
                    let skipped = o == 0 && skip.contains(&(v as u32));
                    let s = obj
                        .sdf
                        .sample_with_gradient_in(pose.apply_inverse(*y), mode)
                        .0;
                    if s < 0.0 {
                        if !skipped {
                            depth -= s;
                        }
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
            ..ObjectiveSettings::default()
        };
        let surfaces = ObjectiveSettings {
            grip_ratio: 0.0,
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
}
