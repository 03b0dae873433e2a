//! Part affordance graphs from any OpenAI-compatible LLM (HOI-PAGE §3.1): our system prompt, the
//! reply through `pag`'s parse → (repair) → validate, the validation report sent back to the
//! model when the reply is invalid, and a cache that keeps only replies that validated (so a
//! rerun is free and offline, and a broken reply is never served again).
//!
//! - [`client`]: the HTTP chat request with retries;
//! - [`prompt`]: every message hoipage sends.

pub mod client;
pub mod prompt;

use client::{ChatError, ChatSettings, Message, complete, request_body};
use std::path::{Path, PathBuf};

/// What to plan.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// Object names, as the bundle will name them.
    pub objects: Vec<String>,
    /// The short interaction prompt.
    pub prompt: String,
}

/// How to plan.
#[derive(Debug, Clone)]
pub struct PlanSettings {
    /// The chat endpoint.
    pub chat: ChatSettings,
    /// LLM replies tried in all (the first and the corrections).
    pub attempts: usize,
    /// Apply `pag`'s repair before validating.
    pub repair: bool,
    /// Cache folder; `None` disables the cache.
    pub cache: Option<PathBuf>,
    /// Also ask for the long video prompt.
    pub video_prompt: bool,
}

/// A planned interaction.
#[derive(Debug, Clone)]
pub struct PlanOutcome {
    /// The graph as JSON (the repaired document when repair was on).
    pub pag_json: serde_json::Value,
    /// The long video prompt, when asked for.
    pub video_prompt: Option<String>,
    /// One line per attempt, as it went.
    pub log: Vec<String>,
    /// Requests answered from the cache.
    pub cache_hits: usize,
    /// Requests sent to the endpoint.
    pub requests: usize,
}

