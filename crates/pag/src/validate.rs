//! Semantic checks of a [`PagDocument`], all reported at once, and resolution into a [`Pag`].

use crate::body_part::BodyPart;
use crate::document::{PagDocument, split_node};
use crate::graph::{
    BodyPartRef, ContactTarget, ObjectPartRef, Pag, PagObject, PagPerson, PartContactEdge,
};
use crate::read::SourceMap;
use crate::repair::body_part_synonym;
use crate::report::{Code, Diagnostic, JsonPath, error_count};
use std::collections::HashMap;

/// The paper's limit on the length of the video prompt, in words.
pub const MAX_INTERACTION_WORDS: usize = 150;

/// Checks `doc` and, when it has no errors, resolves it into a [`Pag`].
///
/// `map` gives each list item's index in the file, for the JSON paths of diagnostics.
pub fn validate(doc: &PagDocument, map: &SourceMap) -> (Option<Pag>, Vec<Diagnostic>) {
    let mut v = Validator {
        doc,
        map,
        diags: Vec::new(),
    };
    let pag = v.run();
    let diags = v.diags;
    let pag = if error_count(&diags) == 0 {
        Some(pag)
    } else {
        None
    };
    (pag, diags)
}

struct Validator<'a> {
    doc: &'a PagDocument,
    map: &'a SourceMap,
    diags: Vec<Diagnostic>,
}

#[derive(Clone, Copy)]
enum NodeRef {
    Object(ObjectPartRef),
    Body(BodyPartRef),
}

fn root() -> JsonPath {
    JsonPath::root()
}

fn at(list: &str, map: &[usize], i: usize) -> JsonPath {
    root().key(list).index(map.get(i).copied().unwrap_or(i))
}

