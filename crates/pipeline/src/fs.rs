//! Writing outputs under the output policy (docs/outputs.md): output folders are claimed before
//! the work and moved into place at the end ([`bundle::AtomicDir`]); single files go through a
//! temporary file in the same folder and a rename, so no partial output is ever left behind.

use crate::error::{PipelineError, Result};
use crate::progress::Progress;
use bundle::{AtomicDir, OutputKind, OutputRules};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Opens the output folder `target` of `kind` before a stage's work starts (a forbidden or
/// unwritable location fails now, not after the work); `inputs` are the stage's inputs, which
/// the output may never be or hold. Stale partial folders of earlier runs it removes are noted.
pub fn open_output(
    target: &Path,
    kind: OutputKind,
    force: bool,
    inputs: &[PathBuf],
    progress: &dyn Progress,
) -> Result<AtomicDir> {
    let dir = AtomicDir::create(target, kind, &OutputRules::new(force, inputs.to_vec()))?;
    for stale in dir.removed_stale() {
        progress.warn(&format!(
            "removed {}, a partial output left by an earlier interrupted run",
            stale.display()
        ));
    }
    Ok(dir)
}

/// Records files a stage wrote into an existing hoipage folder in its marker
/// ([`bundle::output::record_written`]); a failure only costs a later `--force`, so it is a
/// note, not an error.
pub fn record_written(dir: &Path, rels: &[&str], progress: &dyn Progress) {
    if let Err(e) = bundle::output::record_written(dir, rels) {
        progress.warn(&format!(
            "warning: {}: cannot update {}: {e}",
            dir.display(),
            bundle::output::MARKER_FILE
        ));
    }
}

fn write_error(path: &Path, message: String) -> PipelineError {
    PipelineError::Write {
        path: path.to_path_buf(),
        message,
    }
}

/// Checks that the output file `path` may be written: not a folder, a link, a device or one of
/// the stage's inputs. An existing regular file is replaced, as by any command-line tool's `-o`
/// (docs/outputs.md).
pub fn check_output_file(path: &Path, inputs: &[PathBuf]) -> Result<()> {
    let resolved = bundle::output::resolve(path)
        .map_err(|e| write_error(path, format!("cannot resolve the output path: {e}")))?;
    for input in inputs {
        if bundle::output::resolve(input).is_ok_and(|i| i == resolved || i.starts_with(&resolved)) {
            return Err(write_error(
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
        Err(e) => Err(write_error(
            path,
            format!("cannot inspect the output location: {e}"),
        )),
        Ok(m) if m.is_dir() => Err(write_error(
            path,
            "is a folder; this command writes a file: give a file name".into(),
        )),
        Ok(m) if m.file_type().is_symlink() => Err(write_error(
            path,
            "is a symbolic link; hoipage does not replace links: give another file name".into(),
        )),
        Ok(m) if !m.is_file() => Err(write_error(
            path,
            "is not a regular file; give another file name".into(),
        )),
        Ok(_) => Ok(()),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder, then renames it
/// (replacing an existing file: callers check the target first with [`check_output_file`] or
/// write into a folder hoipage owns).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| {
        write_error(
            path,
            format!("cannot create a temporary file in {}: {e}", dir.display()),
        )
    })?;
    tmp.write_all(bytes)
        .map_err(|e| write_error(path, format!("cannot write: {e}")))?;
    // A temporary file is private (0600); the output is an ordinary file like any other.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path)
        .map_err(|e| write_error(path, format!("cannot move the output into place: {e}")))?;
    Ok(())
}

/// Writes the manifest back to `manifest_path` (pretty JSON, atomically): the one manifest
/// writer every stage that updates a bundle uses.
pub fn write_manifest(manifest_path: &Path, manifest: &bundle::Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(manifest)
        .map_err(|e| write_error(manifest_path, format!("cannot serialise: {e}")))?
        + "\n";
    write_atomic(manifest_path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_files_and_refuse_folders_and_inputs() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let file = tmp.path().join("out.json");
        write_atomic(&file, b"one").expect("new file");
        write_atomic(&file, b"two").expect("replaced");
        assert_eq!(std::fs::read(&file).expect("readable"), b"two");
        check_output_file(&file, &[]).expect("an existing file may be replaced");
        let e = check_output_file(tmp.path(), &[]).expect_err("a folder");
        assert!(e.to_string().contains("is a folder"), "{e}");
        let e = check_output_file(&file, std::slice::from_ref(&file)).expect_err("the input");
        assert!(e.to_string().contains("input"), "{e}");
        let leftovers = std::fs::read_dir(tmp.path()).expect("listable").count();
        assert_eq!(leftovers, 1, "no temporary file is left behind");
    }
}
