//! The aggregated report of a batch folder: `report.json`, `report.csv` and a Markdown table
//! (docs/batch.md, "Report").

use crate::error::BatchError;
use crate::run::{EVAL_FILE, JobStatus, read_batch_file, read_record, write_atomic};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Whether a larger value of a metric is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Better {
    /// Larger is better (non-collision, contact, accuracy).
    Higher,
    /// Smaller is better (errors, smoothness, time).
    Lower,
}

/// The report's metrics: key, what it is, and which way is better.
pub const METRICS: [(&str, &str, Better); 17] = [
    ("seconds", "wall time of the job, s", Better::Lower),
    (
        "final_loss",
        "the chosen restart's final loss",
        Better::Lower,
    ),
    (
        "human_smoothness",
        "people's smoothness, m (paper)",
        Better::Lower,
    ),
    (
        "object_smoothness",
        "objects' smoothness, m (paper)",
        Better::Lower,
    ),
    ("non_collision", "non-collision (paper)", Better::Higher),
    ("contact", "contact (paper)", Better::Higher),
    (
        "part_contact_1cm",
        "part contact accuracy at 1 cm",
        Better::Higher,
    ),
    (
        "part_contact_3cm",
        "part contact accuracy at 3 cm",
        Better::Higher,
    ),
    (
        "part_contact_5cm",
        "part contact accuracy at 5 cm",
        Better::Higher,
    ),
    (
        "part_contact_distance_cm",
        "mean part contact distance, cm",
        Better::Lower,
    ),
    (
        "penetration_max_cm",
        "deepest penetration, cm",
        Better::Lower,
    ),
    (
        "rotation_median_deg",
        "median rotation error modulo symmetry (mean over objects), deg",
        Better::Lower,
    ),
    (
        "rotation_worst_deg",
        "worst-frame rotation error modulo symmetry (worst object), deg",
        Better::Lower,
    ),
    (
        "translation_median_cm",
        "median translation error (mean over objects), cm",
        Better::Lower,
    ),
    (
        "translation_worst_cm",
        "worst-frame translation error (worst object), cm",
        Better::Lower,
    ),
    (
        "add_s_median_cm",
        "median ADD-S (mean over objects), cm",
        Better::Lower,
    ),
    (
        "pass_5deg_5cm",
        "frames within 5 deg and 5 cm (mean over objects)",
        Better::Higher,
    ),
];

/// One job's row: its fields (name, status, settings, tags) and metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Name, status, settings and tags as text (what the summary groups by).
    pub fields: BTreeMap<String, String>,
    /// Metric values (absent where unknown: a failed job, no ground truth).
    pub metrics: BTreeMap<String, f64>,
    /// The error of a failed job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// One statistic of a group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Mean over the group's jobs that have the metric.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// The worst value (the largest, or the smallest for a higher-is-better metric).
    pub worst: f64,
    /// How many jobs had it.
    pub count: usize,
}

/// One group of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// The grouping fields' values.
    pub key: BTreeMap<String, String>,
    /// Jobs in the group.
    pub jobs: usize,
    /// Done jobs.
    pub done: usize,
    /// Failed jobs.
    pub failed: usize,
    /// Statistics per metric.
    pub metrics: BTreeMap<String, Stat>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The fields the summary groups by.
    pub group_by: Vec<String>,
    /// Every job of the batch, in list order.
    pub jobs: Vec<Row>,
    /// The summary.
    pub groups: Vec<Group>,
    /// What each metric is.
    pub metric_meaning: BTreeMap<String, String>,
}