impl Validator<'_> {
    fn err(&mut self, code: Code, path: JsonPath, msg: String) {
        self.diags.push(Diagnostic::error(code, path, msg));
    }
    fn warn(&mut self, code: Code, path: JsonPath, msg: String) {
        self.diags.push(Diagnostic::warning(code, path, msg));
    }

    fn run(&mut self) -> Pag {
        let doc = self.doc;
        let mut objects: Vec<PagObject> = Vec::new();
        let mut names: HashMap<String, String> = HashMap::new();
        for (i, s) in doc.object_states.iter().enumerate() {
            let path = at("object states", &self.map.object_states, i);
            if s.name.trim().is_empty() {
                self.err(
                    Code::EmptyName,
                    path.key("name"),
                    "the object name is empty".into(),
                );
                continue;
            }
            if let Some(first) = names.get(&s.name) {
                self.err(
                    Code::DuplicateName,
                    path.key("name"),
                    format!("\"{}\" is already the name of {first}", s.name),
                );
                continue;
            }
            names.insert(s.name.clone(), format!("the object at {path}"));
            for (flag, value) in [
                ("is_translational", s.is_translational),
                ("is_rotational", s.is_rotational),
            ] {
                if value.is_none() {
                    self.err(
                        Code::MissingKey,
                        path.key(flag),
                        format!("the key \"{flag}\" is missing; expected true or false (the reference code assumes true; --repair does the same)"),
                    );
                }
            }
            objects.push(PagObject {
                name: s.name.clone(),
                is_translational: s.is_translational.unwrap_or(true),
                is_rotational: s.is_rotational.unwrap_or(true),
                description: s.description.clone(),
                parts: Vec::new(),
            });
        }
        let mut people: Vec<PagPerson> = Vec::new();
        for (i, s) in doc.human_states.iter().enumerate() {
            let path = at("human states", &self.map.human_states, i);
            if s.name.trim().is_empty() {
                self.err(
                    Code::EmptyName,
                    path.key("name"),
                    "the person name is empty".into(),
                );
                continue;
            }
            if let Some(first) = names.get(&s.name) {
                self.err(
                    Code::DuplicateName,
                    path.key("name"),
                    format!("\"{}\" is already the name of {first}", s.name),
                );
                continue;
            }
            names.insert(s.name.clone(), format!("the person at {path}"));
            people.push(PagPerson {
                name: s.name.clone(),
                description: s.description.clone(),
                body_parts: Vec::new(),
            });
        }
        let words = doc.interaction.split_whitespace().count();
        if words == 0 {
            self.warn(
                Code::InteractionLength,
                root().key("interaction"),
                "the video prompt is empty".into(),
            );
        } else if words > MAX_INTERACTION_WORDS {
            self.warn(
                Code::InteractionLength,
                root().key("interaction"),
                format!("the video prompt has {words} words; the paper asks for at most {MAX_INTERACTION_WORDS}"),
            );
        }

        // Nodes. Names for "did you mean" are normalised once, not once per unknown owner.
        let known_objects = KnownNames::new(doc.object_states.iter().map(|s| s.name.as_str()));
        let known_people = KnownNames::new(doc.human_states.iter().map(|s| s.name.as_str()));
        let mut nodes: HashMap<(String, String), NodeRef> = HashMap::new();
        for (i, node) in doc.object_part_nodes.iter().enumerate() {
            let path = at("object part nodes", &self.map.object_part_nodes, i);
            let Some((owner, part)) = self.split(node, &path) else {
                continue;
            };
            let key = (owner.to_string(), part.to_string());
            if nodes.contains_key(&key) {
                self.warn(
                    Code::DuplicateNode,
                    path,
                    format!("\"{owner}, {part}\" is listed twice"),
                );
                continue;
            }
            if let Some(o) = objects.iter().position(|o| o.name == owner) {
                objects[o].parts.push(part.to_string());
                let part_index = objects[o].parts.len() - 1;
                nodes.insert(
                    key,
                    NodeRef::Object(ObjectPartRef {
                        object: o,
                        part: part_index,
                    }),
                );
            } else if people.iter().any(|p| p.name == owner) {
                self.err(
                    Code::NodeInWrongList,
                    path,
                    format!("\"{owner}\" is a person; its parts belong in \"body part nodes\""),
                );
            } else {
                self.err(
                    Code::UnknownObject,
                    path,
                    unknown_owner_message(owner, "object", "object states", &known_objects),
                );
            }
        }
        for (i, node) in doc.body_part_nodes.iter().enumerate() {
            let path = at("body part nodes", &self.map.body_part_nodes, i);
            let Some((owner, part)) = self.split(node, &path) else {
                continue;
            };
            let key = (owner.to_string(), part.to_string());
            if nodes.contains_key(&key) {
                self.warn(
                    Code::DuplicateNode,
                    path,
                    format!("\"{owner}, {part}\" is listed twice"),
                );
                continue;
            }
            let Some(p) = people.iter().position(|p| p.name == owner) else {
                if objects.iter().any(|o| o.name == owner) {
                    self.err(
                        Code::NodeInWrongList,
                        path,
                        format!(
                            "\"{owner}\" is an object; its parts belong in \"object part nodes\""
                        ),
                    );
                } else {
                    self.err(
                        Code::UnknownPerson,
                        path,
                        unknown_owner_message(owner, "person", "human states", &known_people),
                    );
                }
                continue;
            };
            let Some(bp) = BodyPart::from_name(part) else {
                self.err(Code::UnknownBodyPart, path, unknown_body_part_message(part));
                continue;
            };
            people[p].body_parts.push(bp);
            nodes.insert(
                key,
                NodeRef::Body(BodyPartRef {
                    person: p,
                    part: bp,
                }),
            );
        }
        for p in &mut people {
            p.body_parts.sort();
        }

        // Edges.
        let mut edges: Vec<PartContactEdge> = Vec::new();
        let mut seen: HashMap<(NodeKey, NodeKey), (usize, bool, bool)> = HashMap::new();
        for (i, e) in doc.interaction_edges.iter().enumerate() {
            let path = at("interaction edges", &self.map.interaction_edges, i);
            if e.nodes.len() != 2 {
                self.err(
                    Code::EdgeArity,
                    path.key("nodes"),
                    format!(
                        "an edge joins exactly 2 nodes, this one lists {}",
                        e.nodes.len()
                    ),
                );
                continue;
            }
            let mut ends = Vec::with_capacity(2);
            for (k, node) in e.nodes.iter().enumerate() {
                let npath = path.key("nodes").index(k);
                let Some((owner, part)) = self.split(node, &npath) else {
                    continue;
                };
                match nodes.get(&(owner.to_string(), part.to_string())) {
                    Some(r) => ends.push(*r),
                    None => {
                        let msg = self.unknown_endpoint_message(owner, part, &objects, &people);
                        self.err(Code::UnknownEndpoint, npath, msg);
                    }
                }
            }
            let (Some(rel), Some(cont)) = (e.is_rel_static, e.is_continuous) else {
                continue;
            };
            if ends.len() != 2 {
                continue;
            }
            let edge = match (ends[0], ends[1]) {
                (NodeRef::Body(_), NodeRef::Body(_)) => {
                    self.err(Code::NoObjectPart, path.key("nodes"), "an edge needs an object part at one end at least; this one joins two body parts".into());
                    continue;
                }
                (NodeRef::Object(a), NodeRef::Object(b)) if a.object == b.object => {
                    let what = if a.part == b.part {
                        "a part to itself"
                    } else {
                        "two parts of one object"
                    };
                    self.err(Code::SameObjectEdge, path.key("nodes"), format!("this edge joins {what} (\"{}\"); edges join different objects or an object and a person", objects[a.object].name));
                    continue;
                }
                (NodeRef::Object(a), NodeRef::Object(b)) => PartContactEdge {
                    object_part: a,
                    other: ContactTarget::ObjectPart(b),
                    is_continuous: cont,
                    is_rel_static: rel,
                },
                (NodeRef::Object(a), NodeRef::Body(b)) | (NodeRef::Body(b), NodeRef::Object(a)) => {
                    PartContactEdge {
                        object_part: a,
                        other: ContactTarget::Body(b),
                        is_continuous: cont,
                        is_rel_static: rel,
                    }
                }
            };
            let key = unordered(node_key(ends[0]), node_key(ends[1]));
            if let Some(&(first, r0, c0)) = seen.get(&key) {
                let first_path = at("interaction edges", &self.map.interaction_edges, first);
                if (r0, c0) == (rel, cont) {
                    self.warn(
                        Code::DuplicateEdge,
                        path,
                        format!("the same edge as {first_path}"),
                    );
                } else {
                    self.err(Code::ConflictingEdge, path, format!("the same two nodes as {first_path}, with different is_rel_static/is_continuous flags"));
                }
                continue;
            }
            seen.insert(key, (i, rel, cont));
            if rel && !cont {
                self.warn(
                    Code::StaticNotContinuous,
                    path.key("is_rel_static"),
                    "is_rel_static is true but is_continuous is false: the paper defines relative stillness only for continuous contact, so hoipage optimize holds these parts still only if the edge is continuous and treats this one as sliding (--reference holds them still over every frame, which drags the object along with a hand still reaching for it); --repair sets the flag to false".into(),
                );
            }
            edges.push(edge);
        }

        // Coverage.
        for (o, obj) in objects.iter().enumerate() {
            let path = at(
                "object states",
                &self.map.object_states,
                state_index(doc, &obj.name, true),
            );
            if obj.parts.is_empty() {
                self.warn(
                    Code::ObjectWithoutParts,
                    path.clone(),
                    format!(
                        "\"{}\" has no part nodes; it can be fitted only as a whole",
                        obj.name
                    ),
                );
            }
            let touched = edges.iter().any(|e| {
                e.object_part.object == o
                    || matches!(e.other, ContactTarget::ObjectPart(b) if b.object == o)
            });
            if !touched {
                self.warn(
                    Code::NoContact,
                    path,
                    format!(
                        "\"{}\" takes part in no edge; only the video will place it",
                        obj.name
                    ),
                );
            }
        }
        for (p, person) in people.iter().enumerate() {
            let touched = edges
                .iter()
                .any(|e| matches!(e.other, ContactTarget::Body(b) if b.person == p));
            if !touched {
                let path = at(
                    "human states",
                    &self.map.human_states,
                    state_index(doc, &person.name, false),
                );
                self.warn(
                    Code::NoContact,
                    path,
                    format!("\"{}\" takes part in no edge", person.name),
                );
            }
        }
        Pag {
            objects,
            people,
            edges,
            interaction: doc.interaction.clone(),
        }
    }

    fn split<'n>(&mut self, node: &'n str, path: &JsonPath) -> Option<(&'n str, &'n str)> {
        let parsed = split_node(node);
        if parsed.is_none() {
            let commas = node.matches(',').count();
            let why = if commas == 0 {
                "it has no comma".to_string()
            } else if commas > 1 {
                format!("it has {commas} commas")
            } else {
                "a field is empty".to_string()
            };
            self.err(
                Code::BadNodeFormat,
                path.clone(),
                format!("\"{node}\" is not \"<owner>, <part>\" ({why})"),
            );
        }
        parsed
    }

    fn unknown_endpoint_message(
        &self,
        owner: &str,
        part: &str,
        objects: &[PagObject],
        people: &[PagPerson],
    ) -> String {
        let base = format!("\"{owner}, {part}\" is not a listed node");
        if objects.iter().any(|o| o.name == owner) {
            format!("{base}; add it to \"object part nodes\" (--repair does)")
        } else if people.iter().any(|p| p.name == owner) {
            match BodyPart::from_name(part) {
                Some(_) => format!("{base}; add it to \"body part nodes\" (--repair does)"),
                None => format!("{base}, and {}", unknown_body_part_message(part)),
            }
        } else {
            format!("{base}, and \"{owner}\" is in neither \"object states\" nor \"human states\"")
        }
    }
}

