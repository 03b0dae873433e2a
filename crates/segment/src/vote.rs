//! Voting part masks onto sampled surface points, as the reference does (§4): a point gets one
//! vote per (part, view) whose mask covers a pixel that sees it; votes are smoothed over each
//! point's 16 nearest neighbours (inverse-distance weights, the point itself excluded); the label
//! is the part with the most votes. Points without votes take the label of the nearest labelled
//! point within the threshold, and otherwise stay unlabeled.

use crate::UNLABELED;
use geom::KdTree;
use glam::DVec3;
use serde::Serialize;

/// Neighbours used to smooth the votes.
pub const SMOOTHING_NEIGHBOURS: usize = 16;
/// A view's mask is ignored when it covers more than this fraction of the silhouette (and
/// swallows the other parts' masks, see [`vote`]).
pub const MAX_SILHOUETTE_COVER: f64 = 0.9;

/// The matching threshold: 1.5 × the largest nearest-neighbour spacing of the points, at most
/// 0.07 (mesh units; metres for most assets).
pub fn nn_threshold(points: &[DVec3]) -> f64 {
    let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
    let spacing = points
        .iter()
        .filter_map(|p| tree.k_nearest(&p.to_array(), 2).get(1).map(|n| n.1.sqrt()))
        .fold(0.0, f64::max);
    (1.5 * spacing).min(0.07)
}

/// What voting did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VoteReport {
    /// Per part: the views whose mask was used.
    pub views_used: Vec<Vec<usize>>,
    /// Per part: the views ignored because the mask covered > 90 % of the silhouette.
    pub views_rejected: Vec<Vec<usize>>,
    /// Points labelled by votes.
    pub voted: usize,
    /// Points labelled by their nearest labelled neighbour.
    pub filled: usize,
    /// Points left unlabeled.
    pub unlabeled: usize,
}

/// Whether part `p`'s mask in view `v` holds most of the other parts' mask pixels there: then it
/// is the whole object (a detector's usual mistake), not the part. The reference drops every mask
/// covering > 90 % of the silhouette, which also drops a large part that really fills the view
/// (a suitcase's main compartment); a mask that leaves the other parts out is kept.
fn swallows_other_parts(
    masks: &[Vec<Option<Vec<bool>>>],
    p: usize,
    v: usize,
    mask: &[bool],
) -> bool {
    let mut others = 0usize;
    let mut inside = 0usize;
    for (q, per_view) in masks.iter().enumerate() {
        if q == p {
            continue;
        }
        if let Some(Some(m)) = per_view.get(v) {
            for (i, &b) in m.iter().enumerate() {
                if b {
                    others += 1;
                    inside += usize::from(mask[i]);
                }
            }
        }
    }
    // no other part seen in this view: nothing tells the two apart, so keep the reference's rule
    others == 0 || inside * 2 >= others
}

