//! File helpers shared by subcommands: the output policy for files and folders
//! (docs/outputs.md), and atomic writes, so no partial output is ever left behind.

use anyhow::{Context, Result, bail};
use bundle::{AtomicDir, OutputKind, OutputRules};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Opens the output folder `target` of `kind` under the policy (docs/outputs.md) before the
/// command's work starts, and says which stale partial folders of earlier runs it removed.
pub fn open_output(
    target: &Path,
    kind: OutputKind,
    force: bool,
    inputs: &[PathBuf],
) -> Result<AtomicDir> {
    let dir = AtomicDir::create(target, kind, &OutputRules::new(force, inputs.to_vec()))?;
    for stale in dir.removed_stale() {
        eprintln!(
            "removed {}, a partial output left by an earlier interrupted run",
            stale.display()
        );
    }
    Ok(dir)
}

/// Records files a command wrote into an existing hoipage folder in its marker
/// ([`bundle::output::record_written`]); a failure only costs a later `--force`, so it is a
/// warning.
pub fn record_written(dir: &Path, rels: &[&str]) {
    if let Err(e) = bundle::output::record_written(dir, rels) {
        eprintln!(
            "warning: {}: cannot update {}: {e}",
            dir.display(),
            bundle::output::MARKER_FILE
        );
    }
}

/// Checks that the output file `path` may be written: not a folder, a link, a device or one of
/// the command's inputs. An existing regular file is replaced, as by any command-line tool's
/// `-o` (docs/outputs.md).
pub fn check_output_file(path: &Path, inputs: &[PathBuf]) -> Result<()> {
    let resolved = bundle::output::resolve(path)
        .with_context(|| format!("{}: cannot resolve the output path", path.display()))?;
    for input in inputs {
        if bundle::output::resolve(input).is_ok_and(|i| i == resolved || i.starts_with(&resolved)) {
            bail!(
                "{}: is this command's input ({}); hoipage never writes over its input: give another output",
                path.display(),
                input.display()
            );
        }
    }
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => bail!(
            "{}: cannot inspect the output location: {e}",
            path.display()
        ),
        Ok(m) if m.is_dir() => bail!(
            "{}: is a folder; this command writes a file: give a file name",
            path.display()
        ),
        Ok(m) if m.file_type().is_symlink() => bail!(
            "{}: is a symbolic link; hoipage does not replace links: give another file name",
            path.display()
        ),
        Ok(m) if !m.is_file() => bail!(
            "{}: is not a regular file; give another file name",
            path.display()
        ),
        Ok(_) => Ok(()),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder, then renames it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("cannot write {}", path.display()))?;
    // A temporary file is private (0600); the output is an ordinary file like any other.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path)
        .with_context(|| format!("cannot move the output into place at {}", path.display()))?;
    Ok(())
}
