//! Property tests: serialise → parse is the identity, also when the JSON is wrapped the way
//! LLMs wrap it; and validation never panics on arbitrary documents.

use pag::{CheckOptions, HumanState, InteractionEdge, ObjectState, PagDocument, check};
use proptest::prelude::*;

fn text() -> impl Strategy<Value = String> {
    // Any printable text, including quotes, braces, commas, backslashes and non-ASCII.
    proptest::string::string_regex(r#"[ -~äé漢😀\n\t{}",\\]{0,24}"#).unwrap()
}

fn flag() -> impl Strategy<Value = Option<bool>> {
    prop_oneof![Just(None), any::<bool>().prop_map(Some)]
}

fn edge() -> impl Strategy<Value = InteractionEdge> {
    (
        prop::collection::vec(text(), 0..4),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(nodes, r, c)| InteractionEdge {
            nodes,
            is_rel_static: Some(r),
            is_continuous: Some(c),
        })
}

fn document() -> impl Strategy<Value = PagDocument> {
    (
        prop::collection::vec(text(), 0..6),
        prop::collection::vec(text(), 0..6),
        prop::collection::vec(edge(), 0..5),
        text(),
        prop::collection::vec((text(), flag(), flag(), text()), 0..4),
        prop::collection::vec((text(), text()), 0..3),
    )
        .prop_map(
            |(opn, bpn, edges, interaction, objects, humans)| PagDocument {
                object_part_nodes: opn,
                body_part_nodes: bpn,
                interaction_edges: edges,
                interaction,
                object_states: objects
                    .into_iter()
                    .map(|(name, t, r, description)| ObjectState {
                        name,
                        is_translational: t,
                        is_rotational: r,
                        description,
                    })
                    .collect(),
                human_states: humans
                    .into_iter()
                    .map(|(name, description)| HumanState { name, description })
                    .collect(),
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn serialise_then_parse_is_identity(doc in document()) {
        let json = doc.to_json_string();
        let outcome = check(&json, &CheckOptions::default());
        prop_assert_eq!(outcome.document.as_ref(), Some(&doc));
    }

    #[test]
    fn wrapped_replies_parse_to_the_same_document(doc in document(), style in 0usize..3) {
        let json = doc.to_json_string();
        let reply = match style {
            0 => format!("Here is the graph you asked for:\n\n```json\n{json}```\nHope it helps."),
            1 => format!("<think>\nThe user wants {{a graph}}. I will write it.\n</think>\n{json}"),
            _ => format!("Sure.\n{json}\nThat is all."),
        };
        let outcome = check(&reply, &CheckOptions::default());
        prop_assert_eq!(outcome.document.as_ref(), Some(&doc));
    }

    #[test]
    fn checking_and_repairing_never_panic(doc in document(), repair in any::<bool>()) {
        let outcome = check(&doc.to_json_string(), &CheckOptions { repair });
        prop_assert_eq!(outcome.is_valid(), outcome.errors() == 0);
    }

    #[test]
    fn a_repaired_valid_document_stays_valid_and_unchanged(seed in 0usize..5) {
        let files = ["umbrella_suitcase", "bike", "guitar", "ironing", "two_people_box"];
        let path = format!("{}/../../assets/pag/{}.json", env!("CARGO_MANIFEST_DIR"), files[seed]);
        let text = std::fs::read_to_string(path).unwrap();
        let plain = check(&text, &CheckOptions::default());
        let repaired = check(&text, &CheckOptions { repair: true });
        prop_assert!(plain.is_valid());
        prop_assert!(repaired.repairs.is_empty());
        prop_assert_eq!(plain.document, repaired.document);
    }
}

/// `--repair` clears relative stillness on an edge that is not continuous, says so at the flag's
/// path, and leaves continuous relatively static edges alone.
#[test]
fn repair_clears_relative_stillness_without_continuous_contact() {
    let path = format!(
        "{}/../../assets/pag/umbrella_suitcase.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let mut doc = check(&text, &CheckOptions::default()).document.unwrap();
    assert!(doc.interaction_edges.len() >= 2);
    doc.interaction_edges[0].is_continuous = Some(false);
    doc.interaction_edges[0].is_rel_static = Some(true);
    doc.interaction_edges[1].is_continuous = Some(true);
    doc.interaction_edges[1].is_rel_static = Some(true);
    let text = doc.to_json_string();

    let plain = check(&text, &CheckOptions::default());
    assert!(plain.is_valid());
    let codes: Vec<_> = plain.diagnostics.iter().map(|d| d.code.as_str()).collect();
    assert!(codes.contains(&"static-not-continuous"), "{codes:?}");
    assert!(plain.pag.unwrap().edges[0].is_rel_static);

    let repaired = check(&text, &CheckOptions { repair: true });
    let pag = repaired.pag.expect("the repaired graph is valid");
    assert!(!pag.edges[0].is_rel_static && !pag.edges[0].is_continuous);
    assert!(pag.edges[1].is_rel_static && pag.edges[1].is_continuous);
    assert!(
        repaired
            .diagnostics
            .iter()
            .all(|d| d.code.as_str() != "static-not-continuous")
    );
    let fixes: Vec<String> = repaired
        .repairs
        .iter()
        .map(|r| format!("{} {}", r.path, r.message))
        .collect();
    assert_eq!(fixes.len(), 1, "{fixes:?}");
    assert!(
        fixes[0].starts_with("$[\"interaction edges\"][0].is_rel_static true → false"),
        "{fixes:?}"
    );
}
