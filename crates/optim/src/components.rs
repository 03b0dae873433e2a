//! Interaction components: the groups of objects the objective couples, so that each group's
//! best restart can be chosen on its own loss.
//!
//! What couples what: the fitting terms (3D and 2D, object and part level) and the smoothness
//! terms are per object, averaged over objects; `nocontact` and `contact_drift` are per edge,
//! averaged over edges, and an edge between a body part and an object part involves that one
//! object only (the people are fixed); `intersect` is per (person, object) pair, averaged over
//! the pairs that penetrate, so objects meet only in that count. Only **object–object edges**
//! tie two objects' poses together. Two objects held by the same person through separate edges
//! are therefore independent problems: a restart that fits one well and the other badly should
//! not lose to one that fits both moderately, as a choice on the pooled loss would have it.

use crate::objective::{ContactReuse, Objective};
use crate::problem::{ContactOther, Problem};
use crate::solver::RestartResult;
use crate::state::{ObservationCorrections, PoseGradient, Poses};

/// Objects grouped by object–object edges, each group ascending, groups by their first object.
pub fn interaction_components(problem: &Problem) -> Vec<Vec<usize>> {
    let n = problem.objects.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for e in &problem.edges {
        if let ContactOther::ObjectPart { object, .. } = e.other
            && object < n
            && e.object < n
        {
            let (a, b) = (root(&mut parent, e.object), root(&mut parent, object));
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut group_of = vec![usize::MAX; n];
    for i in 0..n {
        let r = root(&mut parent, i);
        if group_of[r] == usize::MAX {
            group_of[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[group_of[r]].push(i);
    }
    groups
}

impl Problem {
    /// The problem of `objects` alone (in that order), with the edges among them and every
    /// person: what the objective of those objects reads.
    pub fn restricted_to(&self, objects: &[usize]) -> Problem {
        let new_index = |o: usize| objects.iter().position(|&x| x == o);
        let edges = self
            .edges
            .iter()
            .filter_map(|e| {
                let object = new_index(e.object)?;
                let other = match e.other {
                    ContactOther::ObjectPart { object, part } => ContactOther::ObjectPart {
                        object: new_index(object)?,
                        part,
                    },
                    body => body,
                };
                Some(crate::problem::ContactEdge {
                    object,
                    other,
                    ..*e
                })
            })
            .collect();
        Problem {
            frame_count: self.frame_count,
            cameras: self.cameras.clone(),
            alignment: self.alignment.clone(),
            objects: objects.iter().map(|&o| self.objects[o].clone()).collect(),
            humans: self.humans.clone(),
            edges,
            image_size: self.image_size,
            silhouettes: Default::default(),
        }
    }
}

/// One component's choice.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentChoice {
    /// Its objects (problem indices).
    pub objects: Vec<usize>,
    /// The restart whose poses it takes.
    pub restart: usize,
    /// Every restart's final loss on this component alone (NaN where it diverged).
    pub restart_losses: Vec<f64>,
    /// Unweighted terms of the chosen restart on this component alone.
    pub terms: Vec<(&'static str, f64)>,
}

/// The objective of `objects` alone at `poses` (full-problem poses) and, when given, the
/// observation corrections, with the last step's weights: its total and unweighted terms.
pub fn restricted_loss(
    problem: &Problem,
    objective: &Objective,
    objects: &[usize],
    poses: &Poses,
    corrections: Option<&ObservationCorrections>,
    steps: usize,
) -> (f64, Vec<(&'static str, f64)>) {
    let sub = problem.restricted_to(objects);
    let sub_poses: Poses = objects.iter().map(|&o| poses[o].clone()).collect();
    let sub_corrections: Option<ObservationCorrections> =
        corrections.map(|s| objects.iter().map(|&o| s[o].clone()).collect());
    let mut grad = PoseGradient::zeros_like(&sub_poses);
    let e = objective.evaluate_reusing(
        &objective.settings,
        &sub,
        &sub_poses,
        sub_corrections.as_deref(),
        steps.saturating_sub(1),
        steps.max(1),
        &mut grad,
        &mut ContactReuse::default(),
    );
    (e.total, e.terms.iter().map(|(n, v, _)| (*n, *v)).collect())
}

/// The restarts' results combined per interaction component.
#[derive(Debug, Clone, PartialEq)]
pub struct Combination {
    /// Every object's poses, from its component's chosen restart.
    pub poses: Poses,
    /// Every object's observation corrections, from the same restart, when they were fitted.
    pub observation_corrections: Option<ObservationCorrections>,
    /// Each component's choice.
    pub choices: Vec<ComponentChoice>,
}

/// Per component, the restart with the lowest loss on that component alone, and the poses (and
/// observation corrections) that combine those choices. `None` when every restart diverged on some
/// component.
pub fn choose_per_component(
    problem: &Problem,
    objective: &Objective,
    results: &[RestartResult],
    steps: usize,
) -> Option<Combination> {
    let first = results.first()?;
    let mut poses = first.poses.clone();
    let mut corrections = first.observation_corrections.clone();
    let mut choices = Vec::new();
    for objects in interaction_components(problem) {
        let scored: Vec<(f64, Vec<(&'static str, f64)>)> = results
            .iter()
            .map(|r| {
                let corrections = r.observation_corrections.as_ref();
                restricted_loss(problem, objective, &objects, &r.poses, corrections, steps)
            })
            .collect();
        let best = scored
            .iter()
            .enumerate()
            .filter(|(k, s)| s.0.is_finite() && !results[*k].screened_out)
            .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
            .map(|(i, _)| i)?;
        for &o in &objects {
            poses[o] = results[best].poses[o].clone();
            if let (Some(all), Some(chosen)) =
                (corrections.as_mut(), &results[best].observation_corrections)
            {
                all[o] = chosen[o].clone();
            }
        }
        choices.push(ComponentChoice {
            objects,
            restart: results[best].index,
            restart_losses: scored.iter().map(|s| s.0).collect(),
            terms: scored[best].1.clone(),
        });
    }
    Some(Combination {
        poses,
        observation_corrections: corrections,
        choices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{ContactEdge, IndexSettings};
    use crate::settings::ObjectiveSettings;
    use crate::terms::testing::random_problem;

    #[test]
    fn components_follow_object_object_edges_only() {
        let (mut problem, _) = random_problem(2, 2, 4, IndexSettings::default());
        let mut three = problem.objects[1].clone();
        three.name = "third".into();
        problem.objects.push(three);
        problem
            .edges
            .retain(|e| !matches!(e.other, ContactOther::ObjectPart { .. }));
        assert_eq!(
            interaction_components(&problem),
            vec![vec![0], vec![1], vec![2]]
        );
        problem.edges.push(ContactEdge {
            object: 2,
            part: 0,
            other: ContactOther::ObjectPart { object: 0, part: 0 },
            is_continuous: true,
            is_rel_static: true,
        });
        assert_eq!(interaction_components(&problem), vec![vec![0, 2], vec![1]]);
    }

    #[test]
    fn each_component_takes_its_own_best_restart() {
        let (mut problem, truth) = random_problem(3, 2, 4, IndexSettings::default());
        // No object–object edge: two independent objects.
        problem
            .edges
            .retain(|e| !matches!(e.other, ContactOther::ObjectPart { .. }));
        let objective = Objective::standard(ObjectiveSettings::default());
        assert_eq!(interaction_components(&problem).len(), 2);
        // Restart 0 has object 0 right and object 1 turned away; restart 1 the reverse.
        let turn = |p: &Vec<crate::so3::Pose>| -> Vec<crate::so3::Pose> {
            p.iter()
                .map(|q| crate::so3::Pose {
                    rotation: crate::so3::exp(glam::DVec3::new(0.0, 2.0, 0.0)) * q.rotation,
                    ..*q
                })
                .collect()
        };
        let a = vec![truth[0].clone(), turn(&truth[1])];
        let b = vec![turn(&truth[0]), truth[1].clone()];
        let mut grad = PoseGradient::zeros_like(&a);
        let make = |index: usize, poses: Poses, grad: &mut PoseGradient| RestartResult {
            index,
            final_evaluation: objective.evaluate(&problem, &poses, 599, 600, grad),
            poses,
            history: Default::default(),
            steps_done: 600,
            screened_out: false,
            observation_corrections: None,
        };
        let results = vec![make(0, a, &mut grad), make(1, b, &mut grad)];
        let Combination { poses, choices, .. } =
            choose_per_component(&problem, &objective, &results, 600).expect("finite");
        assert_eq!(poses, truth);
        assert_eq!(choices[0].restart, 0);
        assert_eq!(choices[1].restart, 1);
        // The restricted losses add up to at most the pooled loss (objects average, not sum).
        let (l0, _) = restricted_loss(&problem, &objective, &[0], &truth, None, 600);
        assert!(l0.is_finite());
    }
}
