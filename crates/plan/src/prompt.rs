//! The messages hoipage sends: our own system prompts (the PAG schema of `crates/pag`, the body
//! part vocabulary, edge and motion-flag semantics, the video-prompt rules, worked examples of
//! our own), the user message, and the feedback sent back after a failed validation.

/// A worked example of our own: an object–object contact.
const EXAMPLE_IRONING: &str = include_str!("../../../assets/pag/ironing.json");
/// A worked example of our own: two people, one object.
const EXAMPLE_TWO_PEOPLE: &str = include_str!("../../../assets/pag/two_people_box.json");

/// The system prompt of the graph request.
pub fn pag_system_prompt() -> String {
    format!(
        r#"You plan human–object interactions for a 4D motion pipeline. Given object names and a short description of an interaction, reply with ONE JSON object, a part affordance graph (PAG), and nothing else.

Schema (every key is required):
- "object part nodes": list of "<object>, <part>" strings: the parts of each object that matter for the interaction (at least one per object; use plain part names such as "handle", "seat", "wheels").
- "body part nodes": list of "<person>, <body part>" strings. People are named "person 1", "person 2", ... Body parts must be exactly one of: {vocabulary}.
- "interaction edges": list of {{"nodes": [<node>, <node>], "is_rel_static": bool, "is_continuous": bool}}. An edge joins an object part with a body part, or parts of two different objects, that touch during the interaction. Every node used in an edge must be listed above; never join two parts of the same object.
  - "is_continuous": true when the contact holds for the whole interaction, false when it happens only at some moment (sitting down, picking up).
  - "is_rel_static": true when the two parts keep still relative to each other while in contact (a hand gripping a handle), false when they slide (an iron moving over a board).
- "interaction": one sentence describing the whole interaction.
- "object states": list of {{"name": <object>, "is_translational": bool, "is_rotational": bool, "description": <what the object does>}}, one per object. "is_translational" is true when the object moves through space; "is_rotational" when it turns as a whole. A stool being sat on does neither.
- "human states": list of {{"name": "person N", "description": <what the person does>}}, one per person.

Use only the given objects. Prefer few, certain contacts over many guesses. Reply with JSON only: no prose, no code fences.

Example (objects: iron, ironing board; "a person irons a shirt"):
{ironing}

Example (objects: box; "two people carry a box together"):
{two}"#,
        vocabulary = pag::BodyPart::vocabulary(),
        ironing = EXAMPLE_IRONING.trim(),
        two = EXAMPLE_TWO_PEOPLE.trim(),
    )
}

/// The user message of the graph request.
pub fn pag_user_message(objects: &[String], prompt: &str) -> String {
    format!(
        "Objects: {}\nInteraction: {}\nReply with the part affordance graph as JSON.",
        objects.join(", "),
        prompt.trim()
    )
}

/// The message sent after a reply failed validation: every problem, one per line.
pub fn feedback_message(report: &[String]) -> String {
    format!(
        "Your graph has these problems:\n{}\nReply with the corrected graph as JSON only.",
        report.join("\n")
    )
}

/// The system prompt of the video-prompt request.
pub fn video_system_prompt() -> &'static str {
    "You write prompts for a text-to-video model from an interaction plan. Given a short \
     description and its part affordance graph (JSON), write one paragraph of 80 to 150 words that \
     describes a single continuous shot: a static camera at eye level, the whole body of every \
     person and every object in view for the entire clip, plain background, daylight. Describe \
     each contact in the graph concretely (which hand holds which part, which part rests on \
     what), and how each object moves or stays still, following the graph's motion states. No \
     cuts, no text overlays, no close-ups. Reply with the paragraph only."
}

/// The user message of the video-prompt request.
pub fn video_user_message(prompt: &str, pag_json: &str) -> String {
    format!(
        "Interaction: {}\nPart affordance graph:\n{}",
        prompt.trim(),
        pag_json
    )
}
