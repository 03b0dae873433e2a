//! Reading input files: regular files only, so that a device (`/dev/zero`), a pipe or a folder
//! named as an input gives an error at once instead of an endless read or a hang, and only as
//! many bytes as the file held when it was opened.

use std::io::Read;
use std::path::{Component, Path};

/// Why a path is refused before it is opened, as an I/O error.
fn not_regular(what: &str) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("is {what}, not a regular file; hoipage reads its inputs from regular files only"),
    )
}

/// The size of the regular file at `path` (links followed); an error for anything else.
pub fn regular_file_size(path: &Path) -> std::io::Result<u64> {
    let meta = std::fs::metadata(path)?;
    let ft = meta.file_type();
    if ft.is_file() {
        return Ok(meta.len());
    }
    Err(not_regular(if ft.is_dir() {
        "a folder"
    } else {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if ft.is_fifo() {
                "a pipe (FIFO)"
            } else if ft.is_char_device() || ft.is_block_device() {
                "a device"
            } else if ft.is_socket() {
                "a socket"
            } else {
                "not a file"
            }
        }
        #[cfg(not(unix))]
        {
            "not a file"
        }
    }))
}

/// Opens a regular file for reading and returns it with its size.
pub fn open_regular(path: &Path) -> std::io::Result<(std::fs::File, u64)> {
    regular_file_size(path)?;
    let file = std::fs::File::open(path)?;
    // Checked again on the open file: the path may have changed in between.
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(not_regular("not a file"));
    }
    Ok((file, meta.len()))
}

/// Reads a whole regular file.
pub fn read(path: impl AsRef<Path>) -> std::io::Result<Vec<u8>> {
    let (file, len) = open_regular(path.as_ref())?;
    let mut bytes = Vec::with_capacity(len.min(1 << 30) as usize);
    file.take(len).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Reads a whole regular file as UTF-8 text.
pub fn read_to_string(path: impl AsRef<Path>) -> std::io::Result<String> {
    String::from_utf8(read(path)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "is not UTF-8 text"))
}

/// Why a path written in an input file (a manifest entry, a glTF buffer URI) may not be
/// followed by default: it is absolute, or its `..` components leave the folder it is relative
/// to. `None` when it stays inside.
pub fn escapes_folder(rel: &str) -> Option<&'static str> {
    let p = Path::new(rel);
    if p.is_absolute() || rel.starts_with('/') || rel.starts_with('\\') || p.has_root() {
        return Some("is an absolute path");
    }
    if rel.len() > 1 && rel.as_bytes()[1] == b':' {
        return Some("is an absolute path (a drive letter)");
    }
    let mut depth = 0i64;
    for c in p.components() {
        match c {
            Component::ParentDir => {
                depth -= 1;
                if depth < 0 {
                    return Some("leaves its folder through '..'");
                }
            }
            Component::Normal(_) => depth += 1,
            Component::CurDir => {}
            Component::Prefix(_) | Component::RootDir => return Some("is an absolute path"),
        }
    }
    None
}

#[cfg(test)]
#[allow(unsafe_code)] // mkfifo, to test that pipes are refused
mod tests {
    use super::*;

    #[test]
    fn devices_pipes_and_folders_are_refused_without_reading() {
        let dir = tempfile::tempdir().unwrap();
        let e = read(dir.path()).unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        #[cfg(unix)]
        {
            let e = read(Path::new("/dev/zero")).unwrap_err();
            assert!(e.to_string().contains("a device"), "{e}");
            let fifo = dir.path().join("fifo");
            let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
            // SAFETY: mkfifo with a valid NUL-terminated path.
            assert_eq!(unsafe { libc_mkfifo(c.as_ptr(), 0o600) }, 0);
            let e = read(&fifo).unwrap_err();
            assert!(e.to_string().contains("pipe"), "{e}");
        }
        let f = dir.path().join("f.txt");
        std::fs::write(&f, "hello").unwrap();
        assert_eq!(read_to_string(&f).unwrap(), "hello");
        std::fs::write(&f, [0xffu8, 0xfe]).unwrap();
        assert!(read_to_string(&f).is_err());
    }

    #[cfg(unix)]
    unsafe extern "C" {
        #[link_name = "mkfifo"]
        fn libc_mkfifo(path: *const std::ffi::c_char, mode: u32) -> i32;
    }

    #[test]
    fn paths_that_leave_their_folder_are_named() {
        for ok in [
            "a.obj",
            "meshes/a.obj",
            "a/../b.obj",
            "./a/./b",
            "a/b/../../c",
        ] {
            assert_eq!(escapes_folder(ok), None, "{ok}");
        }
        for bad in [
            "/etc/passwd",
            "../a.obj",
            "a/../../b",
            "..",
            "C:\\x",
            "\\\\server\\x",
        ] {
            assert!(escapes_folder(bad).is_some(), "{bad}");
        }
    }
}