type NodeKey = (u8, usize, usize);

fn node_key(r: NodeRef) -> NodeKey {
    match r {
        NodeRef::Object(o) => (0, o.object, o.part),
        NodeRef::Body(b) => (1, b.person, b.part.code() as usize),
    }
}

fn unordered(a: NodeKey, b: NodeKey) -> (NodeKey, NodeKey) {
    if a <= b { (a, b) } else { (b, a) }
}

fn state_index(doc: &PagDocument, name: &str, object: bool) -> usize {
    if object {
        doc.object_states
            .iter()
            .position(|s| s.name == name)
            .unwrap_or(0)
    } else {
        doc.human_states
            .iter()
            .position(|s| s.name == name)
            .unwrap_or(0)
    }
}

/// The names a list declares, with their normalised forms for "did you mean" suggestions.
struct KnownNames<'a> {
    names: Vec<&'a str>,
    normalised: HashMap<String, &'a str>,
}

impl<'a> KnownNames<'a> {
    fn new(names: impl Iterator<Item = &'a str>) -> KnownNames<'a> {
        let names: Vec<&str> = names.collect();
        let mut normalised = HashMap::new();
        for n in names.iter().rev() {
            normalised.insert(crate::repair::normalised_name(n), *n);
        }
        KnownNames { names, normalised }
    }
}

fn unknown_owner_message(owner: &str, what: &str, list: &str, known: &KnownNames) -> String {
    let close = known.normalised.get(&crate::repair::normalised_name(owner));
    let known = &known.names;
    // At most 10 names: a message stays short however many the graph lists.
    let listed = if known.is_empty() {
        "none".to_string()
    } else {
        let mut l = known
            .iter()
            .take(10)
            .map(|k| format!("\"{k}\""))
            .collect::<Vec<_>>()
            .join(", ");
        if known.len() > 10 {
            l.push_str(&format!(" and {} more", known.len() - 10));
        }
        l
    };
    match close {
        Some(k) => format!(
            "the {what} \"{owner}\" is not in \"{list}\"; did you mean \"{k}\"? (--repair fixes case and spacing)"
        ),
        None => format!("the {what} \"{owner}\" is not in \"{list}\" (listed: {listed})"),
    }
}

fn unknown_body_part_message(part: &str) -> String {
    match body_part_synonym(part) {
        Some(bp) => format!(
            "\"{part}\" is not one of the 12 body parts; did you mean \"{bp}\"? (--repair maps it)"
        ),
        None => format!(
            "\"{part}\" is not one of the 12 body parts ({})",
            BodyPart::vocabulary()
        ),
    }
}
