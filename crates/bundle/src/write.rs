//! Writing outputs atomically under the output policy ([`crate::output`]): a folder goes into a
//! temporary sibling folder that is renamed into place at the end ([`AtomicDir`]), a single file
//! into a temporary sibling file ([`OutputFile`]), so a failed or interrupted write never leaves
//! a partial bundle, result or file behind.

use crate::npy::{NpyElement, NpzWriter, encode_npy};
use crate::output::{
    Existing, MARKER_FILE, Marker, OutputKind, OutputLock, OutputRules, check_file_target,
    check_target, files_for_marker, parent_and_name, remove_stale, resolve,
};
use std::path::{Path, PathBuf};

/// A folder being written; nothing appears at its target until [`AtomicDir::commit`].
///
/// Opening one checks the output policy ([`crate::output`]), claims the target against
/// concurrent runs, removes stale partial folders of earlier interrupted runs, and proves the
/// location writable, all before the caller's long work starts.
#[derive(Debug)]
pub struct AtomicDir {
    resolved: PathBuf,
    shown: PathBuf,
    kind: OutputKind,
    temp: Option<tempfile::TempDir>,
    replace: Existing,
    removed_stale: Vec<PathBuf>,
    _lock: OutputLock,
}

fn io(path: &Path, e: std::io::Error) -> crate::BundleError {
    crate::BundleError {
        file: path.to_path_buf(),
        key: None,
        message: format!("cannot write: {e}"),
    }
}

impl AtomicDir {
    /// Starts writing a `kind` folder at `target` under `rules` (its parent is created when
    /// missing). Fails, writing nothing, when the policy forbids the target.
    pub fn create(
        target: &Path,
        kind: OutputKind,
        rules: &OutputRules,
    ) -> Result<AtomicDir, crate::BundleError> {
        let resolved = resolve(target).map_err(|e| io(target, e))?;
        check_target(target, &resolved, kind, rules)?;
        let (parent, name) = parent_and_name(&resolved);
        std::fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
        let lock = OutputLock::acquire(&resolved, target)?;
        // Checked again under the claim: another run may have finished in between.
        let replace = check_target(target, &resolved, kind, rules)?;
        let removed_stale = remove_stale(&resolved);
        let temp = tempfile::Builder::new()
            .prefix(&format!(".{name}.partial-"))
            .tempdir_in(&parent)
            .map_err(|e| io(&parent, e))?;
        let dir = AtomicDir {
            resolved,
            shown: target.to_path_buf(),
            kind,
            temp: Some(temp),
            replace,
            removed_stale,
            _lock: lock,
        };
        // The marker goes in first: it proves the location writable, and it lets a later run
        // recognise this folder as ours if the process dies before the commit.
        dir.write_marker(&[])?;
        Ok(dir)
    }

    /// Starts writing a new `kind` folder at `target`, which must not hold anything yet (no
    /// `--force`, no inputs to protect).
    pub fn new(target: &Path, kind: OutputKind) -> Result<AtomicDir, crate::BundleError> {
        AtomicDir::create(target, kind, &OutputRules::default())
    }

    /// The folder as the user named it.
    pub fn target(&self) -> &Path {
        &self.shown
    }

    /// Stale partial folders of earlier interrupted runs that opening this one removed.
    pub fn removed_stale(&self) -> &[PathBuf] {
        &self.removed_stale
    }

    /// Whether the commit replaces an earlier output of the same kind.
    pub fn replaces_earlier(&self) -> bool {
        self.replace == Existing::Earlier
    }

    /// The temporary folder being filled (for writers that take a folder).
    pub fn root(&self) -> &Path {
        self.temp.as_ref().expect("not committed").path()
    }

    /// Where a relative path lands while writing.
    pub fn path(&self, rel: &str) -> PathBuf {
        self.root().join(rel)
    }

    fn write_marker(&self, files: &[String]) -> Result<(), crate::BundleError> {
        let marker = Marker {
            hoipage_output: self.kind.name().to_string(),
            hoipage_version: env!("CARGO_PKG_VERSION").to_string(),
            files: files.to_vec(),
        };
        self.write(MARKER_FILE, marker.to_json().as_bytes())
    }

