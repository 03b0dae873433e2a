//! The job list: a folder of bundles, a glob, or a JSON Lines file (docs/batch.md, "Jobs").

use crate::error::BatchError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Settings a job may change from the batch's (each `None` keeps the batch's value, which
/// keeps `optimize`'s default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSettings {
    /// Seed of anything sampled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Adam steps per restart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Search paths (restarts) per object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paths: Option<usize>,
    /// Restarts kept per interaction component after the screening.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keep: Option<usize>,
    /// One of the paper's ablations: `pf`, `pc` or `oms`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ablation: Option<String>,
    /// Loss terms left out by name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub without: Vec<String>,
}

/// The keys a job line may set besides `bundle`, `name` and `tags`.
pub const SETTING_KEYS: [&str; 6] = ["seed", "steps", "paths", "keep", "ablation", "without"];

impl JobSettings {
    /// `self` where set, else `base`.
    pub fn over(&self, base: &JobSettings) -> JobSettings {
        JobSettings {
            seed: self.seed.or(base.seed),
            steps: self.steps.or(base.steps),
            paths: self.paths.or(base.paths),
            keep: self.keep.or(base.keep),
            ablation: self.ablation.clone().or_else(|| base.ablation.clone()),
            without: if self.without.is_empty() {
                base.without.clone()
            } else {
                self.without.clone()
            },
        }
    }

    fn check(&self) -> Result<(), String> {
        if let Some(a) = &self.ablation
            && pipeline::optimize::ablation_named(a).is_none()
        {
            return Err(format!(
                "\"ablation\" is {a:?}; expected \"pf\", \"pc\" or \"oms\""
            ));
        }
        if self.steps == Some(0) {
            return Err("\"steps\" is 0; expected at least 1".into());
        }
        if self.paths == Some(0) {
            return Err("\"paths\" is 0; expected at least 1".into());
        }
        Ok(())
    }
}

/// One fit of a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// The job's folder name under the batch's output: unique, `[A-Za-z0-9._+-]`.
    pub name: String,
    /// The bundle folder (absolute).
    pub bundle: PathBuf,
    /// What this job sets itself (merged over the batch's settings when it runs).
    pub settings: JobSettings,
    /// Free fields to group the report by (`{"method": "ours", "prompt": 3}`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub tags: BTreeMap<String, serde_json::Value>,
}

/// Reads the job list `spec`: a folder of bundles (its sub-folders holding `scene.json`, or
/// the folder itself when it is a bundle), a glob of bundle folders (or of their `scene.json`),
/// or a `.jsonl` file with one job per line. Jobs keep the input's order (folders and globs
/// sorted by path).
pub fn read_jobs(spec: &str) -> Result<Vec<Job>, BatchError> {
    let path = Path::new(spec);
    let jobs = if path.is_file() {
        read_json_lines(path)?
    } else if path.is_dir() {
        bundles_in_folder(path)?
            .into_iter()
            .map(plain_job)
            .collect::<Result<_, _>>()?
    } else if spec.contains(['*', '?', '[']) {
        bundles_matching(spec)?
            .into_iter()
            .map(plain_job)
            .collect::<Result<_, _>>()?
    } else {
        return Err(BatchError::Jobs {
            list: path.into(),
            line: None,
            message: "is not a folder of bundles, a glob or a .jsonl file".into(),
        });
    };
    if jobs.is_empty() {
        return Err(BatchError::Jobs {
            list: path.into(),
            line: None,
            message: "holds no job (no folder with a scene.json)".into(),
        });
    }
    check_unique(path, &jobs)?;
    Ok(jobs)
}

/// The jobs of shard `index` of `count`: every `count`-th job, starting at `index`, so that
/// `count` processes cover the list without talking to each other.
pub fn shard(jobs: &[Job], index: usize, count: usize) -> Vec<(usize, &Job)> {
    jobs.iter()
        .enumerate()
        .filter(|(i, _)| i % count.max(1) == index)
        .collect()
}

/// Parses `I/N` (`0 ≤ I < N`).
pub fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (i, n) = text
        .split_once('/')
        .ok_or_else(|| format!("{text:?}: expected I/N, e.g. 0/4"))?;
    let i: usize = i
        .trim()
        .parse()
        .map_err(|_| format!("{text:?}: I is not a whole number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("{text:?}: N is not a whole number"))?;
    if n == 0 || i >= n {
        return Err(format!("{text:?}: expected 0 <= I < N"));
    }
    Ok((i, n))
}

fn is_bundle(dir: &Path) -> bool {
    dir.join("scene.json").is_file()
}

fn bundles_in_folder(dir: &Path) -> Result<Vec<PathBuf>, BatchError> {
    if is_bundle(dir) {
        return Ok(vec![absolute(dir)]);
    }
    let read = std::fs::read_dir(dir).map_err(|e| BatchError::Io {
        path: dir.into(),
        message: e.to_string(),
    })?;
    let mut found: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_bundle(p))
        .map(|p| absolute(&p))
        .collect();
    found.sort();
    Ok(found)
}