/// Labels of `points` (`UNLABELED` or a part index) from `masks[part][view]` (row-major, `None`
/// for no detection) over the views' visible-point maps `visible[view]` (see
/// [`crate::visible_points`]).
pub fn vote(
    points: &[DVec3],
    visible: &[Vec<i32>],
    masks: &[Vec<Option<Vec<bool>>>],
    threshold: f64,
) -> (Vec<i32>, VoteReport) {
    let n = points.len();
    let parts = masks.len();
    let mut counts = vec![0.0f64; n * parts];
    let mut report = VoteReport {
        views_used: vec![Vec::new(); parts],
        views_rejected: vec![Vec::new(); parts],
        voted: 0,
        filled: 0,
        unlabeled: 0,
    };
    let mut hit = vec![false; n];
    for (p, per_view) in masks.iter().enumerate() {
        for (v, mask) in per_view.iter().enumerate() {
            let Some(mask) = mask else { continue };
            let map = &visible[v];
            let silhouette = map.iter().filter(|&&i| i != -1).count();
            let covered: Vec<usize> = (0..map.len())
                .filter(|&i| mask[i] && map[i] != -1)
                .collect();
            if silhouette > 0
                && covered.len() as f64 > MAX_SILHOUETTE_COVER * silhouette as f64
                && swallows_other_parts(masks, p, v, mask)
            {
                report.views_rejected[p].push(v);
                continue;
            }
            report.views_used[p].push(v);
            hit.iter_mut().for_each(|h| *h = false);
            for i in covered {
                if map[i] >= 0 {
                    hit[map[i] as usize] = true;
                }
            }
            for (j, &h) in hit.iter().enumerate() {
                if h {
                    counts[j * parts + p] += 1.0;
                }
            }
        }
    }
    let tree = KdTree::new(&points.iter().map(|p| p.to_array()).collect::<Vec<_>>());
    let mut labels = vec![UNLABELED; n];
    for (i, p) in points.iter().enumerate() {
        let near = tree.k_nearest(&p.to_array(), SMOOTHING_NEIGHBOURS + 1);
        let neighbours: Vec<(usize, f64)> = near
            .into_iter()
            .filter(|&(j, _)| j != i)
            .take(SMOOTHING_NEIGHBOURS)
            .map(|(j, d2)| (j, 1.0 / (d2.sqrt() + 1e-6)))
            .collect();
        let total: f64 = neighbours.iter().map(|n| n.1).sum();
        let mut best = (0.0, UNLABELED);
        for part in 0..parts {
            let v: f64 = neighbours
                .iter()
                .map(|&(j, w)| w * counts[j * parts + part])
                .sum::<f64>()
                / total.max(1e-300);
            if v > best.0 {
                best = (v, part as i32);
            }
        }
        labels[i] = best.1;
    }
    report.voted = labels.iter().filter(|&&l| l != UNLABELED).count();
    let labelled: Vec<usize> = (0..n).filter(|&i| labels[i] != UNLABELED).collect();
    let labelled_tree = KdTree::new(
        &labelled
            .iter()
            .map(|&i| points[i].to_array())
            .collect::<Vec<_>>(),
    );
    let fill: Vec<(usize, i32)> = (0..n)
        .filter(|&i| labels[i] == UNLABELED)
        .filter_map(|i| {
            let (k, d2) = labelled_tree.nearest(&points[i].to_array())?;
            (d2.sqrt() <= threshold).then(|| (i, labels[labelled[k]]))
        })
        .collect();
    report.filled = fill.len();
    for (i, l) in fill {
        labels[i] = l;
    }
    report.unlabeled = labels.iter().filter(|&&l| l == UNLABELED).count();
    (labels, report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A line of points, each seen by one pixel of one view.
    #[test]
    fn votes_count_views_not_pixels_and_smoothing_uses_neighbours() {
        let points: Vec<DVec3> = (0..40)
            .map(|i| DVec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        // view 0 sees every point twice (2 pixels each); view 1 sees points 0..30 only
        let map0: Vec<i32> = (0..80).map(|i| i / 2).collect();
        let map1: Vec<i32> = (0..80).map(|i| if i < 30 { i } else { -1 }).collect();
        // part 0 masks points 0..20 in both views, part 1 masks points 20..40 in view 0
        let m0: Vec<bool> = (0..80).map(|i| i < 40).collect();
        let m1v1: Vec<bool> = (0..80).map(|i| i < 20).collect();
        let m1: Vec<bool> = (0..80).map(|i| i >= 40).collect();
        let masks = vec![vec![Some(m0), Some(m1v1)], vec![Some(m1), None]];
        let (labels, report) = vote(&points, &[map0, map1], &masks, 0.015);
        assert_eq!(report.views_used, vec![vec![0, 1], vec![0]]);
        // two views vote for part 0, one for part 1: near the border part 0 wins a few more
        // points (votes count views, as in the reference), far from it each side keeps its own
        for (i, &l) in labels.iter().enumerate() {
            if i < 20 {
                assert_eq!(l, 0, "point {i}");
            } else if i >= 28 {
                assert_eq!(l, 1, "point {i}");
            }
        }
        assert_eq!(
            labels[20], 0,
            "the border moves towards the part with fewer views"
        );
        assert_eq!(report.unlabeled, 0);
    }

    #[test]
    fn masks_covering_the_silhouette_are_ignored_and_unseen_far_points_stay_unlabeled() {
        let mut points: Vec<DVec3> = (0..20)
            .map(|i| DVec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        // a second cluster far away that no view sees
        points.extend((0..20).map(|i| DVec3::new(5.0 + i as f64 * 0.01, 0.0, 0.0)));
        let map: Vec<i32> = (0..20).collect();
        let everything = vec![true; 20];
        let half: Vec<bool> = (0..20).map(|i| i < 10).collect();
        let masks = vec![vec![Some(everything)], vec![Some(half)]];
        let (labels, report) = vote(&points, &[map], &masks, 0.015);
        assert_eq!(report.views_rejected[0], vec![0]);
        assert!(labels[..9].iter().all(|&l| l == 1), "{labels:?}");
        assert!(labels[20..].iter().all(|&l| l == UNLABELED), "{labels:?}");
        // points 10.. have no votes; those within the threshold of a labelled point are filled
        assert!(report.unlabeled >= 20);
    }

    #[test]
    fn the_threshold_follows_the_spacing_and_is_capped() {
        let pts: Vec<DVec3> = (0..10)
            .map(|i| DVec3::new(i as f64 * 0.02, 0.0, 0.0))
            .collect();
        assert!((nn_threshold(&pts) - 0.03).abs() < 1e-12);
        let sparse: Vec<DVec3> = (0..10).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
        assert_eq!(nn_threshold(&sparse), 0.07);
    }
}
