//! Diagnostics: every problem found in a PAG, with a JSON path, a stable code and a sentence.

use serde::Serialize;
use std::fmt;

/// How bad a diagnostic is: errors make a PAG unusable, warnings do not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// The PAG cannot be used as it is.
    Error,
    /// The PAG is usable, but probably not what was meant.
    Warning,
}

/// A location in a JSON document, printed as `$["interaction edges"][2].nodes[1]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct JsonPath(Vec<PathStep>);

#[derive(Debug, Clone, PartialEq, Eq)]
enum PathStep {
    Key(String),
    Index(usize),
}

impl JsonPath {
    /// The document root, `$`.
    pub fn root() -> JsonPath {
        JsonPath(Vec::new())
    }

    /// This path followed by an object key.
    pub fn key(&self, key: &str) -> JsonPath {
        let mut steps = self.0.clone();
        steps.push(PathStep::Key(key.to_string()));
        JsonPath(steps)
    }

    /// This path followed by an array index.
    pub fn index(&self, index: usize) -> JsonPath {
        let mut steps = self.0.clone();
        steps.push(PathStep::Index(index));
        JsonPath(steps)
    }
}

impl fmt::Display for JsonPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("$")?;
        for step in &self.0 {
            match step {
                PathStep::Index(i) => write!(f, "[{i}]")?,
                PathStep::Key(k) => {
                    let plain = !k.is_empty()
                        && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                        && !k.starts_with(|c: char| c.is_ascii_digit());
                    if plain {
                        write!(f, ".{k}")?
                    } else {
                        write!(f, "[{}]", serde_json::Value::String(k.clone()))?
                    }
                }
            }
        }
        Ok(())
    }
}

impl Serialize for JsonPath {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// What kind of problem a diagnostic reports; its `code()` is stable for scripts and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Code {
    /// The reply holds no JSON object.
    NoJson,
    /// The JSON object does not parse.
    JsonSyntax,
    /// The JSON parses but is not an object at the top level.
    NotAnObject,
    /// A required key is absent.
    MissingKey,
    /// A value has the wrong JSON type.
    WrongType,
    /// A key the schema does not know.
    UnknownKey,
    /// A node string is not `"<owner>, <part>"`.
    BadNodeFormat,
    /// A body-part node names a part outside the 12-name vocabulary.
    UnknownBodyPart,
    /// A node names an object that "object states" does not list.
    UnknownObject,
    /// A node names a person that "human states" does not list.
    UnknownPerson,
    /// A node is in the wrong list (a person's part among object parts, or the reverse).
    NodeInWrongList,
    /// The same node is listed twice.
    DuplicateNode,
    /// Two states share one name, or an object and a person share one.
    DuplicateName,
    /// A name is empty.
    EmptyName,
    /// An edge does not have exactly two endpoints.
    EdgeArity,
    /// An edge endpoint is not a listed node.
    UnknownEndpoint,
    /// An edge joins two parts of one object (or one node to itself).
    SameObjectEdge,
    /// An edge has no object part at either end.
    NoObjectPart,
    /// The same edge is listed twice with the same flags.
    DuplicateEdge,
    /// The same edge is listed twice with different flags.
    ConflictingEdge,
    /// An edge is relatively static but not continuous, which the paper's definitions exclude.
    StaticNotContinuous,
    /// An object has no part nodes.
    ObjectWithoutParts,
    /// An object or person takes part in no edge.
    NoContact,
    /// The video prompt is empty or over the paper's 150 words.
    InteractionLength,
    /// An object state lists no motion flag and was given the reference's default.
    DefaultedFlag,
}