fn bundles_matching(pattern: &str) -> Result<Vec<PathBuf>, BatchError> {
    let paths = glob::glob(pattern).map_err(|e| BatchError::Jobs {
        list: pattern.into(),
        line: None,
        message: format!("is not a valid glob: {e}"),
    })?;
    let mut found = Vec::new();
    for p in paths.flatten() {
        let dir = if p.file_name().is_some_and(|n| n == "scene.json") {
            p.parent().map(Path::to_path_buf).unwrap_or_default()
        } else {
            p
        };
        if is_bundle(&dir) {
            found.push(absolute(&dir));
        }
    }
    found.sort();
    found.dedup();
    Ok(found)
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// A job from a bundle alone: named after its folder.
fn plain_job(bundle: PathBuf) -> Result<Job, BatchError> {
    let stem = bundle
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bundle".into());
    Ok(Job {
        name: safe_name(&stem),
        bundle,
        settings: JobSettings::default(),
        tags: BTreeMap::new(),
    })
}

/// A folder name made of `[A-Za-z0-9._+-]` (others become `_`), not starting with a dot.
fn safe_name(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.starts_with('.') || s.is_empty() {
        s.insert(0, '_');
    }
    s
}

fn read_json_lines(path: &Path) -> Result<Vec<Job>, BatchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BatchError::Io {
        path: path.into(),
        message: e.to_string(),
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut jobs = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line_no = k + 1;
        let bad = |message: String| BatchError::Jobs {
            list: path.into(),
            line: Some(line_no),
            message,
        };
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let value: serde_json::Value =
            serde_json::from_str(trimmed).map_err(|e| bad(format!("is not JSON: {e}")))?;
        let serde_json::Value::Object(mut map) = value else {
            return Err(bad("is not a JSON object".into()));
        };
        let bundle = match map.remove("bundle") {
            Some(serde_json::Value::String(b)) => b,
            Some(_) => return Err(bad("\"bundle\" is not a string (a folder path)".into())),
            None => return Err(bad("has no \"bundle\" (the bundle folder)".into())),
        };
        let name = match map.remove("name") {
            None => None,
            Some(serde_json::Value::String(n)) => {
                if n.is_empty() || safe_name(&n) != n {
                    return Err(bad(format!(
                        "\"name\" {n:?} is not a folder name: use letters, digits and . _ + - \
                         (not starting with a dot)"
                    )));
                }
                Some(n)
            }
            Some(_) => return Err(bad("\"name\" is not a string".into())),
        };
        let tags = match map.remove("tags") {
            None => BTreeMap::new(),
            Some(serde_json::Value::Object(t)) => t.into_iter().collect(),
            Some(_) => return Err(bad("\"tags\" is not an object".into())),
        };
        if let Some(k) = map.keys().find(|k| !SETTING_KEYS.contains(&k.as_str())) {
            return Err(bad(format!(
                "unknown key {k:?}; a job has \"bundle\", \"name\", \"tags\" and the settings {}",
                SETTING_KEYS.map(|s| format!("\"{s}\"")).join(", ")
            )));
        }
        let settings: JobSettings = serde_json::from_value(serde_json::Value::Object(map))
            .map_err(|e| bad(format!("a setting has the wrong type: {e}")))?;
        settings.check().map_err(bad)?;
        let bundle = absolute(&base.join(bundle));
        let name = name.unwrap_or_else(|| default_name(&bundle, &settings));
        jobs.push(Job {
            name,
            bundle,
            settings,
            tags,
        });
    }
    Ok(jobs)
}

/// A job line's name when it gives none: the bundle folder's name, then what the line sets
/// (`box-lift-s3-pc`), so that seeds and ablations of one bundle do not collide.
fn default_name(bundle: &Path, s: &JobSettings) -> String {
    let mut name = bundle
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bundle".into());
    if let Some(seed) = s.seed {
        name += &format!("-s{seed}");
    }
    if let Some(steps) = s.steps {
        name += &format!("-steps{steps}");
    }
    if let Some(a) = &s.ablation {
        name += &format!("-{a}");
    }
    if !s.without.is_empty() {
        name += &format!("-without-{}", s.without.join("-"));
    }
    safe_name(&name)
}

