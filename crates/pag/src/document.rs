//! The PAG as the LLM writes it: the paper's JSON schema with its spaced keys, kept verbatim.
//!
//! A [`PagDocument`] holds exactly what the file says (node strings such as `"suitcase, handle"`),
//! so that it can be reported on with JSON paths and written back unchanged. Resolve it into a
//! checked [`crate::Pag`] with [`crate::validate`].

use serde::{Deserialize, Serialize};

/// A part affordance graph in the paper's on-disk schema (HOI-PAGE §3.1 and its appendix prompt).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PagDocument {
    /// Object-part nodes, each `"<object>, <part>"`.
    #[serde(rename = "object part nodes")]
    pub object_part_nodes: Vec<String>,
    /// Body-part nodes, each `"<person>, <body part>"` with a part from the 12-name vocabulary.
    #[serde(rename = "body part nodes")]
    pub body_part_nodes: Vec<String>,
    /// Contact edges between an object part and a body part or another object's part.
    #[serde(rename = "interaction edges")]
    pub interaction_edges: Vec<InteractionEdge>,
    /// The long video prompt that describes the planned interaction for video diffusion.
    pub interaction: String,
    /// One entry per object: the object's virtual parent node with its motion flags.
    #[serde(rename = "object states")]
    pub object_states: Vec<ObjectState>,
    /// One entry per person: the person's virtual parent node.
    #[serde(rename = "human states")]
    pub human_states: Vec<HumanState>,
}

/// One contact edge as written: two node strings and the two contact flags.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct InteractionEdge {
    /// The two endpoint node strings, in the order the LLM wrote them.
    pub nodes: Vec<String>,
    /// True when the two parts keep still relative to each other while in contact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub is_rel_static: Option<bool>,
    /// True when the two parts touch throughout the interaction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub is_continuous: Option<bool>,
}

/// An object's state: its name and whether it moves as a whole.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectState {
    /// The object's name; it must equal the name of an object in the bundle.
    pub name: String,
    /// True when the object translates as a whole during the interaction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub is_translational: Option<bool>,
    /// True when the object rotates as a whole during the interaction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub is_rotational: Option<bool>,
    /// A short description that identifies the object in the video.
    pub description: String,
}

/// A person's state: name (`"person 1"`, …) and a short description.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct HumanState {
    /// The person's name as used in body-part nodes.
    pub name: String,
    /// A short description that identifies the person in the video.
    pub description: String,
}

impl PagDocument {
    /// Writes the document in the paper's schema, pretty-printed, keys in the paper's order.
    pub fn to_json_string(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a PAG document always serialises");
        s.push('\n');
        s
    }
}

/// Splits a node string `"<owner>, <part>"` into its two trimmed fields.
///
/// Returns `None` unless there are exactly two non-empty fields, as the reference requires.
pub fn split_node(node: &str) -> Option<(&str, &str)> {
    let mut fields = node.split(',');
    let owner = fields.next()?.trim();
    let part = fields.next()?.trim();
    if fields.next().is_some() || owner.is_empty() || part.is_empty() {
        return None;
    }
    Some((owner, part))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_node_requires_two_fields() {
        assert_eq!(
            split_node(" suitcase ,  handle "),
            Some(("suitcase", "handle"))
        );
        assert_eq!(split_node("suitcase"), None);
        assert_eq!(split_node("a, b, c"), None);
        assert_eq!(split_node("a, "), None);
        assert_eq!(split_node(", b"), None);
    }
}
