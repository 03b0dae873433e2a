//! Finding the JSON object in an LLM's raw reply.
//!
//! Replies wrap the graph in prose, markdown code fences or a `<think>…</think>` reasoning
//! preamble, and sometimes quote the request first. Every balanced `{…}` outside reasoning blocks
//! is a candidate; the one with the most PAG keys wins (the last on a tie, as a model's final
//! answer comes after its drafts).

use crate::report::{Code, Diagnostic, JsonPath};
use serde_json::Value;

/// The top-level keys of the PAG schema, used to rank candidate objects.
pub const PAG_KEYS: [&str; 6] = [
    "object part nodes",
    "body part nodes",
    "interaction edges",
    "interaction",
    "object states",
    "human states",
];

/// The JSON object found in a reply.
#[derive(Debug, Clone)]
pub struct ExtractedJson {
    /// The parsed object.
    pub value: Value,
    /// 1-based line of the reply on which the object starts.
    pub line: usize,
    /// Syntax slips that had to be forgiven to parse it (trailing commas), each as a sentence.
    /// Empty for strictly valid JSON; otherwise only `repair` accepts the result.
    pub lenient_fixes: Vec<String>,
}

/// Finds and parses the PAG's JSON object in `reply`.
pub fn extract_json(reply: &str) -> Result<ExtractedJson, Diagnostic> {
    // A plain JSON file is taken as it is, whatever its strings contain.
    if let Ok(value @ Value::Object(_)) = serde_json::from_str::<Value>(reply) {
        let start = reply.len() - reply.trim_start().len();
        return Ok(ExtractedJson {
            value,
            line: line_col(reply, start).0,
            lenient_fixes: Vec::new(),
        });
    }
    let excluded = reasoning_ranges(reply);
    let candidates = balanced_objects(reply, &excluded);
    let mut best: Option<(usize, ExtractedJson)> = None;
    let mut first_error: Option<(usize, Diagnostic)> = None;
    // Candidates come in order: their positions are found in one pass over the reply.
    let mut positions = Positions::new(reply);
    for (start, end) in &candidates {
        let text = &reply[*start..*end];
        let (line, col) = positions.at(*start);
        let parsed = match serde_json::from_str::<Value>(text) {
            Ok(v) => Some((v, Vec::new())),
            Err(strict) => match lenient_parse(text, line, col) {
                Some((v, fixes)) => Some((v, fixes)),
                None => {
                    let (el, ec) = shift(line, col, strict.line(), strict.column());
                    let d = Diagnostic::error(
                        Code::JsonSyntax,
                        JsonPath::root(),
                        format!(
                            "the JSON object starting on line {line} does not parse: {} (line {el}, column {ec})",
                            strip_position(&strict.to_string())
                        ),
                    );
                    // Keep the error of the largest broken candidate: that is the graph itself.
                    if first_error
                        .as_ref()
                        .is_none_or(|(len, _)| text.len() > *len)
                    {
                        first_error = Some((text.len(), d));
                    }
                    None
                }
            },
        };
        if let Some((value, fixes)) = parsed {
            let score = value
                .as_object()
                .map(|o| PAG_KEYS.iter().filter(|k| o.contains_key(**k)).count())
                .unwrap_or(0);
            let candidate = ExtractedJson {
                value,
                line,
                lenient_fixes: fixes,
            };
            if best.as_ref().is_none_or(|(s, _)| score >= *s) {
                best = Some((score, candidate));
            }
        }
    }
    match (best, first_error) {
        (Some((score, found)), err) => {
            // A broken object that is the real graph beats a parsed fragment with no PAG keys.
            if score == 0
                && let Some((_, e)) = err
            {
                return Err(e);
            }
            Ok(found)
        }
        (None, Some((_, e))) => Err(e),
        (None, None) => Err(Diagnostic::error(
            Code::NoJson,
            JsonPath::root(),
            if reply.trim().is_empty() {
                "the reply is empty; expected a JSON object with the PAG keys".to_string()
            } else {
                "the reply holds no JSON object (no balanced '{' … '}' outside <think> blocks)"
                    .to_string()
            },
        )),
    }
}

