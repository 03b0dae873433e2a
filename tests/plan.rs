//! `hoipage plan` against a scripted HTTP server on 127.0.0.1 started by each test: valid
//! replies, replies wrapped in `<think>` and fences, an invalid reply corrected after feedback,
//! 429 then success, a hung server, a non-JSON body, a 401. The requests the server received are
//! checked as well as the outcome. Nothing leaves loopback.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

const KEY: &str = "sk-test-0123456789-secret";

/// One scripted answer.
#[derive(Clone)]
enum Answer {
    /// A chat completion whose content is this text.
    Chat(String),
    /// A raw status, extra headers and body.
    Raw(u16, Vec<(&'static str, String)>, String),
    /// Read the request, then say nothing for this long.
    Hang(Duration),
    /// Send a 200 head and part of its body, then stall for this long.
    Stall(Duration),
}

/// A received request: headers (lower-case names) and the JSON body.
#[derive(Debug, Clone)]
struct Received {
    path: String,
    headers: Vec<(String, String)>,
    body: serde_json::Value,
}

struct Server {
    url: String,
    received: Arc<Mutex<Vec<Received>>>,
}

fn serve(script: Vec<Answer>) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let received = Arc::new(Mutex::new(Vec::new()));
    let rec = received.clone();
    std::thread::spawn(move || {
        // one thread per connection, so a hung answer does not block the next request
        let script = Arc::new(Mutex::new(script.into_iter()));
        for stream in listener.incoming() {
            let Ok(mut s) = stream else { continue };
            let script = script.clone();
            let rec = rec.clone();
            std::thread::spawn(move || {
                // read the head, then Content-Length bytes of body
                let mut buf = Vec::new();
                let mut chunk = [0u8; 4096];
                let head_end = loop {
                    let n = s.read(&mut chunk).unwrap_or(0);
                    if n == 0 {
                        break None;
                    }
                    buf.extend_from_slice(&chunk[..n]);
                    if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
                        break Some(i);
                    }
                };
                let Some(head_end) = head_end else { return };
                let head = String::from_utf8_lossy(&buf[..head_end]).to_string();
                let mut lines = head.lines();
                let path = lines
                    .next()
                    .unwrap_or("")
                    .split(' ')
                    .nth(1)
                    .unwrap_or("")
                    .to_string();
                let headers: Vec<(String, String)> = lines
                    .filter_map(|l| l.split_once(':'))
                    .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
                    .collect();
                let len: usize = headers
                    .iter()
                    .find(|(k, _)| k == "content-length")
                    .and_then(|(_, v)| v.parse().ok())
                    .unwrap_or(0);
                let mut body = buf[head_end + 4..].to_vec();
                while body.len() < len {
                    let n = s.read(&mut chunk).unwrap_or(0);
                    if n == 0 {
                        break;
                    }
                    body.extend_from_slice(&chunk[..n]);
                }
                rec.lock().unwrap().push(Received {
                    path,
                    headers,
                    body: serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null),
                });
                let next = script.lock().unwrap().next();
                let answer = next.unwrap_or(Answer::Raw(500, vec![], "script ended".into()));
                let (status, extra, text) = match answer {
                Answer::Chat(content) => (
                    200,
                    vec![],
                    serde_json::json!({"id": "x", "object": "chat.completion", "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}]}).to_string(),
                ),
                Answer::Raw(st, h, b) => (st, h, b),
                Answer::Hang(d) => {
                    std::thread::sleep(d);
                    return;
                }
                Answer::Stall(d) => {
                    let head = "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{\"choices\": [";
                    let _ = s.write_all(head.as_bytes());
                    let _ = s.flush();
                    std::thread::sleep(d);
                    return;
                }
            };
                let mut resp = format!(
                    "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n",
                    text.len()
                );
                for (k, v) in extra {
                    resp.push_str(&format!("{k}: {v}\r\n"));
                }
                resp.push_str("\r\n");
                resp.push_str(&text);
                let _ = s.write_all(resp.as_bytes());
            });
        }
    });
    Server { url, received }
}

fn valid_pag() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pag/umbrella_suitcase.json"),
    )
    .unwrap()
}

fn plan(server: &Server, dir: &Path, extra: &[&str]) -> (String, String, i32) {
    let out = dir.join("pag.json");
    let cache = dir.join("cache");
    let mut args = vec![
        "plan",
        "--endpoint",
        &server.url,
        "--model",
        "test-model",
        "--objects",
        "umbrella,suitcase",
        "--prompt",
        "a person walks with an umbrella and a suitcase",
        "-o",
        out.to_str().unwrap(),
        "--cache-dir",
        cache.to_str().unwrap(),
        "--backoff",
        "0.01",
    ];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args(&args)
        .env("HOIPAGE_LLM_API_KEY", KEY)
        .env_remove("OPENAI_API_KEY")
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    );
    assert!(
        !stdout.contains(KEY) && !stderr.contains(KEY),
        "the key leaked:\n{stdout}\n{stderr}"
    );
    (stdout, stderr, o.status.code().unwrap_or(-1))
}

