//! `hoipage plan`: a part affordance graph (and the long video prompt) from any
//! OpenAI-compatible LLM, validated and repaired in a feedback loop (docs/plan.md).

use anyhow::{Context, Result, anyhow, bail};
use bundle::{OutputFile, OutputRules};
use clap::Args;
use plan::client::ChatSettings;
use plan::{PlanRequest, PlanSettings};
use std::path::PathBuf;
use std::time::Duration;

/// Flags of `hoipage plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Object names, comma-separated (as the bundle will name them).
    #[arg(long, value_delimiter = ',', required_unless_present = "reply")]
    pub objects: Vec<String>,
    /// The interaction in a sentence.
    #[arg(long, required_unless_present = "reply")]
    pub prompt: Option<String>,
    /// Where to write the graph (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Where to write the video prompt [default: OUTPUT with extension .video.txt].
    #[arg(long)]
    pub video_prompt: Option<PathBuf>,
    /// Do not ask for the video prompt.
    #[arg(long)]
    pub no_video_prompt: bool,
    /// OpenAI-compatible endpoint [env: HOIPAGE_LLM_ENDPOINT; default `https://api.deepseek.com/v1`].
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Model [env: HOIPAGE_LLM_MODEL; default deepseek-reasoner].
    #[arg(long)]
    pub model: Option<String>,
    /// Sampling temperature [env: HOIPAGE_LLM_TEMPERATURE; default 0.6].
    #[arg(long)]
    pub temperature: Option<f64>,
    /// Time limit of one request in seconds [env: HOIPAGE_LLM_TIMEOUT; default 300].
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Replies tried in all before giving up (the first and its corrections).
    #[arg(long, default_value_t = 3)]
    pub attempts: usize,
    /// Retries after transport errors, HTTP 429 and 5xx.
    #[arg(long, default_value_t = 4)]
    pub retries: usize,
    /// First back-off delay in seconds (doubles each retry; Retry-After wins).
    #[arg(long, default_value_t = 1.0)]
    pub backoff: f64,
    /// Do not repair replies (case, spacing, body-part synonyms, …) before validating.
    #[arg(long)]
    pub no_repair: bool,
    /// Neither read nor write the cache of validated replies.
    #[arg(long)]
    pub no_cache: bool,
    /// Cache folder [env: HOIPAGE_CACHE_DIR; default $XDG_CACHE_HOME/hoipage/plan].
    #[arg(long)]
    pub cache_dir: Option<PathBuf>,
    /// Validate a saved reply instead of asking (no network).
    #[arg(long, value_name = "FILE")]
    pub reply: Option<PathBuf>,
}

fn env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}

fn default_cache() -> Option<PathBuf> {
    if let Some(d) = env("HOIPAGE_CACHE_DIR") {
        return Some(PathBuf::from(d));
    }
    let base = env("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| env("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("hoipage").join("plan"))
}

/// Runs the command.
pub fn run(args: PlanArgs) -> Result<u8> {
    let repair = !args.no_repair;
    let video_path = args
        .video_prompt
        .clone()
        .unwrap_or_else(|| args.output.with_extension("video.txt"));
    // Checked before any request is sent.
    let rules = OutputRules::new(false, args.reply.iter().cloned());
    let output = OutputFile::create(&args.output, &rules)?;
    let video_output = if args.reply.is_none() && !args.no_video_prompt {
        Some(OutputFile::create(&video_path, &rules)?)
    } else {
        None
    };
    if let Some(file) = &args.reply {
        let text = geom::file::read_to_string(file)
            .with_context(|| format!("cannot read {}", file.display()))?;
        return match plan::check_reply(&text, repair) {
            Ok(doc) => {
                output.commit(serde_json::to_string_pretty(&doc)?.as_bytes())?;
                eprintln!("{}: valid; wrote {}", file.display(), args.output.display());
                Ok(crate::exit::OK)
            }
            Err(report) => {
                eprintln!("{}: invalid:\n  {}", file.display(), report.join("\n  "));
                Ok(crate::exit::INVALID)
            }
        };
    }
    let prompt = args
        .prompt
        .clone()
        .ok_or_else(|| anyhow!("--prompt is required"))?;
    let objects: Vec<String> = args
        .objects
        .iter()
        .map(|o| o.trim().to_string())
        .filter(|o| !o.is_empty())
        .collect();
    if objects.is_empty() {
        bail!("--objects: give at least one object name");
    }
    let parse_f64 = |name: &str| -> Result<Option<f64>> {
        env(name)
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|_| anyhow!("{name}={v:?}: expected a number"))
            })
            .transpose()
    };
    let temperature = match args.temperature {
        Some(t) => t,
        None => parse_f64("HOIPAGE_LLM_TEMPERATURE")?.unwrap_or(0.6),
    };
    let timeout = match args.timeout {
        Some(t) => t,
        None => parse_f64("HOIPAGE_LLM_TIMEOUT")?.unwrap_or(300.0),
    };
    // Checked before Duration sees them (it panics on values it cannot hold).
    if !(timeout.is_finite() && timeout > 0.0 && timeout <= 86_400.0) {
        bail!("--timeout {timeout}: expected seconds above 0, at most 86400 (a day)");
    }
    if !(args.backoff.is_finite() && args.backoff >= 0.0 && args.backoff <= 600.0) {
        bail!("--backoff {}: expected seconds from 0 to 600", args.backoff);
    }
    let settings = PlanSettings {
        chat: ChatSettings {
            endpoint: args
                .endpoint
                .clone()
                .or_else(|| env("HOIPAGE_LLM_ENDPOINT"))
                .unwrap_or_else(|| "https://api.deepseek.com/v1".into()),
            model: args
                .model
                .clone()
                .or_else(|| env("HOIPAGE_LLM_MODEL"))
                .unwrap_or_else(|| "deepseek-reasoner".into()),
            temperature,
            timeout: Duration::from_secs_f64(timeout),
            api_key: env("HOIPAGE_LLM_API_KEY").or_else(|| env("OPENAI_API_KEY")),
            retries: args.retries,
            backoff: Duration::from_secs_f64(args.backoff),
        },
        attempts: args.attempts,
        repair,
        cache: if args.no_cache {
            None
        } else {
            args.cache_dir.clone().or_else(default_cache)
        },
        video_prompt: !args.no_video_prompt,
    };
    let outcome = plan::plan(&PlanRequest { objects, prompt }, &settings)?;
    for line in &outcome.log {
        eprintln!("{line}");
    }
    output.commit(serde_json::to_string_pretty(&outcome.pag_json)?.as_bytes())?;
    eprintln!("wrote {}", args.output.display());
    if let (Some(v), Some(file)) = (&outcome.video_prompt, video_output) {
        let path = file.commit(format!("{v}\n").as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    eprintln!(
        "{} request(s) sent, {} answered from the cache",
        outcome.requests, outcome.cache_hits
    );
    Ok(crate::exit::OK)
}
