//! Which existing folder a command may replace (docs/outputs.md): hoipage replaces only its own
//! earlier output of the same kind, only when asked to (`--force`), never an input, and never a
//! file it did not write itself.
//!
//! Every folder hoipage writes carries a marker file, [`MARKER_FILE`], naming its kind and every
//! file hoipage put in it. A folder without one, or holding a file the marker does not list (a
//! user's notes, masks added by hand), is never replaced.

use crate::error::BundleError;
use serde::{Deserialize, Serialize};
use std::path::{Component, Path, PathBuf};

/// The marker file in every output folder hoipage writes.
pub const MARKER_FILE: &str = ".hoipage-output.json";

/// Larger marker files are not ours (a marker lists file names only).
const MARKER_MAX_BYTES: u64 = 16 << 20;

/// The kinds of folder hoipage writes; one kind never replaces another.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// A bundle (`hoipage synth`).
    Bundle,
    /// A result folder (`hoipage optimize`).
    Result,
    /// Rendered frames (`hoipage render`).
    Render,
    /// An OBJ sequence (`hoipage export --format obj`).
    ObjSequence,
    /// The 8 object views for a part detector (`hoipage segment --render`).
    SegmentViews,
    /// Labelled surface points (`hoipage segment -o`).
    SegmentLabels,
    /// A demo folder: a bundle and its result (`hoipage demo`).
    Demo,
    /// Everything a metric reads, as arrays (`hoipage eval --inputs`).
    EvalInputs,
}

impl OutputKind {
    /// Every kind.
    pub const ALL: [OutputKind; 8] = [
        OutputKind::Bundle,
        OutputKind::Result,
        OutputKind::Render,
        OutputKind::ObjSequence,
        OutputKind::SegmentViews,
        OutputKind::SegmentLabels,
        OutputKind::Demo,
        OutputKind::EvalInputs,
    ];

    /// The name written into the marker.
    pub fn name(self) -> &'static str {
        match self {
            OutputKind::Bundle => "bundle",
            OutputKind::Result => "result",
            OutputKind::Render => "render",
            OutputKind::ObjSequence => "obj-sequence",
            OutputKind::SegmentViews => "segment-views",
            OutputKind::SegmentLabels => "segment-labels",
            OutputKind::Demo => "demo",
            OutputKind::EvalInputs => "eval-inputs",
        }
    }

    /// The kind named `name` in a marker.
    pub fn from_name(name: &str) -> Option<OutputKind> {
        OutputKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// How messages call it.
    pub fn noun(self) -> &'static str {
        match self {
            OutputKind::Bundle => "bundle",
            OutputKind::Result => "result folder",
            OutputKind::Render => "render folder",
            OutputKind::ObjSequence => "OBJ sequence",
            OutputKind::SegmentViews => "segment views folder",
            OutputKind::SegmentLabels => "segment labels folder",
            OutputKind::Demo => "demo folder",
            OutputKind::EvalInputs => "evaluation inputs folder",
        }
    }
}

/// What the caller allows when the output folder exists.
#[derive(Debug, Clone, Default)]
pub struct OutputRules {
    /// Replace an earlier hoipage output of the same kind (`--force`).
    pub force: bool,
    /// The command's inputs: the output may be neither one of them nor a folder holding one.
    pub inputs: Vec<PathBuf>,
}

impl OutputRules {
    /// Rules with `force` and these inputs.
    pub fn new(force: bool, inputs: impl IntoIterator<Item = PathBuf>) -> OutputRules {
        OutputRules {
            force,
            inputs: inputs.into_iter().collect(),
        }
    }
}

/// The marker's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// The kind, [`OutputKind::name`].
    pub hoipage_output: String,
    /// The hoipage version that wrote the folder.
    pub hoipage_version: String,
    /// Every file hoipage wrote, relative, with `/`.
    #[serde(default)]
    pub files: Vec<String>,
}

/// What is at an output location before writing.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Existing {
    /// Nothing: a new folder.
    Nothing,
    /// An empty folder (nothing is lost by replacing it).
    EmptyFolder,
    /// An earlier output of the same kind that holds only files hoipage wrote.
    Earlier,
}

fn err(target: &Path, message: impl Into<String>) -> BundleError {
    BundleError {
        file: target.to_path_buf(),
        key: None,
        message: message.into(),
    }
}

