//! Reading a JSON value into a [`PagDocument`], reporting every missing key and wrong type.
//!
//! Unlike a derived deserialiser, this keeps going after the first problem: each field that is
//! absent or of the wrong type gets a diagnostic and a neutral default, so one report lists all.

use crate::document::{HumanState, InteractionEdge, ObjectState, PagDocument};
use crate::extract::PAG_KEYS;
use crate::report::{Code, Diagnostic, JsonPath};
use serde_json::{Map, Value};

/// Where each list item of a [`PagDocument`] came from: `edges[i]` is the index in the file of
/// the document's i-th edge. Items of the wrong type are dropped from the document (after being
/// reported), so indices can differ from the file's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceMap {
    /// File indices of "object part nodes".
    pub object_part_nodes: Vec<usize>,
    /// File indices of "body part nodes".
    pub body_part_nodes: Vec<usize>,
    /// File indices of "interaction edges".
    pub interaction_edges: Vec<usize>,
    /// File indices of "object states".
    pub object_states: Vec<usize>,
    /// File indices of "human states".
    pub human_states: Vec<usize>,
}

impl SourceMap {
    /// The identity map for a document read from a file without dropped items.
    pub fn identity(doc: &PagDocument) -> SourceMap {
        SourceMap {
            object_part_nodes: (0..doc.object_part_nodes.len()).collect(),
            body_part_nodes: (0..doc.body_part_nodes.len()).collect(),
            interaction_edges: (0..doc.interaction_edges.len()).collect(),
            object_states: (0..doc.object_states.len()).collect(),
            human_states: (0..doc.human_states.len()).collect(),
        }
    }
}

/// Reads `value` as a PAG document; the diagnostics cover only the JSON shape, not the meaning.
pub fn read_document(value: &Value) -> (PagDocument, SourceMap, Vec<Diagnostic>) {
    let mut r = Reader { diags: Vec::new() };
    let root = JsonPath::root();
    let Some(obj) = value.as_object() else {
        r.diags.push(Diagnostic::error(
            Code::NotAnObject,
            root,
            format!(
                "expected a JSON object with the PAG keys, found {}",
                type_name(value)
            ),
        ));
        return (PagDocument::default(), SourceMap::default(), r.diags);
    };
    r.unknown_keys(obj, &root, &PAG_KEYS, "the PAG");
    let (object_part_nodes, opn) = unzip(r.string_list(obj, &root, "object part nodes"));
    let (body_part_nodes, bpn) = unzip(r.string_list(obj, &root, "body part nodes"));
    let (interaction_edges, ie) =
        unzip(r.list(obj, &root, "interaction edges", |r, v, p| r.edge(v, p)));
    let interaction = r.string(obj, &root, "interaction").unwrap_or_default();
    let (object_states, os) =
        unzip(r.list(obj, &root, "object states", |r, v, p| r.object_state(v, p)));
    let (human_states, hs) =
        unzip(r.list(obj, &root, "human states", |r, v, p| r.human_state(v, p)));
    let doc = PagDocument {
        object_part_nodes,
        body_part_nodes,
        interaction_edges,
        interaction,
        object_states,
        human_states,
    };
    let map = SourceMap {
        object_part_nodes: opn,
        body_part_nodes: bpn,
        interaction_edges: ie,
        object_states: os,
        human_states: hs,
    };
    (doc, map, r.diags)
}

struct Reader {
    diags: Vec<Diagnostic>,
}

impl Reader {
    fn missing(&mut self, path: &JsonPath, key: &str, expected: &str) {
        self.diags.push(Diagnostic::error(
            Code::MissingKey,
            path.key(key),
            format!("the key \"{key}\" is missing; expected {expected}"),
        ));
    }

    fn wrong_type(&mut self, path: JsonPath, expected: &str, found: &Value) {
        self.diags.push(Diagnostic::error(
            Code::WrongType,
            path,
            format!("expected {expected}, found {}", type_name(found)),
        ));
    }