fn metric_rows(metrics: &serde_json::Value, into: &mut BTreeMap<String, f64>) {
    let num = |v: &serde_json::Value| v.as_f64();
    let mut put = |k: &str, v: Option<f64>| {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            into.insert(k.into(), v);
        }
    };
    put("human_smoothness", num(&metrics["human_smoothness"]));
    put("object_smoothness", num(&metrics["object_smoothness"]));
    put("non_collision", num(&metrics["non_collision"]));
    put("contact", num(&metrics["contact"]));
    for (i, k) in ["part_contact_1cm", "part_contact_3cm", "part_contact_5cm"]
        .iter()
        .enumerate()
    {
        put(k, num(&metrics["part_contact_accuracy"][i]));
    }
    put(
        "part_contact_distance_cm",
        num(&metrics["part_contact_distance"]).map(|m| m * 100.0),
    );
    put(
        "penetration_max_cm",
        num(&metrics["penetration"]["max_depth_cm"]),
    );
    if let Some(objects) = metrics["pose_errors"].as_array().filter(|a| !a.is_empty()) {
        let field =
            |k: &str| -> Vec<f64> { objects.iter().filter_map(|o| o[k].as_f64()).collect() };
        let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let max = |v: Vec<f64>| v.into_iter().reduce(f64::max);
        put(
            "rotation_median_deg",
            mean(field("rotation_sym_median_deg")),
        );
        put("rotation_worst_deg", max(field("rotation_sym_max_deg")));
        put(
            "translation_median_cm",
            mean(field("translation_median_cm")),
        );
        put("translation_worst_cm", max(field("translation_max_cm")));
        put("add_s_median_cm", mean(field("add_s_median_cm")));
        let pass: Vec<f64> = objects
            .iter()
            .filter_map(|o| {
                o["pass_rates"].as_array()?.iter().find_map(|p| {
                    (p["rotation_deg"].as_f64() == Some(5.0)
                        && p["translation_cm"].as_f64() == Some(5.0))
                    .then(|| p["fraction"].as_f64())
                    .flatten()
                })
            })
            .collect();
        put("pass_5deg_5cm", mean(pass));
    }
}

/// Builds the report of the batch folder `out`, grouping the summary by `group_by` (job fields:
/// `status`, `seed`, `steps`, `paths`, `keep`, `ablation`, `without`, `bundle`, or a tag's
/// name); with no field, one group of every job.
pub fn build_report(out: &Path, group_by: &[String]) -> Result<Report, BatchError> {
    let batch = read_batch_file(out)?;
    let mut rows = Vec::new();
    for job in &batch.jobs {
        let dir = out.join(&job.name);
        let record = read_record(&dir);
        let settings = record
            .as_ref()
            .map(|r| r.settings.clone())
            .unwrap_or_else(|| job.settings.over(&batch.settings));
        let mut fields = BTreeMap::new();
        fields.insert("name".to_string(), job.name.clone());
        fields.insert("bundle".into(), job.bundle.display().to_string());
        let status = match &record {
            Some(r) if r.status == JobStatus::Done => "done",
            Some(_) => "failed",
            None => "pending",
        };
        fields.insert("status".into(), status.into());
        let text = |v: Option<String>| v.unwrap_or_else(|| "default".into());
        fields.insert("seed".into(), text(settings.seed.map(|v| v.to_string())));
        fields.insert("steps".into(), text(settings.steps.map(|v| v.to_string())));
        fields.insert("paths".into(), text(settings.paths.map(|v| v.to_string())));
        fields.insert("keep".into(), text(settings.keep.map(|v| v.to_string())));
        fields.insert(
            "ablation".into(),
            settings.ablation.clone().unwrap_or_else(|| "none".into()),
        );
        fields.insert(
            "without".into(),
            if settings.without.is_empty() {
                "none".into()
            } else {
                settings.without.join("+")
            },
        );
        for (k, v) in &job.tags {
            let t = match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            fields.insert(k.clone(), t);
        }
        let mut metrics = BTreeMap::new();
        let mut error = None;
        if let Some(r) = &record {
            if let Some(s) = r.seconds.get("total_s") {
                metrics.insert("seconds".into(), *s);
            }
            if let Some(l) = r.final_loss {
                metrics.insert("final_loss".into(), l);
            }
            error = r.error.clone();
            if r.status == JobStatus::Done
                && let Ok(bytes) = std::fs::read(dir.join(EVAL_FILE))
                && let Ok(m) = serde_json::from_slice::<serde_json::Value>(&bytes)
            {
                metric_rows(&m, &mut metrics);
            }
        }
        rows.push(Row {
            fields,
            metrics,
            error,
        });
    }
    for g in group_by {
        if rows.first().is_some_and(|r| !r.fields.contains_key(g)) {
            let known: Vec<&String> = rows
                .first()
                .map(|r| r.fields.keys().collect())
                .unwrap_or_default();
            return Err(BatchError::Output {
                path: out.into(),
                message: format!("--group-by {g}: no such job field; fields are {known:?}"),
            });
        }
    }
    let mut groups: BTreeMap<Vec<String>, Vec<&Row>> = BTreeMap::new();
    for r in &rows {
        let key: Vec<String> = group_by
            .iter()
            .map(|g| r.fields.get(g).cloned().unwrap_or_default())
            .collect();
        groups.entry(key).or_default().push(r);
    }
    let groups = groups
        .into_iter()
        .map(|(key, members)| {
            let mut metrics = BTreeMap::new();
            for (m, _, better) in METRICS {
                let mut v: Vec<f64> = members
                    .iter()
                    .filter_map(|r| r.metrics.get(m).copied())
                    .collect();
                if v.is_empty() {
                    continue;
                }
                v.sort_by(f64::total_cmp);
                let n = v.len();
                let median = if n % 2 == 1 {
                    v[n / 2]
                } else {
                    (v[n / 2 - 1] + v[n / 2]) / 2.0
                };
                let worst = match better {
                    Better::Lower => v[n - 1],
                    Better::Higher => v[0],
                };
                metrics.insert(
                    m.to_string(),
                    Stat {
                        mean: v.iter().sum::<f64>() / n as f64,
                        median,
                        worst,
                        count: n,
                    },
                );
            }
            let count = |s: &str| members.iter().filter(|r| r.fields["status"] == s).count();
            Group {
                key: group_by.iter().cloned().zip(key).collect(),
                jobs: members.len(),
                done: count("done"),
                failed: count("failed"),
                metrics,
            }
        })
        .collect();
    Ok(Report {
        group_by: group_by.to_vec(),
        jobs: rows,
        groups,
        metric_meaning: METRICS
            .iter()
            .map(|(k, m, _)| (k.to_string(), m.to_string()))
            .collect(),
    })
}

