//! Writing folders atomically: everything goes into a temporary sibling folder that is renamed
//! into place at the end, so a failed or interrupted write never leaves a partial bundle or
//! result behind.

use crate::npy::{NpyElement, NpzWriter, encode_npy};
use std::path::{Path, PathBuf};

/// A folder being written; nothing appears at `target` until [`AtomicDir::commit`].
#[derive(Debug)]
pub struct AtomicDir {
    target: PathBuf,
    temp: Option<tempfile::TempDir>,
}

fn io(path: &Path, e: std::io::Error) -> crate::BundleError {
    crate::BundleError {
        file: path.to_path_buf(),
        key: None,
        message: format!("cannot write: {e}"),
    }
}

impl AtomicDir {
    /// Starts writing the folder `target` (its parent must exist or be creatable).
    pub fn new(target: &Path) -> Result<AtomicDir, crate::BundleError> {
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "out".into());
        let temp = tempfile::Builder::new()
            .prefix(&format!(".{name}.partial-"))
            .tempdir_in(&parent)
            .map_err(|e| io(&parent, e))?;
        Ok(AtomicDir {
            target: target.to_path_buf(),
            temp: Some(temp),
        })
    }

    /// Where a relative path lands while writing.
    pub fn path(&self, rel: &str) -> PathBuf {
        self.temp.as_ref().expect("not committed").path().join(rel)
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
        std::fs::write(&p, bytes).map_err(|e| io(&self.target.join(rel), e))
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

    /// Moves the folder into place, replacing an earlier one at the target.
    pub fn commit(mut self) -> Result<PathBuf, crate::BundleError> {
        let temp = self.temp.take().expect("committed once").keep();
        if self.target.exists() {
            let old = self.target.with_file_name(format!(
                ".{}.old-{}",
                self.target
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default(),
                std::process::id()
            ));
            std::fs::rename(&self.target, &old).map_err(|e| io(&self.target, e))?;
            std::fs::rename(&temp, &self.target).map_err(|e| io(&self.target, e))?;
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&temp, &self.target).map_err(|e| io(&self.target, e))?;
        }
        Ok(self.target.clone())
    }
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

    #[test]
    fn nothing_appears_until_commit_and_dropping_cleans_up() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let w = AtomicDir::new(&target).unwrap();
        w.write("a/b.txt", b"hi").unwrap();
        assert!(!target.exists());
        drop(w);
        assert_eq!(
            std::fs::read_dir(root.path()).unwrap().count(),
            0,
            "a dropped write leaves nothing"
        );
        let w = AtomicDir::new(&target).unwrap();
        w.write_npy("x.npy", &[2], &[1.0f64, 2.0]).unwrap();
        w.commit().unwrap();
        assert!(target.join("x.npy").exists());
        // Replacing keeps only the new folder.
        let w = AtomicDir::new(&target).unwrap();
        w.write("y.txt", b"new").unwrap();
        w.commit().unwrap();
        assert!(target.join("y.txt").exists() && !target.join("x.npy").exists());
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }
}