    fn unknown_keys(
        &mut self,
        obj: &Map<String, Value>,
        path: &JsonPath,
        known: &[&str],
        what: &str,
    ) {
        for key in obj.keys() {
            if !known.contains(&key.as_str()) {
                self.diags.push(Diagnostic::warning(
                    Code::UnknownKey,
                    path.key(key),
                    format!(
                        "\"{key}\" is not a key of {what} and is ignored; known keys: {}",
                        known
                            .iter()
                            .map(|k| format!("\"{k}\""))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
        }
    }

    fn string(&mut self, obj: &Map<String, Value>, path: &JsonPath, key: &str) -> Option<String> {
        match obj.get(key) {
            None => {
                self.missing(path, key, "a string");
                None
            }
            Some(Value::String(s)) => Some(s.clone()),
            Some(other) => {
                self.wrong_type(path.key(key), "a string", other);
                None
            }
        }
    }

    fn flag(
        &mut self,
        obj: &Map<String, Value>,
        path: &JsonPath,
        key: &str,
        required: bool,
    ) -> Option<bool> {
        match obj.get(key) {
            None => {
                if required {
                    self.missing(path, key, "true or false");
                }
                None
            }
            Some(Value::Bool(b)) => Some(*b),
            Some(other) => {
                let hint = match other {
                    Value::String(s)
                        if s.eq_ignore_ascii_case("true") || s.eq_ignore_ascii_case("false") =>
                    {
                        " (a quoted string; write the boolean without quotes)"
                    }
                    _ => "",
                };
                self.wrong_type(path.key(key), &format!("true or false{hint}"), other);
                None
            }
        }
    }

    fn list<T>(
        &mut self,
        obj: &Map<String, Value>,
        path: &JsonPath,
        key: &str,
        mut item: impl FnMut(&mut Reader, &Value, JsonPath) -> Option<T>,
    ) -> Vec<(T, usize)> {
        match obj.get(key) {
            None => {
                self.missing(path, key, "an array");
                Vec::new()
            }
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .filter_map(|(i, v)| item(self, v, path.key(key).index(i)).map(|t| (t, i)))
                .collect(),
            Some(other) => {
                self.wrong_type(path.key(key), "an array", other);
                Vec::new()
            }
        }
    }

    fn string_list(
        &mut self,
        obj: &Map<String, Value>,
        path: &JsonPath,
        key: &str,
    ) -> Vec<(String, usize)> {
        self.list(obj, path, key, |r, v, p| match v {
            Value::String(s) => Some(s.clone()),
            other => {
                r.wrong_type(p, "a node string \"<owner>, <part>\"", other);
                None
            }
        })
    }

    fn edge(&mut self, v: &Value, path: JsonPath) -> Option<InteractionEdge> {
        let Some(obj) = v.as_object() else {
            self.wrong_type(
                path,
                "an edge object {\"nodes\": [..], \"is_rel_static\": .., \"is_continuous\": ..}",
                v,
            );
            return None;
        };
        self.unknown_keys(
            obj,
            &path,
            &["nodes", "is_rel_static", "is_continuous"],
            "an edge",
        );
        let before = self.diags.len();
        let nodes = self.string_list(obj, &path, "nodes");
        let is_rel_static = self.flag(obj, &path, "is_rel_static", true);
        let is_continuous = self.flag(obj, &path, "is_continuous", true);
        // An edge with a malformed endpoint or flag has been reported; checking its meaning too
        // would only repeat the report.
        if self.diags[before..]
            .iter()
            .any(|d| d.severity == crate::Severity::Error)
        {
            return None;
        }
        Some(InteractionEdge {
            nodes: nodes.into_iter().map(|(n, _)| n).collect(),
            is_rel_static,
            is_continuous,
        })
    }

    fn object_state(&mut self, v: &Value, path: JsonPath) -> Option<ObjectState> {
        let Some(obj) = v.as_object() else {
            self.wrong_type(path, "an object state {\"name\", \"is_translational\", \"is_rotational\", \"description\"}", v);
            return None;
        };
        self.unknown_keys(
            obj,
            &path,
            &["name", "is_translational", "is_rotational", "description"],
            "an object state",
        );
        Some(ObjectState {
            name: self.string(obj, &path, "name").unwrap_or_default(),
            // Absent flags are reported by validation (the reference defaults them to true).
            is_translational: self.flag(obj, &path, "is_translational", false),
            is_rotational: self.flag(obj, &path, "is_rotational", false),
            description: self.string(obj, &path, "description").unwrap_or_default(),
        })
    }

    fn human_state(&mut self, v: &Value, path: JsonPath) -> Option<HumanState> {
        let Some(obj) = v.as_object() else {
            self.wrong_type(path, "a human state {\"name\", \"description\"}", v);
            return None;
        };
        self.unknown_keys(obj, &path, &["name", "description"], "a human state");
        Some(HumanState {
            name: self.string(obj, &path, "name").unwrap_or_default(),
            description: self.string(obj, &path, "description").unwrap_or_default(),
        })
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn unzip<T>(items: Vec<(T, usize)>) -> (Vec<T>, Vec<usize>) {
    items.into_iter().unzip()
}