fn contents(r: &Received) -> Vec<String> {
    r.body["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["content"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_valid_reply_gives_the_graph_and_the_video_prompt_and_a_rerun_is_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![
        Answer::Chat(valid_pag()),
        Answer::Chat("A person walks along a street holding an umbrella.".into()),
    ]);
    let (_, err, code) = plan(&s, tmp.path(), &[]);
    assert_eq!(code, 0, "{err}");
    let pag: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("pag.json")).unwrap())
            .unwrap();
    assert_eq!(pag["object states"].as_array().unwrap().len(), 2);
    let video = std::fs::read_to_string(tmp.path().join("pag.video.txt")).unwrap();
    assert!(video.starts_with("A person walks"));
    let got = s.received.lock().unwrap().clone();
    assert_eq!(got.len(), 2);
    assert_eq!(got[0].path, "/v1/chat/completions");
    assert!(
        got[0]
            .headers
            .contains(&("authorization".into(), format!("Bearer {KEY}")))
    );
    assert_eq!(got[0].body["model"], "test-model");
    let msgs = contents(&got[0]);
    assert!(msgs[0].contains("part affordance graph") && msgs[0].contains("left hand"));
    assert!(msgs[1].contains("umbrella, suitcase") && msgs[1].contains("walks with an umbrella"));
    assert!(
        contents(&got[1])[1].contains("\"object part nodes\""),
        "the video request carries the graph"
    );
    // A rerun is answered from the cache: no request reaches the server.
    std::fs::remove_file(tmp.path().join("pag.json")).unwrap();
    let (_, err, code) = plan(&s, tmp.path(), &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("0 request(s) sent, 2 answered from the cache"),
        "{err}"
    );
    assert_eq!(s.received.lock().unwrap().len(), 2);
}

#[test]
fn replies_in_think_blocks_and_code_fences_are_read() {
    let tmp = tempfile::tempdir().unwrap();
    let wrapped = format!(
        "<think>The umbrella has a handle…</think>\nHere is the graph:\n```json\n{}\n```",
        valid_pag()
    );
    let s = serve(vec![Answer::Chat(wrapped)]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt", "--no-cache"]);
    assert_eq!(code, 0, "{err}");
    assert!(tmp.path().join("pag.json").exists());
    assert!(
        !tmp.path().join("cache").exists(),
        "--no-cache writes nothing"
    );
}

#[test]
fn an_invalid_reply_is_sent_back_with_its_report_and_never_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let broken = valid_pag().replace("person 1, left hand", "person 1, left tentacle");
    let s = serve(vec![
        Answer::Chat(broken.clone()),
        Answer::Chat(valid_pag()),
    ]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("attempt 1:") && err.contains("attempt 2: valid"),
        "{err}"
    );
    let got = s.received.lock().unwrap().clone();
    assert_eq!(got.len(), 2);
    let second = contents(&got[1]);
    assert_eq!(
        second.len(),
        4,
        "system, user, the broken reply, the feedback"
    );
    assert_eq!(second[2], broken);
    assert!(
        second[3].contains("left tentacle") && second[3].contains("error["),
        "{}",
        second[3]
    );
    // Only the valid reply was cached.
    let cached: Vec<_> = std::fs::read_dir(tmp.path().join("cache"))
        .unwrap()
        .collect();
    assert_eq!(cached.len(), 1);
    let text = std::fs::read_to_string(cached[0].as_ref().unwrap().path()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(!v["reply"].as_str().unwrap().contains("tentacle"));
}

#[test]
fn every_failed_attempt_is_listed_when_none_validates() {
    let tmp = tempfile::tempdir().unwrap();
    let broken = valid_pag().replace("person 1, left hand", "person 1, left tentacle");
    let s = serve(vec![
        Answer::Chat(broken.clone()),
        Answer::Chat("no graph, sorry".into()),
    ]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt", "--attempts", "2"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no valid graph after 2 attempts")
            && err.contains("attempt 1:")
            && err.contains("attempt 2:"),
        "{err}"
    );
    assert!(!tmp.path().join("pag.json").exists());
}

#[test]
fn rate_limits_back_off_and_retry() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![
        Answer::Raw(
            429,
            vec![("Retry-After", "0".into())],
            "{\"error\": \"slow down\"}".into(),
        ),
        Answer::Raw(503, vec![], "busy".into()),
        Answer::Chat(valid_pag()),
    ]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
    assert_eq!(code, 0, "{err}");
    let got = s.received.lock().unwrap().clone();
    assert_eq!(got.len(), 3);
    assert_eq!(got[0].body, got[2].body, "a retry repeats the same request");
}