/// Byte ranges of reasoning blocks: `<think>…</think>`, and everything before a lone `</think>`.
/// Linear in the reply: each tag is searched for once past the previous find.
fn reasoning_ranges(reply: &str) -> Vec<(usize, usize)> {
    let lower = reply.to_ascii_lowercase();
    let mut ranges = Vec::new();
    let mut pos = 0;
    // The next occurrence at or after `pos` of each tag (None: there is none).
    let next = |tag: &str, from: usize| lower[from..].find(tag).map(|i| i + from);
    let mut open = next("<think>", 0);
    let mut close = next("</think>", 0);
    while pos < lower.len() {
        if open.is_some_and(|o| o < pos) {
            open = next("<think>", pos);
        }
        if close.is_some_and(|c| c < pos) {
            close = next("</think>", pos);
        }
        match (open, close) {
            (Some(o), Some(c)) if o < c => {
                ranges.push((o, c + "</think>".len()));
                pos = c + "</think>".len();
            }
            (_, Some(c)) => {
                // A closing tag with no opening one: the API stripped "<think>".
                ranges.push((pos, c + "</think>".len()));
                pos = c + "</think>".len();
            }
            (Some(o), None) => {
                // An unclosed reasoning block: the answer may be inside it; exclude nothing.
                let _ = o;
                break;
            }
            (None, None) => break,
        }
    }
    ranges
}

/// Top-level balanced `{…}` spans outside `excluded`, string-aware. An unbalanced `{` yields the
/// span to the last `}` of the reply, so that its syntax error can be reported.
fn balanced_objects(text: &str, excluded: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    // `excluded` is sorted and disjoint: one cursor walks it along with `i`.
    let mut next_excluded = 0;
    while i < bytes.len() {
        while next_excluded < excluded.len() && excluded[next_excluded].1 <= i {
            next_excluded += 1;
        }
        if let Some(&(s, e)) = excluded.get(next_excluded)
            && i >= s
        {
            i = e;
            continue;
        }
        if bytes[i] != b'{' {
            i += 1;
            continue;
        }
        match matching_brace(bytes, i) {
            Some(end) => {
                spans.push((i, end + 1));
                i = end + 1;
            }
            None => {
                if let Some(last) = text.rfind('}')
                    && last > i
                {
                    spans.push((i, last + 1));
                }
                break;
            }
        }
    }
    spans
}

fn matching_brace(bytes: &[u8], start: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    for (j, &b) in bytes.iter().enumerate().skip(start) {
        if in_string {
            match (escaped, b) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'{' | b'[' => depth += 1,
            b'}' | b']' => {
                depth = depth.checked_sub(1)?;
                if depth == 0 {
                    return (b == b'}').then_some(j);
                }
            }
            _ => {}
        }
    }
    None
}

/// Parses after removing trailing commas before `}` or `]`; returns the value and what was fixed.
fn lenient_parse(text: &str, line0: usize, col0: usize) -> Option<(Value, Vec<String>)> {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut fixes = Vec::new();
    let mut in_string = false;
    let mut escaped = false;
    let (mut line, mut col) = (1usize, 1usize);
    for (i, ch) in text.char_indices() {
        let mut keep = true;
        if in_string {
            match (escaped, ch) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
        } else if ch == '"' {
            in_string = true;
        } else if ch == ',' {
            let next = bytes[i + 1..].iter().find(|b| !b.is_ascii_whitespace());
            if matches!(next, Some(b'}') | Some(b']')) {
                keep = false;
                let (l, c) = shift(line0, col0, line, col);
                fixes.push(format!("removed a trailing comma at line {l}, column {c}"));
            }
        }
        if keep {
            out.push(ch);
        }
        if ch == '\n' {
            line += 1;
            col = 1;
        } else {
            col += 1;
        }
    }
    if fixes.is_empty() {
        return None;
    }
    serde_json::from_str(&out).ok().map(|v| (v, fixes))
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    Positions::new(text).at(offset)
}

/// Line and column of increasing byte offsets in one pass: the cursor only moves forward
/// (an earlier offset restarts from the top).
struct Positions<'a> {
    text: &'a str,
    offset: usize,
    line: usize,
    col: usize,
}