/// Checks that a single output file may be written at `path` under `rules`: it may not be one of
/// the inputs (or a folder holding one), a folder, a link or a device. An existing regular file
/// is replaced, as by any command-line tool's `-o`, so `rules.force` plays no part for files
/// (docs/outputs.md, "Files").
pub fn check_file_target(path: &Path, rules: &OutputRules) -> Result<(), BundleError> {
    let resolved =
        resolve(path).map_err(|e| err(path, format!("cannot resolve the output path: {e}")))?;
    for input in &rules.inputs {
        if resolve(input).is_ok_and(|i| i == resolved || i.starts_with(&resolved)) {
            return Err(err(
                path,
                format!(
                    "is this command's input ({}); hoipage never writes over its input: give another output",
                    input.display()
                ),
            ));
        }
    }
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(err(
            path,
            format!("cannot inspect the output location: {e}"),
        )),
        Ok(m) if m.is_dir() => Err(err(
            path,
            "is a folder; this command writes a file: give a file name",
        )),
        Ok(m) if m.file_type().is_symlink() => Err(err(
            path,
            "is a symbolic link; hoipage does not replace links: give another file name",
        )),
        Ok(m) if !m.is_file() => Err(err(path, "is not a regular file; give another file name")),
        Ok(_) => Ok(()),
    }
}

/// `path` made absolute with symbolic links resolved, also when its last components do not exist
/// yet (they are appended to the nearest existing ancestor, `.` and `..` resolved by name).
pub fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let abs = std::path::absolute(path)?;
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        match existing.canonicalize() {
            Ok(c) => {
                let mut out = c;
                for comp in rest.iter().rev() {
                    match comp {
                        Component::ParentDir => {
                            out.pop();
                        }
                        Component::CurDir => {}
                        other => out.push(other.as_os_str()),
                    }
                }
                return Ok(out);
            }
            Err(_) => {
                let Some(parent) = existing.parent() else {
                    return Ok(abs);
                };
                if let Some(last) = existing.components().next_back() {
                    rest.push(last);
                }
                existing = parent;
            }
        }
    }
}

/// Every file under `dir` (not following links), relative with `/`, sorted; links and other
/// non-folders count as files. Stops after `limit` entries (then unsorted).
fn list_files(dir: &Path, limit: usize) -> std::io::Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((d, prefix)) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().to_string();
            let rel = if prefix.is_empty() {
                name
            } else {
                format!("{prefix}/{name}")
            };
            if entry.file_type()?.is_dir() {
                stack.push((entry.path(), rel));
            } else {
                out.push(rel);
                if out.len() >= limit {
                    return Ok(out);
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Every file hoipage put in a finished folder, for its marker.
pub(crate) fn files_for_marker(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut files = list_files(dir, usize::MAX)?;
    files.retain(|f| f != MARKER_FILE);
    Ok(files)
}

/// The JSON in `path` when it is a regular file (not a link) of at most [`MARKER_MAX_BYTES`].
fn small_json<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    if !meta.is_file() || meta.len() > MARKER_MAX_BYTES {
        return None;
    }
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// The marker of a folder, when it has a readable one.
pub fn read_marker(dir: &Path) -> Option<Marker> {
    small_json(&dir.join(MARKER_FILE))
}

impl Marker {
    /// The marker file's text.
    pub(crate) fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).expect("a marker serialises");
        text.push('\n');
        text
    }
}

/// Adds files that a command wrote into an existing hoipage folder (`lift`, `align` and
/// `segment --bundle` write into a bundle) to its marker, so that the folder still counts as
/// hoipage's own. Folders without a marker (a user's bundle) are left as they are.
pub fn record_written(dir: &Path, rels: &[&str]) -> std::io::Result<()> {
    let Some(mut marker) = read_marker(dir) else {
        return Ok(());
    };
    for r in rels {
        let r = r.trim_start_matches("./").to_string();
        if !marker.files.contains(&r) {
            marker.files.push(r);
        }
    }
    marker.files.sort();
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    std::io::Write::write_all(&mut tmp, marker.to_json().as_bytes())?;
    tmp.persist(dir.join(MARKER_FILE)).map_err(|e| e.error)?;
    Ok(())
}

/// The files of a result folder written before markers existed (`result.json` names them all).
fn legacy_result_files(dir: &Path) -> Option<Vec<String>> {
    let v: serde_json::Value = small_json(&dir.join("result.json"))?;
    v.get("hoipage_result")?;
    let mut files = vec!["result.json".to_string()];
    files.push(v.get("poses")?.as_str()?.to_string());
    for r in v.get("restarts")?.as_array()? {
        files.push(r.get("poses")?.as_str()?.to_string());
    }
    Some(files)
}