    fn prepare(&self, rel: &str) -> Result<PathBuf, crate::BundleError> {
        let p = self.path(rel);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
        }
        Ok(p)
    }

    /// Writes bytes.
    pub fn write(&self, rel: &str, bytes: &[u8]) -> Result<(), crate::BundleError> {
        let p = self.prepare(rel)?;
        std::fs::write(&p, bytes).map_err(|e| io(&self.shown.join(rel), e))
    }

    /// Writes an `.npy` array.
    pub fn write_npy<T: NpyElement>(
        &self,
        rel: &str,
        shape: &[usize],
        data: &[T],
    ) -> Result<(), crate::BundleError> {
        self.write(rel, &encode_npy(shape, data))
    }

    /// Writes an `.npz` archive.
    pub fn write_npz(&self, rel: &str, npz: &NpzWriter) -> Result<(), crate::BundleError> {
        self.write(rel, &npz.finish())
    }

    /// Writes pretty JSON.
    pub fn write_json<T: serde::Serialize>(
        &self,
        rel: &str,
        value: &T,
    ) -> Result<(), crate::BundleError> {
        let mut s = serde_json::to_string_pretty(value).expect("serialisable");
        s.push('\n');
        self.write(rel, s.as_bytes())
    }

    /// Moves the folder into place (replacing the earlier output the policy allowed) and
    /// returns the target as the user named it.
    pub fn commit(mut self) -> Result<PathBuf, crate::BundleError> {
        let files = files_for_marker(self.root()).map_err(|e| io(&self.shown, e))?;
        self.write_marker(&files)?;
        let temp = self.temp.take().expect("committed once").keep();
        let kept = |e: std::io::Error| crate::BundleError {
            file: self.shown.clone(),
            key: None,
            message: format!(
                "cannot move the output into place ({e}); it is kept in {} until the next run into the same folder",
                temp.display()
            ),
        };
        match self.replace {
            Existing::Nothing => std::fs::rename(&temp, &self.resolved).map_err(kept)?,
            Existing::EmptyFolder => {
                // Fails if something appeared in it meanwhile: then nothing is replaced.
                std::fs::remove_dir(&self.resolved).map_err(kept)?;
                std::fs::rename(&temp, &self.resolved).map_err(kept)?;
            }
            Existing::Earlier => {
                // Files may have been added to the earlier output while this one was written.
                let rules = OutputRules::new(true, []);
                if let Err(e) = check_target(&self.shown, &self.resolved, self.kind, &rules) {
                    return Err(crate::BundleError {
                        message: format!(
                            "{}; the new output is kept in {} until the next run into the same folder",
                            e.message,
                            temp.display()
                        ),
                        ..e
                    });
                }
                let (parent, name) = parent_and_name(&self.resolved);
                let old = parent.join(format!(".{name}.old-{}", std::process::id()));
                std::fs::rename(&self.resolved, &old).map_err(kept)?;
                if let Err(e) = std::fs::rename(&temp, &self.resolved) {
                    let _ = std::fs::rename(&old, &self.resolved);
                    return Err(kept(e));
                }
                let _ = std::fs::remove_dir_all(&old);
            }
        }
        Ok(self.shown.clone())
    }
}

/// One file being written; nothing appears at its path until [`OutputFile::commit`].
///
/// Opening one checks the file policy ([`crate::output::check_file_target`]) for a file the user
/// named, and proves the folder writable by creating the temporary file beside the target, all
/// before the caller's work starts.
#[derive(Debug)]
pub struct OutputFile {
    shown: PathBuf,
    temp: tempfile::NamedTempFile,
}

impl OutputFile {
    /// Starts writing the user-named output file `path` under `rules` (never an input, a
    /// folder, a link or a device; an existing regular file is replaced at the commit).
    pub fn create(path: &Path, rules: &OutputRules) -> Result<OutputFile, crate::BundleError> {
        check_file_target(path, rules)?;
        OutputFile::in_place(path)
    }

    /// Starts writing `path` inside a folder hoipage writes into by design (a bundle that lift,
    /// align or segment update, a folder being filled): no policy check beyond writability.
    pub fn in_place(path: &Path) -> Result<OutputFile, crate::BundleError> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let temp = tempfile::Builder::new()
            .prefix(".hoipage-")
            .tempfile_in(dir)
            .map_err(|e| {
                crate::BundleError::new(
                    path,
                    None,
                    format!("cannot create a temporary file in {}: {e}", dir.display()),
                )
            })?;
        Ok(OutputFile {
            shown: path.to_path_buf(),
            temp,
        })
    }

    /// Writes `bytes` and moves the file into place (replacing an existing file).
    pub fn commit(mut self, bytes: &[u8]) -> Result<PathBuf, crate::BundleError> {
        use std::io::Write;
        let shown = self.shown.clone();
        self.temp
            .write_all(bytes)
            .and_then(|()| self.temp.flush())
            .map_err(|e| io(&shown, e))?;
        // A temporary file is private (0600); the output is an ordinary file like any other.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = self
                .temp
                .as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        self.temp.persist(&shown).map_err(|e| {
            crate::BundleError::new(
                &shown,
                None,
                format!("cannot move the output into place: {}", e.error),
            )
        })?;
        Ok(shown)
    }
}