impl<'a> Positions<'a> {
    fn new(text: &'a str) -> Positions<'a> {
        Positions {
            text,
            offset: 0,
            line: 1,
            col: 1,
        }
    }

    /// 1-based line and column (in characters) of `offset`.
    fn at(&mut self, offset: usize) -> (usize, usize) {
        if offset < self.offset {
            *self = Positions::new(self.text);
        }
        for ch in self.text[self.offset..offset].chars() {
            if ch == '\n' {
                self.line += 1;
                self.col = 1;
            } else {
                self.col += 1;
            }
        }
        self.offset = offset;
        (self.line, self.col)
    }
}

/// Converts a position relative to a candidate that starts at (line0, col0) into a reply position.
fn shift(line0: usize, col0: usize, line: usize, col: usize) -> (usize, usize) {
    if line <= 1 {
        (line0, col0 + col.saturating_sub(1))
    } else {
        (line0 + line - 1, col)
    }
}

/// serde_json appends " at line L column C" relative to the candidate; we print our own position.
fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_object_in_fences_and_after_reasoning() {
        let reply = "<think>maybe {\"x\": 1}</think>\nHere it is:\n```json\n{\"interaction\": \"a\"}\n```\nDone.";
        let found = extract_json(reply).unwrap();
        assert_eq!(found.value["interaction"], "a");
        assert_eq!(found.line, 4);
        assert!(found.lenient_fixes.is_empty());
    }

    #[test]
    fn prefers_the_candidate_with_pag_keys() {
        let reply = "Input was {\"objects\": [\"a\"]} and the graph is {\"object states\": [], \"interaction\": \"\"} ok";
        let found = extract_json(reply).unwrap();
        assert!(found.value.get("object states").is_some());
    }

    #[test]
    fn braces_inside_strings_do_not_confuse_the_scanner() {
        let reply = "{\"interaction\": \"a } tricky { string\", \"human states\": []}";
        let found = extract_json(reply).unwrap();
        assert_eq!(found.value["interaction"], "a } tricky { string");
    }

    #[test]
    fn trailing_commas_parse_leniently_and_are_reported() {
        let reply = "{\n  \"interaction\": \"a\",\n}";
        let found = extract_json(reply).unwrap();
        assert_eq!(
            found.lenient_fixes,
            vec!["removed a trailing comma at line 2, column 21"]
        );
    }

    #[test]
    fn empty_and_braceless_replies_are_errors() {
        assert_eq!(extract_json("").unwrap_err().code, Code::NoJson);
        assert_eq!(
            extract_json("no graph here").unwrap_err().code,
            Code::NoJson
        );
        let e = extract_json("x {\"interaction\": tru}").unwrap_err();
        assert_eq!(e.code, Code::JsonSyntax);
        assert!(e.message.contains("line 1, column"), "{}", e.message);
    }

    #[test]
    fn positions_match_a_direct_count() {
        let text = "ab\n{é}\n\n  {x}";
        let mut p = Positions::new(text);
        for (off, want) in [
            (0, (1, 1)),
            (3, (2, 1)),
            (6, (2, 3)),
            (9, (4, 1)),
            (11, (4, 3)),
        ] {
            assert_eq!(p.at(off), want, "offset {off}");
        }
        assert_eq!(p.at(3), (2, 1), "going back restarts");
    }

    #[test]
    fn many_candidates_and_tags_are_read_in_linear_time() {
        // 2 MB of `{}` or of `</think>` took minutes with a per-candidate line count and a
        // per-byte range search; here each must finish in well under a second even in debug
        // builds. The counts are checked, not the time.
        let braces = "{}".repeat(1 << 20);
        let found = extract_json(&braces).unwrap();
        assert_eq!(found.line, 1);
        let tags = format!("{}{{\"interaction\": \"x\"}}", "</think>".repeat(1 << 18));
        assert_eq!(extract_json(&tags).unwrap().value["interaction"], "x");
        let opens = format!("{}{{\"interaction\": \"y\"}}", "<think>".repeat(1 << 18));
        assert_eq!(extract_json(&opens).unwrap().value["interaction"], "y");
    }

    #[test]
    fn lone_closing_think_tag_hides_the_preamble() {
        let reply = "reasoning {\"interaction\": \"draft\", \"human states\": []} </think> {\"interaction\": \"final\"}";
        assert_eq!(extract_json(reply).unwrap().value["interaction"], "final");
    }
}