/// A short list of names for a message: `a, b, c and 4 more`, or `a, b, c and more` when
/// `names` is itself only the start of a longer list (`complete` false).
fn some_names(names: &[String], complete: bool) -> String {
    let shown: Vec<&str> = names.iter().take(3).map(|s| s.as_str()).collect();
    match (names.len() > 3, complete) {
        (false, _) => shown.join(", "),
        (true, true) => format!("{} and {} more", shown.join(", "), names.len() - 3),
        (true, false) => format!("{} and more", shown.join(", ")),
    }
}

/// Checks that `target` (as given by the user) may receive a new `kind` output under `rules`;
/// `resolved` is [`resolve`]d `target`.
pub(crate) fn check_target(
    target: &Path,
    resolved: &Path,
    kind: OutputKind,
    rules: &OutputRules,
) -> Result<Existing, BundleError> {
    if resolved.parent().is_none() {
        return Err(err(target, "is the file system root; give a new folder"));
    }
    for input in &rules.inputs {
        let Ok(input_resolved) = resolve(input) else {
            continue;
        };
        if input_resolved == resolved {
            return Err(err(
                target,
                format!(
                    "is this command's input ({}); hoipage never writes over its input: give a new folder",
                    input.display()
                ),
            ));
        }
        if input_resolved.starts_with(resolved) {
            return Err(err(
                target,
                format!(
                    "contains this command's input ({}); hoipage never replaces a folder that holds its input: give a new folder",
                    input.display()
                ),
            ));
        }
    }
    let meta = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Existing::Nothing),
        Err(e) => {
            return Err(err(
                target,
                format!("cannot inspect the output location: {e}"),
            ));
        }
    };
    if meta.file_type().is_symlink() {
        return Err(err(
            target,
            "is a symbolic link; hoipage does not replace links: give a new folder",
        ));
    }
    if !meta.is_dir() {
        return Err(err(
            target,
            format!(
                "exists and is a file, not a {}; hoipage does not replace it: give a new folder",
                kind.noun()
            ),
        ));
    }
    let marker = read_marker(target)
        .map(|m| (OutputKind::from_name(&m.hoipage_output), m.files))
        .or_else(|| legacy_result_files(target).map(|files| (Some(OutputKind::Result), files)));
    let Some((found_kind, listed)) = marker else {
        let some = list_files(target, 4)
            .map_err(|e| err(target, format!("cannot read the existing folder: {e}")))?;
        let empty =
            some.is_empty() && std::fs::read_dir(target).is_ok_and(|mut d| d.next().is_none());
        if empty {
            return Ok(Existing::EmptyFolder);
        }
        return Err(err(
            target,
            format!(
                "exists and was not written by hoipage (it holds {}); hoipage replaces only its own earlier output: give a new folder",
                if some.is_empty() {
                    "only empty folders".to_string()
                } else {
                    some_names(&some, false)
                }
            ),
        ));
    };
    match found_kind {
        Some(k) if k == kind => {}
        Some(k) => {
            return Err(err(
                target,
                format!(
                    "holds a hoipage {}, not a {}; one kind of output never replaces another: give a new folder",
                    k.noun(),
                    kind.noun()
                ),
            ));
        }
        None => {
            return Err(err(
                target,
                "holds a hoipage output of a kind this version does not know; give a new folder",
            ));
        }
    }
    let present = list_files(target, usize::MAX)
        .map_err(|e| err(target, format!("cannot read the existing folder: {e}")))?;
    let foreign: Vec<String> = present
        .into_iter()
        .filter(|f| f != MARKER_FILE && !listed.contains(f))
        .collect();
    if !foreign.is_empty() {
        return Err(err(
            target,
            format!(
                "holds an earlier hoipage {} but also files hoipage did not write ({}); it is not replaced: move them away or give a new folder",
                kind.noun(),
                some_names(&foreign, true)
            ),
        ));
    }
    if !rules.force {
        return Err(err(
            target,
            format!(
                "holds an earlier hoipage {}; give --force to replace it, or a new folder",
                kind.noun()
            ),
        ));
    }
    Ok(Existing::Earlier)
}

/// An exclusive claim on an output location for the time of one write (`.NAME.lock` beside it),
/// so that two runs into the same folder cannot both succeed. Released (and its file removed)
/// on drop; a crashed run's claim ends with its process.
#[derive(Debug)]
pub(crate) struct OutputLock {
    path: PathBuf,
    file: Option<std::fs::File>,
}