/// The report as CSV: one row per job, its fields then every metric (empty where unknown).
pub fn to_csv(report: &Report) -> String {
    let fields: Vec<String> = report
        .jobs
        .iter()
        .flat_map(|r| r.fields.keys().cloned())
        .fold(Vec::new(), |mut acc, k| {
            if !acc.contains(&k) {
                acc.push(k);
            }
            acc
        });
    let quote = |s: &str| {
        if s.contains([',', '"', '\n']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    let mut out = String::new();
    let header: Vec<String> = fields
        .iter()
        .cloned()
        .chain(METRICS.iter().map(|(k, _, _)| k.to_string()))
        .chain(["error".to_string()])
        .collect();
    out += &header
        .iter()
        .map(|h| quote(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for r in &report.jobs {
        let mut cells: Vec<String> = fields
            .iter()
            .map(|f| quote(r.fields.get(f).map_or("", String::as_str)))
            .collect();
        cells.extend(
            METRICS
                .iter()
                .map(|(k, _, _)| r.metrics.get(*k).map_or(String::new(), |v| format!("{v}"))),
        );
        cells.push(quote(r.error.as_deref().unwrap_or("")));
        out += &cells.join(",");
        out.push('\n');
    }
    out
}

/// The summary as a Markdown table (the shape of the paper's Tables 1 and 3): one row per
/// group, each metric as "mean (worst)".
pub fn to_markdown(report: &Report) -> String {
    let shown: Vec<(&str, &str)> = [
        ("seconds", "time s"),
        ("non_collision", "NC ↑"),
        ("contact", "contact ↑"),
        ("part_contact_1cm", "PC@1cm ↑"),
        ("part_contact_3cm", "PC@3cm ↑"),
        ("human_smoothness", "smooth H ↓"),
        ("object_smoothness", "smooth O ↓"),
        ("rotation_median_deg", "rot ° ↓"),
        ("translation_median_cm", "trans cm ↓"),
    ]
    .into_iter()
    .filter(|(k, _)| report.groups.iter().any(|g| g.metrics.contains_key(*k)))
    .collect();
    let mut head: Vec<String> = if report.group_by.is_empty() {
        vec!["jobs".into()]
    } else {
        report.group_by.clone()
    };
    head.extend(["done".into(), "failed".into()]);
    head.extend(shown.iter().map(|(_, h)| h.to_string()));
    let mut s = format!("| {} |\n", head.join(" | "));
    s += &format!("|{}\n", "---|".repeat(head.len()));
    for g in &report.groups {
        let mut cells: Vec<String> = if report.group_by.is_empty() {
            vec![format!("all ({})", g.jobs)]
        } else {
            report
                .group_by
                .iter()
                .map(|k| g.key.get(k).cloned().unwrap_or_default())
                .collect()
        };
        cells.push(g.done.to_string());
        cells.push(g.failed.to_string());
        for (k, _) in &shown {
            cells.push(match g.metrics.get(*k) {
                Some(st) => format!("{} ({})", short(st.mean), short(st.worst)),
                None => "–".into(),
            });
        }
        s += &format!("| {} |\n", cells.join(" | "));
    }
    s += "\nEach cell: mean over the group's done jobs (worst job).\n";
    s
}

fn short(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    }
}

/// Builds the report and writes `report.json`, `report.csv` and `report.md` into `out`;
/// returns it.
pub fn write_report(out: &Path, group_by: &[String]) -> Result<Report, BatchError> {
    let report = build_report(out, group_by)?;
    let json = serde_json::to_vec_pretty(&report).map_err(|e| BatchError::io(out, e))?;
    write_atomic(&out.join("report.json"), &json)?;
    write_atomic(&out.join("report.csv"), to_csv(&report).as_bytes())?;
    write_atomic(&out.join("report.md"), to_markdown(&report).as_bytes())?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_and_contact_metrics_are_read_from_an_evaluation() {
        let m = serde_json::json!({
            "human_smoothness": 0.002, "object_smoothness": 0.001, "non_collision": 0.99,
            "contact": 1.0, "part_contact_accuracy": [0.5, 0.75, 1.0],
            "part_contact_distance": 0.012, "penetration": {"max_depth_cm": 0.8},
            "pose_errors": [
                {"rotation_sym_median_deg": 1.0, "rotation_sym_max_deg": 3.0,
                 "translation_median_cm": 2.0, "translation_max_cm": 4.0, "add_s_median_cm": 1.0,
                 "pass_rates": [{"rotation_deg": 2.0, "translation_cm": 2.0, "fraction": 0.0},
                                {"rotation_deg": 5.0, "translation_cm": 5.0, "fraction": 1.0}]},
                {"rotation_sym_median_deg": 3.0, "rotation_sym_max_deg": 9.0,
                 "translation_median_cm": 1.0, "translation_max_cm": 2.0, "add_s_median_cm": 3.0,
                 "pass_rates": [{"rotation_deg": 5.0, "translation_cm": 5.0, "fraction": 0.5}]}
            ]
        });
        let mut out = BTreeMap::new();
        metric_rows(&m, &mut out);
        assert_eq!(out["part_contact_3cm"], 0.75);
        assert!((out["part_contact_distance_cm"] - 1.2).abs() < 1e-12);
        assert_eq!(out["rotation_median_deg"], 2.0);
        assert_eq!(out["rotation_worst_deg"], 9.0);
        assert_eq!(out["translation_worst_cm"], 4.0);
        assert_eq!(out["pass_5deg_5cm"], 0.75);
        // no ground truth: no pose metric
        let mut bare = BTreeMap::new();
        metric_rows(
            &serde_json::json!({"non_collision": 1.0, "pose_errors": null}),
            &mut bare,
        );
        assert_eq!(bare.keys().collect::<Vec<_>>(), ["non_collision"]);
    }

    #[test]
    fn csv_quotes_what_needs_it() {
        let report = Report {
            group_by: vec![],
            jobs: vec![Row {
                fields: [("name".to_string(), "a,b".to_string())].into(),
                metrics: [("seconds".to_string(), 1.5)].into(),
                error: Some("said \"no\"".into()),
            }],
            groups: vec![],
            metric_meaning: BTreeMap::new(),
        };
        let csv = to_csv(&report);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("name,seconds,final_loss"));
        assert!(lines[1].starts_with("\"a,b\",1.5,,"), "{}", lines[1]);
        assert!(lines[1].ends_with(",\"said \"\"no\"\"\""), "{}", lines[1]);
    }
}
