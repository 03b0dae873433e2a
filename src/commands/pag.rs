//! `hoipage pag …`: part affordance graph tools.

use crate::exit;
use anyhow::{Context, Result};
use bundle::{OutputFile, OutputRules};
use clap::{Args, Subcommand};
use pag::{CheckOptions, CheckOutcome, Severity};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Part affordance graph subcommands.
#[derive(Subcommand)]
pub enum PagCommand {
    /// Check a PAG file or a raw LLM reply and report every problem at once.
    ///
    /// The file may be plain PAG JSON or an LLM reply with the JSON inside prose, code fences
    /// or a `<think>` block. Exit status: 0 valid (warnings allowed), 1 invalid, 2 usage or I/O
    /// error.
    ///
    /// Example:
    ///   hoipage pag check reply.txt --repair -o pag.json
    #[command(verbatim_doc_comment)]
    Check(CheckArgs),
}

/// Flags of `hoipage pag check`.
#[derive(Args)]
pub struct CheckArgs {
    /// The PAG file or raw LLM reply to check.
    pub file: PathBuf,
    /// Repair what has one reading (case, spacing, body-part synonyms, missing nodes,
    /// duplicates, relative stillness on an edge that is not continuous) and report each change.
    /// The schema and every check: docs/pag.md.
    #[arg(long)]
    pub repair: bool,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the (repaired) PAG here in the paper's schema; only when it is valid. Never the
    /// checked file itself.
    #[arg(short, long, value_name = "PAG_JSON")]
    pub output: Option<PathBuf>,
}

/// Runs a `pag` subcommand and returns its exit code.
pub fn run(cmd: PagCommand) -> Result<u8> {
    match cmd {
        PagCommand::Check(args) => check(args),
    }
}

fn check(args: CheckArgs) -> Result<u8> {
    let output = match &args.output {
        Some(out) => Some(OutputFile::create(
            out,
            &OutputRules::new(false, [args.file.clone()]),
        )?),
        None => None,
    };
    let bytes = geom::file::read(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let text = String::from_utf8(bytes)
        .with_context(|| format!("{} is not UTF-8 text", args.file.display()))?;
    let outcome = pag::check(
        &text,
        &CheckOptions {
            repair: args.repair,
        },
    );
    let name = args.file.display().to_string();
    if args.json {
        println!("{}", json_report(&name, &outcome));
    } else {
        print!("{}", text_report(&name, &outcome));
    }
    if let (Some(file), Some(doc)) = (output, &outcome.document)
        && outcome.is_valid()
    {
        let out = file.commit(doc.to_json_string().as_bytes())?;
        if !args.json {
            println!("wrote {}", out.display());
        }
    }
    Ok(if outcome.is_valid() {
        exit::OK
    } else {
        exit::INVALID
    })
}

/// The human-readable report: repairs, then diagnostics, then a summary line.
pub fn text_report(name: &str, outcome: &CheckOutcome) -> String {
    let mut s = String::new();
    for r in &outcome.repairs {
        let _ = writeln!(s, "{r}");
    }
    let (shown, omitted) = pag::report::capped(&outcome.diagnostics, pag::report::SHOWN_PER_CODE);
    for d in shown {
        let _ = writeln!(s, "{d}");
    }
    for (code, n) in omitted {
        let _ = writeln!(s, "{}", pag::report::omitted_line(code, n));
    }
    if let Some(pag) = &outcome.pag {
        let objects: Vec<String> = pag
            .objects
            .iter()
            .map(|o| {
                let motion = match (o.is_translational, o.is_rotational) {
                    (true, true) => "translates and rotates",
                    (true, false) => "translates",
                    (false, true) => "rotates",
                    (false, false) => "static",
                };
                format!("{} ({} parts, {motion})", o.name, o.parts.len())
            })
            .collect();
        let continuous = pag.edges.iter().filter(|e| e.is_continuous).count();
        let still = pag.edges.iter().filter(|e| e.is_rel_static).count();
        let _ = writeln!(
            s,
            "graph: {}; {} {}; {} contact {} ({continuous} continuous, {still} relatively static)",
            objects.join(", "),
            pag.people.len(),
            if pag.people.len() == 1 {
                "person"
            } else {
                "people"
            },
            pag.edges.len(),
            if pag.edges.len() == 1 {
                "edge"
            } else {
                "edges"
            },
        );
    }
    let (e, w) = (outcome.errors(), outcome.warnings());
    let plural = |n: usize, word: &str| format!("{n} {word}{}", if n == 1 { "" } else { "s" });
    let _ = writeln!(
        s,
        "{name}: {}: {}, {}{}",
        if outcome.is_valid() {
            "valid"
        } else {
            "invalid"
        },
        plural(e, "error"),
        plural(w, "warning"),
        if outcome.repairs.is_empty() {
            String::new()
        } else {
            format!(", {}", plural(outcome.repairs.len(), "repair"))
        }
    );
    s
}

/// The machine-readable report.
pub fn json_report(name: &str, outcome: &CheckOutcome) -> String {
    let (shown, omitted) = pag::report::capped(&outcome.diagnostics, pag::report::SHOWN_PER_CODE);
    let value = serde_json::json!({
        "file": name,
        "valid": outcome.is_valid(),
        "errors": outcome.errors(),
        "warnings": outcome.diagnostics.iter().filter(|d| d.severity == Severity::Warning).count(),
        "diagnostics": shown,
        "omitted": omitted.iter().map(|(c, n)| serde_json::json!({"code": c, "count": n})).collect::<Vec<_>>(),
        "repairs": outcome.repairs,
    });
    serde_json::to_string_pretty(&value).expect("a report always serialises")
}