#[test]
fn a_hung_server_hits_the_timeout() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![
        Answer::Hang(Duration::from_secs(20)),
        Answer::Hang(Duration::from_secs(20)),
    ]);
    let start = std::time::Instant::now();
    let (_, err, code) = plan(
        &s,
        tmp.path(),
        &["--no-video-prompt", "--timeout", "0.5", "--retries", "1"],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("timed out") && err.contains("after 2 attempts"),
        "{err}"
    );
    assert!(start.elapsed() < Duration::from_secs(10));
    assert_eq!(s.received.lock().unwrap().len(), 2);
}

#[test]
fn a_body_that_is_not_json_and_a_refused_key_fail_plainly_and_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![Answer::Raw(
        200,
        vec![],
        "<html>gateway</html>".into(),
    )]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
    assert_eq!(code, 2);
    assert!(err.contains("not JSON") && err.contains("<html>"), "{err}");

    let s = serve(vec![Answer::Raw(
        401,
        vec![],
        "{\"error\": {\"message\": \"invalid api key\"}}".into(),
    )]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("HTTP 401") && err.contains("HOIPAGE_LLM_API_KEY"),
        "{err}"
    );
    assert_eq!(s.received.lock().unwrap().len(), 1, "a 401 is not retried");
}

#[test]
fn an_echoed_api_key_is_redacted_from_messages_and_the_cache() {
    let tmp = tempfile::tempdir().unwrap();
    // A 401 that quotes the key whole, and one that quotes a part of it.
    for body in [
        format!("{{\"error\": {{\"message\": \"Incorrect API key provided: {KEY}\"}}}}"),
        format!("{{\"error\": \"bad key {}...\"}}", &KEY[..14]),
    ] {
        let s = serve(vec![Answer::Raw(401, vec![], body)]);
        let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
        assert_eq!(code, 2);
        assert!(err.contains("[redacted]"), "{err}");
        assert!(!err.contains(&KEY[..14]), "{err}");
    }
    // A server error that echoes it, retried until the end: the final message is clean too.
    let s = serve(vec![Answer::Raw(500, vec![], format!("oops {KEY}"))]);
    let (_, err, _) = plan(&s, tmp.path(), &["--no-video-prompt", "--retries", "0"]);
    assert!(err.contains("[redacted]") && !err.contains(KEY), "{err}");
    // A valid reply that echoes it: the cache holds no key.
    let reply = format!("your key was {KEY}\n```json\n{}\n```", valid_pag());
    let s = serve(vec![Answer::Chat(reply)]);
    let (_, err, code) = plan(&s, tmp.path(), &["--no-video-prompt"]);
    assert_eq!(code, 0, "{err}");
    for entry in std::fs::read_dir(tmp.path().join("cache")).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        assert!(!text.contains(KEY) && !text.contains(&KEY[..12]), "{text}");
    }
}

#[test]
fn a_reply_that_stalls_mid_body_is_reported_as_a_timeout() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![
        Answer::Stall(Duration::from_secs(20)),
        Answer::Stall(Duration::from_secs(20)),
    ]);
    let (_, err, code) = plan(
        &s,
        tmp.path(),
        &["--no-video-prompt", "--timeout", "0.5", "--retries", "1"],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("timed out") && !err.contains("not JSON"),
        "{err}"
    );
}

#[test]
fn huge_timeouts_and_backoffs_are_usage_errors_not_panics() {
    let tmp = tempfile::tempdir().unwrap();
    let s = serve(vec![]);
    for extra in [
        ["--timeout", "1e300"],
        ["--backoff", "1e300"],
        ["--timeout=-1", ""],
        ["--backoff", "NaN"],
    ] {
        let extra: Vec<&str> = extra.into_iter().filter(|a| !a.is_empty()).collect();
        let (_, err, code) = plan(&s, tmp.path(), &extra);
        assert_eq!(code, 2, "{extra:?}: {err}");
        let flag = extra[0].split('=').next().unwrap();
        assert!(err.contains(flag) && !err.contains("panicked"), "{err}");
    }
    assert_eq!(s.received.lock().unwrap().len(), 0, "nothing was sent");
}

#[test]
fn a_saved_reply_is_validated_offline() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good.txt");
    std::fs::write(&good, format!("```json\n{}\n```", valid_pag())).unwrap();
    let out = tmp.path().join("pag.json");
    let o = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args([
            "plan",
            "--reply",
            good.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.exists());
    let bad = tmp.path().join("bad.txt");
    std::fs::write(&bad, "nothing here").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_hoipage"))
        .args([
            "plan",
            "--reply",
            bad.to_str().unwrap(),
            "-o",
            tmp.path().join("x.json").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(!tmp.path().join("x.json").exists());
}