impl OutputLock {
    /// Claims `target` (resolved); fails at once when another run holds it.
    pub(crate) fn acquire(target: &Path, shown: &Path) -> Result<OutputLock, BundleError> {
        let (parent, name) = parent_and_name(target);
        let path = parent.join(format!(".{name}.lock"));
        for _ in 0..8 {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(|e| {
                    err(
                        shown,
                        format!("cannot create the lock file {}: {e}", path.display()),
                    )
                })?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(err(
                        shown,
                        format!(
                            "another hoipage run is writing this output now (it holds {}); wait for it or give another folder",
                            path.display()
                        ),
                    ));
                }
                // File systems without locks: go on without the claim.
                Err(std::fs::TryLockError::Error(_)) => {}
            }
            // The file may have been removed by the run that held it just before we locked it:
            // the claim counts only when the path still names the file we hold.
            if same_file(&file, &path) {
                return Ok(OutputLock {
                    path,
                    file: Some(file),
                });
            }
        }
        Err(err(
            shown,
            format!("cannot claim the lock file {}", path.display()),
        ))
    }
}

#[cfg(unix)]
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &std::fs::File, path: &Path) -> bool {
    path.exists()
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Remove the file while still holding it, then release it by closing.
        let _ = std::fs::remove_file(&self.path);
        drop(self.file.take());
    }
}

/// The parent folder and the last name of a resolved path.
pub(crate) fn parent_and_name(target: &Path) -> (PathBuf, String) {
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    (parent, name)
}

/// Removes `.NAME.partial-*` and `.NAME.old-*` folders that earlier interrupted runs into
/// `target` left beside it. Only folders holding hoipage's marker, or nothing, are removed; the
/// caller holds the target's lock, so none of them belongs to a running write.
pub(crate) fn remove_stale(target: &Path) -> Vec<PathBuf> {
    let (parent, name) = parent_and_name(target);
    let partial = format!(".{name}.partial-");
    let old = format!(".{name}.old-");
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return removed;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name().to_string_lossy().to_string();
        if !(file_name.starts_with(&partial) || file_name.starts_with(&old)) {
            continue;
        }
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if !is_dir {
            continue;
        }
        let ours = std::fs::symlink_metadata(path.join(MARKER_FILE)).is_ok_and(|m| m.is_file())
            || std::fs::read_dir(&path).is_ok_and(|mut d| d.next().is_none());
        if ours && std::fs::remove_dir_all(&path).is_ok() {
            removed.push(path);
        }
    }
    removed.sort();
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_handles_missing_tails_and_dot_dot() {
        let root = tempfile::tempdir().unwrap();
        let base = root.path().canonicalize().unwrap();
        std::fs::create_dir(base.join("a")).unwrap();
        assert_eq!(resolve(&base.join("a/b/c")).unwrap(), base.join("a/b/c"));
        assert_eq!(resolve(&base.join("a/x/../y")).unwrap(), base.join("a/y"));
        assert_eq!(resolve(&base.join("a/./z")).unwrap(), base.join("a/z"));
    }

    #[test]
    fn files_written_in_place_join_the_marker() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("b");
        let w = crate::AtomicDir::new(&target, OutputKind::Bundle).unwrap();
        w.write("scene.json", b"{}").unwrap();
        w.commit().unwrap();
        std::fs::create_dir(target.join("observed")).unwrap();
        std::fs::write(target.join("observed/x.npz"), b"z").unwrap();
        // Unrecorded, the file makes the folder the user's.
        let force = OutputRules::new(true, []);
        assert!(crate::AtomicDir::create(&target, OutputKind::Bundle, &force).is_err());
        record_written(&target, &["observed/x.npz", "scene.json"]).unwrap();
        assert_eq!(
            read_marker(&target).unwrap().files,
            vec!["observed/x.npz", "scene.json"]
        );
        crate::AtomicDir::create(&target, OutputKind::Bundle, &force)
            .unwrap()
            .commit()
            .unwrap();
        // A folder without a marker stays without one.
        let mine = root.path().join("mine");
        std::fs::create_dir(&mine).unwrap();
        record_written(&mine, &["a"]).unwrap();
        assert!(read_marker(&mine).is_none() && !mine.join(MARKER_FILE).exists());
    }

    #[test]
    fn names_are_shortened_in_messages() {
        let n: Vec<String> = (0..5).map(|i| format!("f{i}")).collect();
        assert_eq!(some_names(&n, true), "f0, f1, f2 and 2 more");
        assert_eq!(some_names(&n[..4], false), "f0, f1, f2 and more");
        assert_eq!(some_names(&n[..2], true), "f0, f1");
    }

    #[test]
    fn kinds_round_trip_by_name() {
        for k in OutputKind::ALL {
            assert_eq!(OutputKind::from_name(k.name()), Some(k));
        }
        assert_eq!(OutputKind::from_name("thesis"), None);
    }
}
