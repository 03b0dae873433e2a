//! Opt-in repair of common LLM slips, each change reported.
//!
//! Repairs only what has one reading: case and spacing, synonyms of the 12 body parts, nodes that
//! edges use but the lists forgot, nodes filed in the wrong list, exact duplicates, motion
//! flags left out (set to true, as the reference code does), and `is_rel_static` on an edge that
//! is not continuous (set to false: what `hoipage optimize` does with it anyway). Anything else
//! stays an error.

use crate::body_part::{BodyPart, BodyPartKind, Side};
use crate::document::{PagDocument, split_node};
use crate::read::SourceMap;
use crate::report::{JsonPath, RepairAction};

/// Repairs `doc` in place and lists every change; paths refer to the file as read (via `map`).
pub fn repair(doc: &mut PagDocument, map: &SourceMap) -> Vec<RepairAction> {
    let mut actions = Vec::new();
    let mut act = |path: JsonPath, message: String| actions.push(RepairAction { path, message });
    let at = |list: &str, m: &[usize], i: usize| {
        JsonPath::root()
            .key(list)
            .index(m.get(i).copied().unwrap_or(i))
    };

    // States: spacing of names, person names in "person N" form, missing motion flags.
    for (i, s) in doc.object_states.iter_mut().enumerate() {
        let path = at("object states", &map.object_states, i);
        let name = collapse_spaces(&s.name);
        if name != s.name {
            act(
                path.key("name"),
                format!("{:?} → {:?} (spacing)", s.name, name),
            );
            s.name = name;
        }
        for (flag, value) in [
            ("is_translational", &mut s.is_translational),
            ("is_rotational", &mut s.is_rotational),
        ] {
            if value.is_none() {
                *value = Some(true);
                act(
                    path.key(flag),
                    "missing; set to true, as the reference code assumes".to_string(),
                );
            }
        }
    }
    for (i, s) in doc.human_states.iter_mut().enumerate() {
        let path = at("human states", &map.human_states, i);
        let name = normalize_person(&s.name);
        if name != s.name {
            act(
                path.key("name"),
                format!("{:?} → {:?} (case and spacing)", s.name, name),
            );
            s.name = name;
        }
    }
    let objects: Vec<String> = doc.object_states.iter().map(|s| s.name.clone()).collect();
    let people: Vec<String> = doc.human_states.iter().map(|s| s.name.clone()).collect();
    let fix = |node: &str| normalize_node(node, &objects, &people);

    // Node strings, wherever they are.
    for (list, m, nodes) in [
        (
            "object part nodes",
            &map.object_part_nodes,
            &mut doc.object_part_nodes,
        ),
        (
            "body part nodes",
            &map.body_part_nodes,
            &mut doc.body_part_nodes,
        ),
    ] {
        for (i, node) in nodes.iter_mut().enumerate() {
            if let Some((fixed, why)) = fix(node) {
                act(at(list, m, i), format!("{node:?} → {fixed:?} ({why})"));
                *node = fixed;
            }
        }
    }
    for (i, e) in doc.interaction_edges.iter_mut().enumerate() {
        for (k, node) in e.nodes.iter_mut().enumerate() {
            if let Some((fixed, why)) = fix(node) {
                act(
                    at("interaction edges", &map.interaction_edges, i)
                        .key("nodes")
                        .index(k),
                    format!("{node:?} → {fixed:?} ({why})"),
                );
                *node = fixed;
            }
        }
    }

    // Nodes in the wrong list move; exact duplicates go.
    let owner_in = |node: &str, names: &[String]| {
        split_node(node).is_some_and(|(o, _)| names.iter().any(|n| n == o))
    };
    let mut object_nodes: Vec<(String, JsonPath)> = Vec::new();
    let mut body_nodes: Vec<(String, JsonPath)> = Vec::new();
    for (i, node) in std::mem::take(&mut doc.object_part_nodes)
        .into_iter()
        .enumerate()
    {
        let path = at("object part nodes", &map.object_part_nodes, i);
        if owner_in(&node, &people) {
            act(
                path.clone(),
                format!("{node:?} moved to \"body part nodes\""),
            );
            body_nodes.push((node, path));
        } else {
            object_nodes.push((node, path));
        }
    }
    for (i, node) in std::mem::take(&mut doc.body_part_nodes)
        .into_iter()
        .enumerate()
    {
        let path = at("body part nodes", &map.body_part_nodes, i);
        if owner_in(&node, &objects) {
            act(
                path.clone(),
                format!("{node:?} moved to \"object part nodes\""),
            );
            object_nodes.push((node, path));
        } else {
            body_nodes.push((node, path));
        }
    }
    for (target, source) in [
        (&mut doc.object_part_nodes, object_nodes),
        (&mut doc.body_part_nodes, body_nodes),
    ] {
        for (node, path) in source {
            if target.contains(&node) {
                act(path, format!("duplicate of {node:?} removed"));
            } else {
                target.push(node);
            }
        }
    }

    // Endpoints that name a known owner and a valid part become nodes.
    let mut added = Vec::new();
    for (i, e) in doc.interaction_edges.iter().enumerate() {
        for (k, node) in e.nodes.iter().enumerate() {
            let Some((owner, part)) = split_node(node) else {
                continue;
            };
            let canonical = format!("{owner}, {part}");
            if doc.object_part_nodes.contains(&canonical)
                || doc.body_part_nodes.contains(&canonical)
                || added.iter().any(|(n, _)| *n == canonical)
            {
                continue;
            }
            let path = at("interaction edges", &map.interaction_edges, i)
                .key("nodes")
                .index(k);
            if objects.iter().any(|o| o == owner) {
                act(
                    path,
                    format!("{canonical:?} added to \"object part nodes\""),
                );
                added.push((canonical, true));
            } else if people.iter().any(|p| p == owner) && BodyPart::from_name(part).is_some() {
                act(path, format!("{canonical:?} added to \"body part nodes\""));
                added.push((canonical, false));
            }
        }
    }
    for (node, is_object) in added {
        if is_object {
            doc.object_part_nodes.push(node);
        } else {
            doc.body_part_nodes.push(node);
        }
    }

    // Exact duplicate edges (same two nodes in either order, same flags) go.
    let mut edges = Vec::new();
    for (i, e) in doc.interaction_edges.drain(..).enumerate() {
        let dup = edges.iter().any(|f: &crate::document::InteractionEdge| {
            f.is_continuous == e.is_continuous
                && f.is_rel_static == e.is_rel_static
                && same_endpoints(&f.nodes, &e.nodes)
        });
        if dup {
            act(
                at("interaction edges", &map.interaction_edges, i),
                "duplicate edge removed".to_string(),
            );
        } else {
            edges.push(e);
        }
    }
    doc.interaction_edges = edges;

    // Relative stillness without continuous contact: the paper defines the flag only for parts
    // in continuous contact, and holding them still over every frame drags the object along
    // with a body part that is still reaching for it.
    for (i, e) in doc.interaction_edges.iter_mut().enumerate() {
        if e.is_rel_static == Some(true) && e.is_continuous == Some(false) {
            e.is_rel_static = Some(false);
            act(
                at("interaction edges", &map.interaction_edges, i).key("is_rel_static"),
                "true → false: the edge is not continuous, and relative stillness is defined only for continuous contact (holding the parts still over every frame would drag the object with a hand still reaching for it)".to_string(),
            );
        }
    }
    actions
}