impl Code {
    /// The kebab-case name printed in reports, e.g. `unknown-body-part`.
    pub fn as_str(self) -> &'static str {
        use Code::*;
        match self {
            NoJson => "no-json",
            JsonSyntax => "json-syntax",
            NotAnObject => "not-an-object",
            MissingKey => "missing-key",
            WrongType => "wrong-type",
            UnknownKey => "unknown-key",
            BadNodeFormat => "bad-node-format",
            UnknownBodyPart => "unknown-body-part",
            UnknownObject => "unknown-object",
            UnknownPerson => "unknown-person",
            NodeInWrongList => "node-in-wrong-list",
            DuplicateNode => "duplicate-node",
            DuplicateName => "duplicate-name",
            EmptyName => "empty-name",
            EdgeArity => "edge-arity",
            UnknownEndpoint => "unknown-endpoint",
            SameObjectEdge => "same-object-edge",
            NoObjectPart => "no-object-part",
            DuplicateEdge => "duplicate-edge",
            ConflictingEdge => "conflicting-edge",
            StaticNotContinuous => "static-not-continuous",
            ObjectWithoutParts => "object-without-parts",
            NoContact => "no-contact",
            InteractionLength => "interaction-length",
            DefaultedFlag => "defaulted-flag",
        }
    }
}

/// One problem: severity, code, where and a plain sentence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// Stable identifier of the kind of problem.
    pub code: Code,
    /// Where in the document the problem is.
    pub path: JsonPath,
    /// What is wrong and, where known, what was expected.
    pub message: String,
}

impl Diagnostic {
    /// An error at `path`.
    pub fn error(code: Code, path: JsonPath, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            path,
            message: message.into(),
        }
    }

    /// A warning at `path`.
    pub fn warning(code: Code, path: JsonPath, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            code,
            path,
            message: message.into(),
        }
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(
            f,
            "{sev}[{}] at {}: {}",
            self.code.as_str(),
            self.path,
            self.message
        )
    }
}

/// One change made by [`crate::repair`], reported line by line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairAction {
    /// Where the change was made (in the document before the change).
    pub path: JsonPath,
    /// What was changed, in a sentence.
    pub message: String,
}

impl fmt::Display for RepairAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "repaired at {}: {}", self.path, self.message)
    }
}

/// How many diagnostics of one code a report shows; the rest are counted in one line.
pub const SHOWN_PER_CODE: usize = 20;

/// The diagnostics a report shows (at most `per_code` of each code, in order) and, per code,
/// how many were left out: a reply with thousands of the same slip still gets a short report.
pub fn capped(
    diagnostics: &[Diagnostic],
    per_code: usize,
) -> (Vec<&Diagnostic>, Vec<(Code, usize)>) {
    let mut counts: Vec<(Code, usize)> = Vec::new();
    let mut shown = Vec::new();
    for d in diagnostics {
        let n = match counts.iter_mut().find(|(c, _)| *c == d.code) {
            Some((_, n)) => {
                *n += 1;
                *n
            }
            None => {
                counts.push((d.code, 1));
                1
            }
        };
        if n <= per_code {
            shown.push(d);
        }
    }
    let omitted = counts
        .into_iter()
        .filter(|(_, n)| *n > per_code)
        .map(|(c, n)| (c, n - per_code))
        .collect();
    (shown, omitted)
}

/// The line that stands for the diagnostics of `code` a report left out.
pub fn omitted_line(code: Code, count: usize) -> String {
    format!(
        "… and {count} more {} problem{} like the above (not shown)",
        code.as_str(),
        if count == 1 { "" } else { "s" }
    )
}

/// Counts the errors in a list of diagnostics.
pub fn error_count(diagnostics: &[Diagnostic]) -> usize {
    diagnostics
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_print_like_json_accessors() {
        let p = JsonPath::root()
            .key("interaction edges")
            .index(2)
            .key("nodes")
            .index(1);
        assert_eq!(p.to_string(), r#"$["interaction edges"][2].nodes[1]"#);
        assert_eq!(JsonPath::root().to_string(), "$");
        assert_eq!(JsonPath::root().key("a\"b").to_string(), r#"$["a\"b"]"#);
    }
}
