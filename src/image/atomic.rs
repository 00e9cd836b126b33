//! All-or-nothing file output: write a temporary file beside the target, then rename it.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::ImageError;

/// Distinguishes temporary files of concurrent writes within one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Removes the temporary file on drop unless the write was committed (also on panic).
struct TempGuard {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Temporary name `.<file name>.tmp-<pid>-<n>` in the directory of `path`.
fn temp_path_for(path: &Path) -> Result<PathBuf, ImageError> {
    let name = path.file_name().ok_or_else(|| ImageError::Io {
        path: path.to_path_buf(),
        source: io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"),
    })?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}-{n}", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

/// Fails, naming `path`, unless a file could be written there now: `path` is not a
/// directory and a temporary file can be created beside it (it is removed again). Lets a
/// long job refuse an unwritable output before it starts rather than after.
pub fn check_writable(path: &Path) -> Result<(), ImageError> {
    let io_err = |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(io_err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "is a directory",
        )));
    }
    let tmp = temp_path_for(path)?;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(io_err)?;
    fs::remove_file(&tmp).map_err(io_err)
}

/// Writes `path` all-or-nothing: `fill` writes the content into a buffered temporary file
/// in the same directory, which is flushed, synced and renamed over `path`. On any error
/// (or panic) the temporary file is removed and `path` is left as it was.
///
/// `fill` returns its own error; I/O failures outside it become [`ImageError::Io`] naming
/// `path`.
pub(crate) fn write_atomically<F>(path: &Path, fill: F) -> Result<(), ImageError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), ImageError>,
{
    let io_err = |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = temp_path_for(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(io_err)?;
    let mut guard = TempGuard {
        path: tmp,
        armed: true,
    };
    let mut w = BufWriter::new(file);
    fill(&mut w)?;
    w.flush().map_err(io_err)?;
    let file = w.into_inner().map_err(|e| io_err(e.into_error()))?;
    file.sync_all().map_err(io_err)?;
    drop(file);
    fs::rename(&guard.path, path).map_err(io_err)?;
    guard.armed = false;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_leaves_only_target() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        write_atomically(&p, |w| {
            w.write_all(b"hello").unwrap();
            Ok(())
        })
        .unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"hello");
        assert_eq!(entries(dir.path()), vec!["a.bin".to_string()]);
    }

    #[test]
    fn failure_keeps_old_content_and_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        fs::write(&p, b"old").unwrap();
        let r = write_atomically(&p, |w| {
            w.write_all(b"partial").unwrap();
            Err(ImageError::Png {
                path: p.clone(),
                message: "nope".into(),
            })
        });
        assert!(r.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(entries(dir.path()), vec!["a.bin".to_string()]);
    }

    #[test]
    fn panic_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomically(&p, |_| panic!("encoder panicked"));
        });
        assert!(r.is_err());
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn missing_directory_is_io_error_naming_target() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.bin");
        match write_atomically(&p, |_| Ok(())) {
            Err(ImageError::Io { path, .. }) => assert_eq!(path, p),
            other => panic!("{other:?}"),
        }
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn rename_onto_directory_fails_cleanly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub");
        fs::create_dir(&p).unwrap();
        fs::write(p.join("keep"), b"x").unwrap();
        let r = write_atomically(&p, |w| {
            w.write_all(b"x").unwrap();
            Ok(())
        });
        assert!(r.is_err());
        assert_eq!(entries(dir.path()), vec!["sub".to_string()]);
    }

    #[test]
    fn temp_name_is_hidden_sibling() {
        let t = temp_path_for(Path::new("/x/y/out.png")).unwrap();
        assert_eq!(t.parent(), Some(Path::new("/x/y")));
        let name = t.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(".out.png.tmp-"), "{name}");
        assert!(temp_path_for(Path::new("/")).is_err());
    }
}