fn same_endpoints(a: &[String], b: &[String]) -> bool {
    a.len() == 2
        && b.len() == 2
        && ((a[0] == b[0] && a[1] == b[1]) || (a[0] == b[1] && a[1] == b[0]))
}

/// Collapses runs of white space into one space and trims.
pub fn collapse_spaces(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Whether two names differ only in case and spacing.
pub fn same_name(a: &str, b: &str) -> bool {
    normalised_name(a) == normalised_name(b)
}

/// The form [`same_name`] compares: spaces collapsed, lower case.
pub fn normalised_name(a: &str) -> String {
    collapse_spaces(a).to_lowercase()
}

/// `"Person  1"`, `"person1"` → `"person 1"`; other names are only lower-cased and collapsed.
pub fn normalize_person(name: &str) -> String {
    let lower = collapse_spaces(name).to_lowercase();
    if let Some(rest) = lower.strip_prefix("person")
        && let Ok(n) = rest.trim().parse::<u32>()
    {
        return format!("person {n}");
    }
    lower
}

/// The canonical form of a node string, with the reason, when it differs from `node`.
fn normalize_node(
    node: &str,
    objects: &[String],
    people: &[String],
) -> Option<(String, &'static str)> {
    let (owner, part) = split_node(node)?;
    let (owner_fixed, owner_is_person) =
        if let Some(o) = objects.iter().find(|o| same_name(o, owner)) {
            (o.clone(), false)
        } else {
            let p = normalize_person(owner);
            match people.iter().find(|q| **q == p) {
                Some(q) => (q.clone(), true),
                None => (owner.to_string(), false),
            }
        };
    let part_spaced = collapse_spaces(part).to_lowercase();
    let (part_fixed, why) = if owner_is_person {
        match BodyPart::from_name(&part_spaced) {
            Some(bp) => (bp.name().to_string(), "case and spacing"),
            None => match body_part_synonym(part) {
                Some(bp) => (bp.name().to_string(), "body-part synonym"),
                None => (part_spaced, "case and spacing"),
            },
        }
    } else {
        (part_spaced, "case and spacing")
    };
    let fixed = format!("{owner_fixed}, {part_fixed}");
    (fixed != node).then_some((fixed, why))
}

/// Maps a loose body-part name ("Left palm", "pelvis", "right_forearm") onto the vocabulary.
///
/// Returns `None` when there is no single reading, e.g. "hand" without a side.
pub fn body_part_synonym(name: &str) -> Option<BodyPart> {
    let cleaned: String = name
        .to_lowercase()
        .chars()
        .map(|c| {
            if c == '-' || c == '_' || c == '.' {
                ' '
            } else {
                c
            }
        })
        .collect();
    let mut words: Vec<String> = cleaned.split_whitespace().map(str::to_string).collect();
    // Glued sides: "lefthand", "righthand".
    if words.len() == 1 {
        for (prefix, side) in [("left", "left"), ("right", "right")] {
            if let Some(rest) = words[0].strip_prefix(prefix)
                && !rest.is_empty()
            {
                words = vec![side.to_string(), rest.to_string()];
                break;
            }
        }
    }
    let mut side = None;
    words.retain(|w| match w.as_str() {
        "left" | "l" => {
            side = Some(Side::Left);
            false
        }
        "right" | "r" => {
            side = Some(Side::Right);
            false
        }
        "the" | "of" | "person's" | "his" | "her" | "their" => false,
        _ => true,
    });
    let phrase = words.join(" ");
    let kind = kind_synonym(&phrase)?;
    if kind.is_sided() && side.is_none() {
        return None;
    }
    Some(BodyPart::from_kind(kind, side))
}

fn kind_synonym(phrase: &str) -> Option<BodyPartKind> {
    use BodyPartKind::*;
    let table: [(BodyPartKind, &[&str]); 7] = [
        (
            Hand,
            &[
                "hand",
                "hands",
                "palm",
                "palms",
                "finger",
                "fingers",
                "fist",
                "wrist",
                "thumb",
                "fingertips",
            ],
        ),
        (
            Arm,
            &[
                "arm",
                "arms",
                "forearm",
                "upper arm",
                "lower arm",
                "elbow",
                "bicep",
                "biceps",
            ],
        ),
        (Shoulder, &["shoulder", "shoulders"]),
        (
            Leg,
            &[
                "leg",
                "legs",
                "thigh",
                "knee",
                "shin",
                "calf",
                "lower leg",
                "upper leg",
            ],
        ),
        (
            Foot,
            &[
                "foot", "feet", "ankle", "toe", "toes", "heel", "sole", "shoe",
            ],
        ),
        (Head, &["head", "face", "forehead", "chin", "neck", "mouth"]),
        (
            Hips,
            &[
                "hips", "hip", "pelvis", "buttocks", "butt", "bottom", "waist", "glutes", "seat",
            ],
        ),
    ];
    table
        .iter()
        .find(|(_, names)| names.contains(&phrase))
        .map(|(k, _)| *k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synonyms_map_to_the_vocabulary() {
        let cases = [
            ("left palm", Some(BodyPart::LeftHand)),
            ("Right Forearm", Some(BodyPart::RightArm)),
            ("pelvis", Some(BodyPart::Hips)),
            ("right_hand", Some(BodyPart::RightHand)),
            ("lefthand", Some(BodyPart::LeftHand)),
            ("left knee", Some(BodyPart::LeftLeg)),
            ("neck", Some(BodyPart::Head)),
            ("hand", None),
            ("tail", None),
        ];
        for (name, want) in cases {
            assert_eq!(body_part_synonym(name), want, "{name}");
        }
    }

    #[test]
    fn person_names_normalise() {
        assert_eq!(normalize_person(" Person  2 "), "person 2");
        assert_eq!(normalize_person("person1"), "person 1");
        assert_eq!(normalize_person("Alice"), "alice");
    }
}
