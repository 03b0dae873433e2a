//! An OpenAI-compatible chat client: one request, with back-off retries on transport errors,
//! HTTP 429 and 5xx; other 4xx fail at once. The API key is sent as a bearer token and never
//! appears in an error or in `Debug` output.

use std::time::Duration;

/// Where and how to ask.
#[derive(Clone)]
pub struct ChatSettings {
    /// Base URL (`https://api.deepseek.com/v1`) or the full `/chat/completions` URL.
    pub endpoint: String,
    /// Model name.
    pub model: String,
    /// Sampling temperature.
    pub temperature: f64,
    /// Time limit of one request.
    pub timeout: Duration,
    /// Bearer token (from the environment only).
    pub api_key: Option<String>,
    /// Retries after transport errors, 429 and 5xx.
    pub retries: usize,
    /// First back-off delay; doubles with every retry (a `Retry-After` header wins, up to 60 s).
    pub backoff: Duration,
}

impl std::fmt::Debug for ChatSettings {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChatSettings")
            .field("endpoint", &self.endpoint)
            .field("model", &self.model)
            .field("temperature", &self.temperature)
            .field("timeout", &self.timeout)
            .field("api_key", &self.api_key.as_ref().map(|_| "<set>"))
            .field("retries", &self.retries)
            .finish()
    }
}

impl ChatSettings {
    /// The chat-completions URL.
    pub fn url(&self) -> String {
        let e = self.endpoint.trim_end_matches('/');
        if e.ends_with("/chat/completions") {
            e.to_string()
        } else {
            format!("{e}/chat/completions")
        }
    }
}

/// Why a chat request failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChatError {
    /// A 4xx other than 429: the request itself is wrong (key, model, quota).
    #[error("{url} refused the request (HTTP {status}): {message}")]
    Refused {
        /// The URL.
        url: String,
        /// The status.
        status: u16,
        /// What the server said, or what it usually means.
        message: String,
    },
    /// Transport errors, 429 or 5xx, still failing after every retry.
    #[error("{url}: {message} (after {attempts} attempts)")]
    Unavailable {
        /// The URL.
        url: String,
        /// The last problem.
        message: String,
        /// Requests made.
        attempts: usize,
    },
    /// The server answered 200 with something that is not a chat completion.
    #[error("{url} answered, but not with a chat completion: {message}")]
    BadReply {
        /// The URL.
        url: String,
        /// What was wrong.
        message: String,
    },
}

/// One chat message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// "system", "user" or "assistant".
    pub role: &'static str,
    /// The text.
    pub content: String,
}

/// The request body for `messages`.
pub fn request_body(settings: &ChatSettings, messages: &[Message]) -> serde_json::Value {
    serde_json::json!({
        "model": settings.model,
        "temperature": settings.temperature,
        "messages": messages.iter().map(|m| serde_json::json!({"role": m.role, "content": m.content})).collect::<Vec<_>>(),
    })
}

fn short(text: &str) -> String {
    let t = text.trim();
    if t.chars().count() > 200 {
        format!("{}…", t.chars().take(200).collect::<String>())
    } else {
        t.to_string()
    }
}

/// The longest wait between retries, however large `--backoff` or a `Retry-After` is.
pub const MAX_BACKOFF: Duration = Duration::from_secs(600);

/// The largest reply body read (64 MiB); a larger one is an error that says so.
pub const MAX_REPLY_BYTES: u64 = 64 << 20;

/// `text` with every appearance of the API key, whole or in part (any 8 characters of it in a
/// row), replaced by `[redacted]`: servers echo keys in their error bodies.
pub fn redact(text: &str, key: Option<&str>) -> String {
    let Some(key) = key.map(str::trim).filter(|k| !k.is_empty()) else {
        return text.to_string();
    };
    let window = key.len().min(8);
    let pieces: Vec<&str> = (0..=key.len() - window)
        .filter_map(|i| key.get(i..i + window))
        .collect();
    let token_char = |c: char| c.is_ascii_alphanumeric() || "-_*.+/=".contains(c);
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        let start = rest.find(token_char).unwrap_or(rest.len());
        out.push_str(&rest[..start]);
        rest = &rest[start..];
        let end = rest.find(|c: char| !token_char(c)).unwrap_or(rest.len());
        let token = &rest[..end];
        if token.contains(key) || pieces.iter().any(|p| token.contains(p)) {
            out.push_str("[redacted]");
        } else {
            out.push_str(token);
        }
        rest = &rest[end..];
    }
    out
}

impl ChatError {
    /// The same error with the API key removed from its message.
    fn redacted(self, key: Option<&str>) -> ChatError {
        match self {
            ChatError::Refused {
                url,
                status,
                message,
            } => ChatError::Refused {
                url: redact(&url, key),
                status,
                message: redact(&message, key),
            },
            ChatError::Unavailable {
                url,
                message,
                attempts,
            } => ChatError::Unavailable {
                url: redact(&url, key),
                message: redact(&message, key),
                attempts,
            },
            ChatError::BadReply { url, message } => ChatError::BadReply {
                url: redact(&url, key),
                message: redact(&message, key),
            },
        }
    }
}