/// Writes `bytes` to `path` inside a folder hoipage writes into by design, atomically
/// ([`OutputFile::in_place`], then [`OutputFile::commit`]).
pub fn write_in_place(path: &Path, bytes: &[u8]) -> Result<(), crate::BundleError> {
    OutputFile::in_place(path)?.commit(bytes).map(|_| ())
}

/// A file-name-safe form of an object or person name for files inside a bundle (`person 1` →
/// `person_1`): ASCII letters, digits and `-` stay, everything else becomes `_`.
pub fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    fn force() -> OutputRules {
        OutputRules::new(true, [])
    }

    #[test]
    fn nothing_appears_until_commit_and_dropping_cleans_up() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let w = AtomicDir::new(&target, OutputKind::Result).unwrap();
        w.write("a/b.txt", b"hi").unwrap();
        assert!(!target.exists());
        drop(w);
        assert!(
            names(root.path()).is_empty(),
            "a dropped write leaves nothing"
        );
        let w = AtomicDir::new(&target, OutputKind::Result).unwrap();
        w.write_npy("x.npy", &[2], &[1.0f64, 2.0]).unwrap();
        w.commit().unwrap();
        assert!(target.join("x.npy").exists());
        let marker = crate::output::read_marker(&target).unwrap();
        assert_eq!(marker.hoipage_output, "result");
        assert_eq!(marker.files, vec!["x.npy".to_string()]);
        // Replacing with force keeps only the new folder, and no lock file.
        let w = AtomicDir::create(&target, OutputKind::Result, &force()).unwrap();
        assert!(w.replaces_earlier());
        w.write("y.txt", b"new").unwrap();
        w.commit().unwrap();
        assert!(target.join("y.txt").exists() && !target.join("x.npy").exists());
        assert_eq!(names(root.path()), vec!["out".to_string()]);
    }

    #[test]
    fn an_earlier_output_is_replaced_only_with_force_and_only_by_its_own_kind() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let w = AtomicDir::new(&target, OutputKind::Bundle).unwrap();
        w.write("scene.json", b"{}").unwrap();
        w.commit().unwrap();
        let e = AtomicDir::new(&target, OutputKind::Bundle).unwrap_err();
        assert!(e.message.contains("--force"), "{e}");
        let e = AtomicDir::create(&target, OutputKind::Result, &force()).unwrap_err();
        assert!(
            e.message
                .contains("holds a hoipage bundle, not a result folder"),
            "{e}"
        );
        // A file the user added makes it theirs too.
        std::fs::write(target.join("notes.txt"), b"mine").unwrap();
        let e = AtomicDir::create(&target, OutputKind::Bundle, &force()).unwrap_err();
        assert!(e.message.contains("notes.txt"), "{e}");
        assert_eq!(std::fs::read(target.join("notes.txt")).unwrap(), b"mine");
        assert!(target.join("scene.json").exists());
    }

    #[test]
    fn folders_hoipage_did_not_write_are_never_replaced() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("thesis");
        std::fs::create_dir_all(target.join("figures")).unwrap();
        std::fs::write(target.join("thesis.tex"), b"\\begin{document}").unwrap();
        for kind in [OutputKind::Result, OutputKind::Bundle, OutputKind::Demo] {
            let e = AtomicDir::create(&target, kind, &force()).unwrap_err();
            assert!(e.message.contains("not written by hoipage"), "{e}");
            assert!(e.message.contains("thesis.tex"), "{e}");
        }
        assert_eq!(
            names(&target),
            vec!["figures".to_string(), "thesis.tex".to_string()]
        );
        assert_eq!(
            names(root.path()),
            vec!["thesis".to_string()],
            "no lock or partial left"
        );
        // A file where a folder should go, and a link, are refused too.
        let file = root.path().join("file");
        std::fs::write(&file, b"x").unwrap();
        assert!(AtomicDir::create(&file, OutputKind::Result, &force()).is_err());
        #[cfg(unix)]
        {
            let link = root.path().join("link");
            std::os::unix::fs::symlink(&target, &link).unwrap();
            let e = AtomicDir::create(&link, OutputKind::Result, &force()).unwrap_err();
            assert!(e.message.contains("symbolic link"), "{e}");
        }
        // An empty folder loses nothing: it is taken.
        let empty = root.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        let w = AtomicDir::new(&empty, OutputKind::Render).unwrap();
        w.write("a.png", b"png").unwrap();
        w.commit().unwrap();
        assert!(empty.join("a.png").exists());
    }

    #[test]
    fn inputs_and_folders_holding_them_are_refused() {
        let root = tempfile::tempdir().unwrap();
        let bundle = root.path().join("data/bundle");
        std::fs::create_dir_all(&bundle).unwrap();
        std::fs::write(bundle.join("scene.json"), b"{}").unwrap();
        let rules = OutputRules::new(true, [bundle.join("scene.json"), bundle.clone()]);
        for target in [
            bundle.clone(),
            root.path().join("data"),
            root.path().join("data/bundle/../bundle"),
            root.path().to_path_buf(),
        ] {
            let e = AtomicDir::create(&target, OutputKind::Result, &rules).unwrap_err();
            assert!(e.message.contains("input"), "{}: {e}", target.display());
        }
        // A new folder inside the input is fine (the default result location).
        let w = AtomicDir::create(&bundle.join("result"), OutputKind::Result, &rules).unwrap();
        w.commit().unwrap();
        assert!(bundle.join("scene.json").exists());
    }

    #[test]
    fn stale_partial_folders_of_ours_are_removed_and_others_kept() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let w = AtomicDir::new(&target, OutputKind::Result).unwrap();
        w.write("poses.npy", b"x").unwrap();
        // An interrupted run: the process died, its partial folder stayed.
        let stale = w.temp.as_ref().unwrap().path().to_path_buf();
        std::mem::forget(w);
        let _ = std::fs::remove_file(root.path().join(".out.lock"));
        let old = root.path().join(".out.old-123");
        std::fs::create_dir(&old).unwrap();
        let foreign = root.path().join(".out.partial-mine");
        std::fs::create_dir(&foreign).unwrap();
        std::fs::write(foreign.join("keep.txt"), b"mine").unwrap();
        let w = AtomicDir::new(&target, OutputKind::Result).unwrap();
        let mut removed: Vec<String> = w
            .removed_stale()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
            .collect();
        removed.sort();
        let mut want = vec![
            stale.file_name().unwrap().to_string_lossy().to_string(),
            ".out.old-123".to_string(),
        ];
        want.sort();
        assert_eq!(removed, want);
        assert!(!stale.exists() && !old.exists());
        assert!(foreign.join("keep.txt").exists());
        w.commit().unwrap();
    }

    #[test]
    fn two_writers_of_one_folder_cannot_both_run() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let first = AtomicDir::new(&target, OutputKind::Result).unwrap();
        let e = AtomicDir::new(&target, OutputKind::Result).unwrap_err();
        assert!(e.message.contains("another hoipage run"), "{e}");
        first.commit().unwrap();
        // Once the first is done, the second sees its output.
        let e = AtomicDir::new(&target, OutputKind::Result).unwrap_err();
        assert!(e.message.contains("--force"), "{e}");
    }

    #[test]
    fn result_folders_from_before_markers_are_recognised_by_their_manifest() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("old");
        std::fs::create_dir_all(target.join("restarts")).unwrap();
        std::fs::write(
            target.join("result.json"),
            br#"{"hoipage_result": 1, "poses": "poses.npy", "restarts": [{"poses": "restarts/poses_0.npy"}]}"#,
        )
        .unwrap();
        std::fs::write(target.join("poses.npy"), b"x").unwrap();
        std::fs::write(target.join("restarts/poses_0.npy"), b"x").unwrap();
        let w = AtomicDir::create(&target, OutputKind::Result, &force()).unwrap();
        w.commit().unwrap();
        assert!(!target.join("poses.npy").exists());
    }

    #[test]
    fn output_files_replace_files_and_refuse_folders_links_and_inputs() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("out.json");
        write_in_place(&file, b"one").unwrap();
        let rules = OutputRules::default();
        let out = OutputFile::create(&file, &rules).expect("an existing file may be replaced");
        out.commit(b"two").unwrap();
        assert_eq!(std::fs::read(&file).unwrap(), b"two");
        let e = OutputFile::create(tmp.path(), &rules).unwrap_err();
        assert!(e.message.contains("is a folder"), "{e}");
        let inputs = OutputRules::new(false, [file.clone()]);
        let e = OutputFile::create(&file, &inputs).unwrap_err();
        assert!(e.message.contains("input"), "{e}");
        #[cfg(unix)]
        {
            let link = tmp.path().join("link.json");
            std::os::unix::fs::symlink(&file, &link).unwrap();
            let e = OutputFile::create(&link, &rules).unwrap_err();
            assert!(e.message.contains("symbolic link"), "{e}");
            std::fs::remove_file(&link).unwrap();
        }
        // An output file opened and dropped without a commit leaves nothing behind.
        drop(OutputFile::create(&tmp.path().join("never.json"), &rules).unwrap());
        assert_eq!(names(tmp.path()), vec!["out.json".to_string()]);
    }
}