/// Why planning failed.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The endpoint could not be used.
    #[error(transparent)]
    Chat(#[from] ChatError),
    /// Every reply was invalid; one entry per attempt.
    #[error("no valid graph after {} attempts:\n{}", .attempts.len(), .attempts.join("\n"))]
    Invalid {
        /// What was wrong with each reply.
        attempts: Vec<String>,
    },
    /// The cache could not be written.
    #[error("cache {path}: {message}")]
    Cache {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// A stable 128-bit hash of the request (two FNV-1a passes), as hex.
fn cache_key(url: &str, body: &serde_json::Value) -> String {
    let text = format!("{url}\n{body}");
    let fnv = |offset: u64, prime: u64| {
        text.bytes()
            .fold(offset, |h, b| (h ^ b as u64).wrapping_mul(prime))
    };
    format!(
        "{:016x}{:016x}",
        fnv(0xcbf2_9ce4_8422_2325, 0x0000_0100_0000_01b3),
        fnv(0x6c62_272e_07bb_0142, 0x0000_0100_0000_01b3 ^ 0x5bd1_e995)
    )
}

fn cached(dir: &Path, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(format!("{key}.json"))).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["reply"].as_str().map(str::to_string)
}

fn store(
    dir: &Path,
    key: &str,
    body: &serde_json::Value,
    reply: &str,
    api_key: Option<&str>,
) -> Result<(), PlanError> {
    let path = dir.join(format!("{key}.json"));
    // Nothing in the cache holds the API key, even where a reply echoed it.
    let body: serde_json::Value = serde_json::from_str(&client::redact(&body.to_string(), api_key))
        .unwrap_or(serde_json::Value::Null);
    let reply = client::redact(reply, api_key);
    let err = |e: std::io::Error| PlanError::Cache {
        path: path.clone(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(err)?;
    let text = serde_json::to_string_pretty(&serde_json::json!({"request": body, "reply": reply}))
        .expect("JSON serialises");
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(err)?;
    std::io::Write::write_all(&mut tmp, text.as_bytes()).map_err(err)?;
    tmp.persist(&path).map_err(|e| err(e.error))?;
    Ok(())
}

/// Checks one reply; `Ok(document)` when valid, else the report lines.
pub fn check_reply(reply: &str, repair: bool) -> Result<serde_json::Value, Vec<String>> {
    let outcome = pag::check(reply, &pag::CheckOptions { repair });
    match (&outcome.pag, &outcome.document) {
        (Some(_), Some(doc)) => Ok(serde_json::to_value(doc).expect("a document serialises")),
        _ => {
            // The report goes back to the model: capped per kind of problem, so that a reply
            // with thousands of slips does not become an endless prompt.
            let errors: Vec<pag::Diagnostic> = outcome
                .diagnostics
                .iter()
                .filter(|d| d.severity == pag::Severity::Error)
                .cloned()
                .collect();
            let (shown, omitted) = pag::report::capped(&errors, pag::report::SHOWN_PER_CODE);
            let mut lines: Vec<String> = shown.iter().map(|d| d.to_string()).collect();
            lines.extend(
                omitted
                    .into_iter()
                    .map(|(c, n)| pag::report::omitted_line(c, n)),
            );
            Err(lines)
        }
    }
}

/// Plans `request`: asks, validates, sends the report back when invalid, caches what
/// validated, then (optionally) asks for the video prompt.
pub fn plan(request: &PlanRequest, settings: &PlanSettings) -> Result<PlanOutcome, PlanError> {
    let url = settings.chat.url();
    let mut messages = vec![
        Message {
            role: "system",
            content: prompt::pag_system_prompt(),
        },
        Message {
            role: "user",
            content: prompt::pag_user_message(&request.objects, &request.prompt),
        },
    ];
    let mut out = PlanOutcome {
        pag_json: serde_json::Value::Null,
        video_prompt: None,
        log: Vec::new(),
        cache_hits: 0,
        requests: 0,
    };
    let mut failures = Vec::new();
    let ask = |messages: &[Message],
               out: &mut PlanOutcome|
     -> Result<(String, String, serde_json::Value, bool), PlanError> {
        let body = request_body(&settings.chat, messages);
        let key = cache_key(&url, &body);
        if let Some(dir) = &settings.cache
            && let Some(r) = cached(dir, &key)
        {
            out.cache_hits += 1;
            return Ok((r, key, body, true));
        }
        out.requests += 1;
        Ok((complete(&settings.chat, &body)?, key, body, false))
    };
    for attempt in 1..=settings.attempts.max(1) {
        let (reply, key, body, from_cache) = ask(&messages, &mut out)?;
        match check_reply(&reply, settings.repair) {
            Ok(doc) => {
                if let (Some(dir), false) = (&settings.cache, from_cache) {
                    store(dir, &key, &body, &reply, settings.chat.api_key.as_deref())?;
                }
                out.log.push(format!(
                    "attempt {attempt}: valid{}",
                    if from_cache { " (cached)" } else { "" }
                ));
                out.pag_json = doc;
                break;
            }
            Err(report) => {
                out.log
                    .push(format!("attempt {attempt}: {} error(s)", report.len()));
                failures.push(format!(
                    "attempt {attempt}:\n  {}",
                    if report.is_empty() {
                        "the reply is not a graph".to_string()
                    } else {
                        report.join("\n  ")
                    }
                ));
                messages.push(Message {
                    role: "assistant",
                    content: reply,
                });
                messages.push(Message {
                    role: "user",
                    content: prompt::feedback_message(&report),
                });
            }
        }
    }
    if out.pag_json.is_null() {
        return Err(PlanError::Invalid { attempts: failures });
    }
    if settings.video_prompt {
        let pag_text = serde_json::to_string_pretty(&out.pag_json).expect("JSON serialises");
        let video = [
            Message {
                role: "system",
                content: prompt::video_system_prompt().to_string(),
            },
            Message {
                role: "user",
                content: prompt::video_user_message(&request.prompt, &pag_text),
            },
        ];
        let (reply, key, body, from_cache) = ask(&video, &mut out)?;
        let text = clean_text(&reply);
        if text.is_empty() {
            return Err(PlanError::Chat(ChatError::BadReply {
                url,
                message: "the video prompt reply is empty".into(),
            }));
        }
        if let (Some(dir), false) = (&settings.cache, from_cache) {
            store(dir, &key, &body, &reply, settings.chat.api_key.as_deref())?;
        }
        out.video_prompt = Some(text);
    }
    Ok(out)
}

/// A prose reply without `<think>` blocks and code fences.
pub fn clean_text(reply: &str) -> String {
    let mut t = reply.to_string();
    while let (Some(a), Some(b)) = (t.find("<think>"), t.find("</think>")) {
        if b < a {
            break;
        }
        t.replace_range(a..b + "</think>".len(), "");
    }
    if let Some(b) = t.find("</think>") {
        t = t[b + "</think>".len()..].to_string();
    }
    t.lines()
        .filter(|l| !l.trim_start().starts_with("```"))
        .collect::<Vec<_>>()
        .join("\n")
        .trim()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cache_keys_depend_on_every_part_of_the_request() {
        let a = serde_json::json!({"model": "m", "messages": [{"role": "user", "content": "x"}]});
        let b = serde_json::json!({"model": "m", "messages": [{"role": "user", "content": "y"}]});
        assert_eq!(cache_key("u", &a), cache_key("u", &a));
        assert_ne!(cache_key("u", &a), cache_key("u", &b));
        assert_ne!(cache_key("u", &a), cache_key("v", &a));
        assert_eq!(cache_key("u", &a).len(), 32);
    }

    #[test]
    fn prose_replies_lose_their_thinking_and_fences() {
        assert_eq!(
            clean_text("<think>hmm</think>\n```\nA shot.\n```"),
            "A shot."
        );
        assert_eq!(clean_text("stray</think> A shot."), "A shot.");
    }

    #[test]
    fn the_system_prompt_names_every_body_part_and_its_examples_are_valid() {
        let p = prompt::pag_system_prompt();
        for b in pag::BodyPart::ALL {
            assert!(p.contains(b.name()));
        }
        for ex in [
            include_str!("../../../assets/pag/ironing.json"),
            include_str!("../../../assets/pag/two_people_box.json"),
        ] {
            assert!(check_reply(ex, false).is_ok());
        }
    }
}