/// Sends `body` and returns the reply's text. No message of an error holds the API key.
pub fn complete(settings: &ChatSettings, body: &serde_json::Value) -> Result<String, ChatError> {
    complete_unredacted(settings, body).map_err(|e| e.redacted(settings.api_key.as_deref()))
}

fn complete_unredacted(
    settings: &ChatSettings,
    body: &serde_json::Value,
) -> Result<String, ChatError> {
    // TLS through rustls with the ring provider (installed once for the process). rustls
    // 0.23.48 deprecates it for lacking post-quantum key exchange; it still speaks TLS 1.3 with
    // X25519 to every LLM endpoint, and the alternative (aws-lc-rs) needs a CMake C build.
    static PROVIDER: std::sync::Once = std::sync::Once::new();
    PROVIDER.call_once(|| {
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
    });
    let url = settings.url();
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(settings.timeout))
        .http_status_as_error(false)
        .build()
        .into();
    let payload = body.to_string();
    let mut attempts = 0;
    let mut delay = settings.backoff;
    loop {
        attempts += 1;
        let mut req = agent.post(&url).header("Content-Type", "application/json");
        if let Some(key) = &settings.api_key {
            req = req.header("Authorization", &format!("Bearer {key}"));
        }
        let (retry, message, wait) = match req.send(&payload) {
            Ok(mut resp) => {
                let status = resp.status().as_u16();
                let retry_after = resp
                    .headers()
                    .get("retry-after")
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.trim().parse::<u64>().ok())
                    .map(|s| Duration::from_secs(s.min(60)));

                let text = match resp
                    .body_mut()
                    .with_config()
                    .limit(MAX_REPLY_BYTES)
                    .read_to_string()
                {
                    Ok(t) => t,
                    Err(ureq::Error::BodyExceedsLimit(_)) => {
                        return Err(ChatError::BadReply {
                            url,
                            message: format!(
                                "the reply (HTTP {status}) is larger than {} MiB, the most hoipage reads",
                                MAX_REPLY_BYTES >> 20
                            ),
                        });
                    }
                    Err(e) => {
                        let m = match &e {
                            ureq::Error::Timeout(_) => format!(
                                "timed out after {:?} while reading the reply (HTTP {status})",
                                settings.timeout
                            ),
                            other => format!("the reply (HTTP {status}) broke off: {other}"),
                        };
                        if attempts > settings.retries {
                            return Err(ChatError::Unavailable {
                                url,
                                message: m,
                                attempts,
                            });
                        }
                        std::thread::sleep(delay.min(MAX_BACKOFF));
                        delay = delay.saturating_mul(2).min(MAX_BACKOFF);
                        continue;
                    }
                };
                match status {
                    200..=299 => return parse_completion(&url, &text),
                    429 => (
                        true,
                        format!("rate limited (HTTP 429): {}", short(&text)),
                        retry_after,
                    ),
                    500..=599 => (
                        true,
                        format!("server error (HTTP {status}): {}", short(&text)),
                        retry_after,
                    ),
                    _ => {
                        let meaning = match status {
                            401 | 403 => "the API key was refused; set HOIPAGE_LLM_API_KEY",
                            404 => "no such endpoint or model; check --endpoint and --model",
                            _ => "",
                        };
                        let detail = short(&text);
                        return Err(ChatError::Refused {
                            url,
                            status,
                            message: match (meaning.is_empty(), detail.is_empty()) {
                                (true, _) => detail,
                                (false, true) => meaning.to_string(),
                                (false, false) => format!("{meaning} ({detail})"),
                            },
                        });
                    }
                }
            }
            Err(e) => {
                let m = match &e {
                    ureq::Error::Timeout(_) => format!("timed out after {:?}", settings.timeout),
                    other => other.to_string(),
                };
                (true, m, None)
            }
        };
        if !retry || attempts > settings.retries {
            return Err(ChatError::Unavailable {
                url,
                message,
                attempts,
            });
        }
        std::thread::sleep(wait.unwrap_or(delay).min(MAX_BACKOFF));
        delay = delay.saturating_mul(2).min(MAX_BACKOFF);
    }
}

/// The assistant's text of an OpenAI-style chat completion.
fn parse_completion(url: &str, text: &str) -> Result<String, ChatError> {
    let bad = |message: String| ChatError::BadReply {
        url: url.to_string(),
        message,
    };
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| bad(format!("the body is not JSON ({e}): {}", short(text))))?;
    v.pointer("/choices/0/message/content")
        .and_then(|c| c.as_str())
        .map(str::to_string)
        .ok_or_else(|| bad(format!("no choices[0].message.content in {}", short(text))))
}
