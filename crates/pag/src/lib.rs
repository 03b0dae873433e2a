//! Part affordance graphs (PAGs) for HOI-PAGE: the paper's JSON schema, parsing of raw LLM
//! replies, validation that reports every problem at once, and opt-in reported repair.
//!
//! The usual entry point is [`check`]: raw reply text in, a [`CheckOutcome`] out.
//!
//! ```
//! let reply = r#"Sure! ```json
//! {"object part nodes": ["mug, handle"], "body part nodes": ["person 1, right hand"],
//!  "interaction edges": [{"nodes": ["mug, handle", "person 1, right hand"],
//!                         "is_rel_static": true, "is_continuous": true}],
//!  "interaction": "A person slowly lifts a mug by its handle.",
//!  "object states": [{"name": "mug", "is_translational": true, "is_rotational": true,
//!                     "description": "a white mug being lifted"}],
//!  "human states": [{"name": "person 1", "description": "a person lifting a mug"}]}
//! ```"#;
//! let outcome = pag::check(reply, &pag::CheckOptions::default());
//! let graph = outcome.pag.expect("valid");
//! assert_eq!(graph.edges.len(), 1);
//! assert_eq!(graph.people[0].body_parts, vec![pag::BodyPart::RightHand]);
//! ```

// User data never reaches a panic: no `unwrap` outside tests (docs/robustness.md).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod body_part;
pub mod document;
pub mod extract;
pub mod graph;
pub mod read;
pub mod repair;
pub mod report;
pub mod validate;

pub use body_part::{BodyPart, BodyPartKind, Side};
pub use document::{HumanState, InteractionEdge, ObjectState, PagDocument, split_node};
pub use graph::{
    BodyPartRef, ContactTarget, ObjectPartRef, Pag, PagObject, PagPerson, PartContactEdge,
};
pub use report::{Code, Diagnostic, JsonPath, RepairAction, Severity};

/// How [`check`] treats a reply.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// Apply [`repair::repair`] (and forgive trailing commas) before validating.
    pub repair: bool,
}

/// Everything [`check`] learned about a reply.
#[derive(Debug, Clone)]
pub struct CheckOutcome {
    /// The document as read (and repaired, when asked); `None` when no JSON object was found.
    pub document: Option<PagDocument>,
    /// The checked graph; `Some` exactly when there are no errors.
    pub pag: Option<Pag>,
    /// Problems, errors and warnings, in document order of discovery.
    pub diagnostics: Vec<Diagnostic>,
    /// Changes made by repair, in order.
    pub repairs: Vec<RepairAction>,
}

impl CheckOutcome {
    /// Whether the graph is usable (no errors; warnings allowed).
    pub fn is_valid(&self) -> bool {
        self.pag.is_some()
    }

    /// Number of errors.
    pub fn errors(&self) -> usize {
        report::error_count(&self.diagnostics)
    }

    /// Number of warnings.
    pub fn warnings(&self) -> usize {
        self.diagnostics.len() - self.errors()
    }
}

/// Parses a raw LLM reply (or a plain PAG file), optionally repairs it, and validates it.
pub fn check(reply: &str, options: &CheckOptions) -> CheckOutcome {
    let mut diagnostics = Vec::new();
    let mut repairs = Vec::new();
    let found = match extract::extract_json(reply) {
        Ok(found) => found,
        Err(d) => {
            return CheckOutcome {
                document: None,
                pag: None,
                diagnostics: vec![d],
                repairs,
            };
        }
    };
    for fix in &found.lenient_fixes {
        if options.repair {
            repairs.push(RepairAction {
                path: JsonPath::root(),
                message: fix.clone(),
            });
        } else {
            diagnostics.push(Diagnostic::error(
                Code::JsonSyntax,
                JsonPath::root(),
                format!("invalid JSON: {fix} would make it parse (--repair does)"),
            ));
        }
    }
    let (mut doc, mut map, shape) = read::read_document(&found.value);
    diagnostics.extend(shape);
    if options.repair {
        repairs.extend(repair::repair(&mut doc, &map));
        // Paths of the checks below refer to the repaired document (what `--output` writes).
        map = read::SourceMap::identity(&doc);
    }
    let (pag, semantic) = validate::validate(&doc, &map);
    diagnostics.extend(semantic);
    if report::error_count(&diagnostics) > 0 {
        // While edges or nodes are broken, "takes part in no edge" is noise, not news.
        diagnostics.retain(|d| d.code != Code::NoContact);
    }
    let pag = if report::error_count(&diagnostics) == 0 {
        pag
    } else {
        None
    };
    CheckOutcome {
        document: Some(doc),
        pag,
        diagnostics,
        repairs,
    }
}

/// Parses a document that must be strictly valid PAG JSON (no prose around it), e.g. a file that
/// hoipage wrote itself; used by the bundle loader.
pub fn from_json_str(text: &str) -> Result<Pag, Vec<Diagnostic>> {
    let outcome = check(text, &CheckOptions::default());
    outcome.pag.ok_or(outcome.diagnostics)
}
