//! Part labels from the names a mesh already carries (OBJ `o`/`g` groups, glTF node or mesh
//! names), matched to the PAG's part names without regard to case, spaces, `_` or `-`.

use crate::UNLABELED;
use geom::{SurfaceSample, TriMesh};
use serde::Serialize;

/// How one PAG part was matched.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NameMatch {
    /// The PAG part name.
    pub part: String,
    /// The mesh groups that carry it (none: the part stays without points).
    pub groups: Vec<String>,
}

fn normalised(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_whitespace() && *c != '_' && *c != '-')
        .flat_map(char::to_lowercase)
        .collect()
}

/// Labels of `samples` (part index or `UNLABELED`) from the mesh's group names; also which
/// groups each part took, and the groups that match no part.
pub fn labels_from_names(
    mesh: &TriMesh,
    parts: &[String],
    samples: &[SurfaceSample],
) -> (Vec<i32>, Vec<NameMatch>, Vec<String>) {
    let group_part: Vec<i32> = mesh
        .group_names
        .iter()
        .map(|g| {
            parts
                .iter()
                .position(|p| normalised(p) == normalised(g))
                .map_or(UNLABELED, |i| i as i32)
        })
        .collect();
    let labels = samples
        .iter()
        .map(|s| {
            mesh.face_groups
                .get(s.triangle as usize)
                .and_then(|&g| group_part.get(g as usize).copied())
                .unwrap_or(UNLABELED)
        })
        .collect();
    let matches = parts
        .iter()
        .enumerate()
        .map(|(i, p)| NameMatch {
            part: p.clone(),
            groups: mesh
                .group_names
                .iter()
                .zip(&group_part)
                .filter(|(_, gp)| **gp == i as i32)
                .map(|(g, _)| g.clone())
                .collect(),
        })
        .collect();
    let unmatched = mesh
        .group_names
        .iter()
        .zip(&group_part)
        .filter(|(_, gp)| **gp == UNLABELED)
        .map(|(g, _)| g.clone())
        .collect();
    (labels, matches, unmatched)
}