fn check_unique(source: &Path, jobs: &[Job]) -> Result<(), BatchError> {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, j) in jobs.iter().enumerate() {
        if let Some(first) = seen.insert(&j.name, i) {
            return Err(BatchError::Jobs {
                list: source.into(),
                line: None,
                message: format!(
                    "jobs {} and {} are both named {:?}; give each a distinct \"name\"",
                    first + 1,
                    i + 1,
                    j.name
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundle(dir: &Path, name: &str) -> PathBuf {
        let b = dir.join(name);
        std::fs::create_dir_all(&b).unwrap();
        std::fs::write(b.join("scene.json"), "{}").unwrap();
        b
    }

    #[test]
    fn folders_globs_and_lines_give_the_same_sorted_bundles() {
        let tmp = tempfile::tempdir().unwrap();
        for n in ["b", "a", "c d"] {
            bundle(tmp.path(), n);
        }
        std::fs::create_dir_all(tmp.path().join("not-a-bundle")).unwrap();
        let folder = read_jobs(tmp.path().to_str().unwrap()).unwrap();
        let names: Vec<&str> = folder.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c_d"]);
        let glob = read_jobs(&format!("{}/*", tmp.path().display())).unwrap();
        assert_eq!(glob, folder);
        let glob_json = read_jobs(&format!("{}/*/scene.json", tmp.path().display())).unwrap();
        assert_eq!(glob_json, folder);
        // one bundle folder is a batch of one
        assert_eq!(
            read_jobs(tmp.path().join("a").to_str().unwrap())
                .unwrap()
                .len(),
            1
        );
    }

    #[test]
    fn job_lines_carry_settings_tags_and_names() {
        let tmp = tempfile::tempdir().unwrap();
        bundle(tmp.path(), "box");
        let lines = tmp.path().join("jobs.jsonl");
        std::fs::write(
            &lines,
            "# comment\n{\"bundle\": \"box\", \"seed\": 3, \"ablation\": \"pc\", \"tags\": {\"method\": \"w/o PC\"}}\n\n\
             {\"bundle\": \"box\", \"name\": \"mine\", \"steps\": 50, \"without\": [\"intersect\"]}\n",
        )
        .unwrap();
        let jobs = read_jobs(lines.to_str().unwrap()).unwrap();
        assert_eq!(jobs.len(), 2);
        assert_eq!(jobs[0].name, "box-s3-pc");
        assert_eq!(jobs[0].settings.seed, Some(3));
        assert_eq!(jobs[0].tags["method"], "w/o PC");
        assert_eq!(jobs[0].bundle, absolute(&tmp.path().join("box")));
        assert_eq!(jobs[1].name, "mine");
        assert_eq!(jobs[1].settings.without, ["intersect"]);
        let merged = jobs[1].settings.over(&JobSettings {
            seed: Some(7),
            steps: Some(600),
            ..JobSettings::default()
        });
        assert_eq!((merged.seed, merged.steps), (Some(7), Some(50)));
    }

    #[test]
    fn bad_job_lines_name_the_file_the_line_and_the_key() {
        let tmp = tempfile::tempdir().unwrap();
        let cases = [
            ("{\"bundle\": \"b\", \"step\": 5}", "unknown key \"step\""),
            ("{\"seed\": 1}", "has no \"bundle\""),
            ("{\"bundle\": 3}", "\"bundle\" is not a string"),
            ("[1, 2]", "is not a JSON object"),
            ("{\"bundle\": \"b\"", "is not JSON"),
            (
                "{\"bundle\": \"b\", \"ablation\": \"xx\"}",
                "expected \"pf\", \"pc\" or \"oms\"",
            ),
            ("{\"bundle\": \"b\", \"seed\": -1}", "wrong type"),
            (
                "{\"bundle\": \"b\", \"name\": \"../up\"}",
                "is not a folder name",
            ),
            ("{\"bundle\": \"b\", \"steps\": 0}", "\"steps\" is 0"),
            (
                "{\"bundle\": \"b\"}\n{\"bundle\": \"b\"}",
                "both named \"b\"",
            ),
        ];
        for (text, want) in cases {
            let f = tmp.path().join("jobs.jsonl");
            std::fs::write(&f, format!("\n{text}\n")).unwrap();
            let e = read_jobs(f.to_str().unwrap()).unwrap_err().to_string();
            assert!(e.contains("jobs.jsonl"), "{text}: {e}");
            assert!(e.contains(want), "{text}: {e}");
            if !want.starts_with("both") {
                assert!(e.contains("line 2"), "{text}: {e}");
            }
        }
        let e = read_jobs(tmp.path().join("nothing").to_str().unwrap()).unwrap_err();
        assert!(e.to_string().contains("not a folder of bundles"), "{e}");
        let empty = tmp.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = read_jobs(empty.to_str().unwrap()).unwrap_err();
        assert!(e.to_string().contains("holds no job"), "{e}");
    }

    #[test]
    fn shards_cover_the_jobs_once() {
        let jobs: Vec<Job> = (0..10)
            .map(|i| Job {
                name: format!("j{i}"),
                bundle: PathBuf::from("/b"),
                settings: JobSettings::default(),
                tags: BTreeMap::new(),
            })
            .collect();
        let mut all: Vec<usize> = (0..3)
            .flat_map(|s| shard(&jobs, s, 3).into_iter().map(|(i, _)| i))
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(parse_shard("2/3"), Ok((2, 3)));
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    proptest::proptest! {
        #[test]
        fn any_line_is_a_job_or_a_located_error(text in "\\PC{0,80}") {
            let tmp = tempfile::tempdir().unwrap();
            let f = tmp.path().join("jobs.jsonl");
            std::fs::write(&f, &text).unwrap();
            match read_jobs(f.to_str().unwrap()) {
                Ok(jobs) => proptest::prop_assert!(!jobs.is_empty()),
                Err(e) => proptest::prop_assert!(e.to_string().contains("jobs.jsonl")),
            }
        }
    }
}
