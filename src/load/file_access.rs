//! Which files a scene may read, and reading them without hanging or over-reading.
//!
//! A glTF file names its buffers and images by URI. Scenes come from untrusted places (a
//! farm's queue, an upload), so a URI must not reach the rest of the machine: by default
//! only regular files inside the scene's own folder are read, after `..` and symbolic
//! links are resolved. [`crate::load::LoadOptions::asset_root`] widens that to one more
//! folder the user names. Absolute paths and URI schemes other than `data:` are always
//! refused. Only regular files are opened (a FIFO would block, `/dev/zero` never ends),
//! and never more bytes than the load's budget has left.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The folders a scene's URIs may point into, each canonical (absolute, no `..`, no
/// symbolic links).
#[derive(Clone, Debug)]
pub(crate) struct AssetAccess {
    /// The scene file's folder, canonical.
    scene_dir: PathBuf,
    /// The folder [`crate::load::LoadOptions::asset_root`] adds, canonical.
    asset_root: Option<PathBuf>,
}

impl AssetAccess {
    /// The access rule for the scene file at `scene_path`, widened to `asset_root`.
    ///
    /// # Errors
    /// A message when a folder cannot be resolved (it does not exist, or is unreadable).
    pub(crate) fn new(scene_path: &Path, asset_root: Option<&Path>) -> Result<Self, String> {
        let parent = match scene_path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let scene_dir = std::fs::canonicalize(parent).map_err(|e| {
            format!(
                "cannot resolve the scene's folder {}: {e}",
                parent.display()
            )
        })?;
        let asset_root = asset_root
            .map(|root| {
                let canonical = std::fs::canonicalize(root).map_err(|e| {
                    format!("cannot resolve the asset root {}: {e}", root.display())
                })?;
                if canonical.is_dir() {
                    Ok(canonical)
                } else {
                    Err(format!("the asset root {} is not a folder", root.display()))
                }
            })
            .transpose()?;
        Ok(Self {
            scene_dir,
            asset_root,
        })
    }

    /// The file a relative URI names, checked to lie inside an allowed folder.
    ///
    /// # Errors
    /// A message naming the URI when it has a scheme, is absolute, names a missing file or
    /// resolves outside every allowed folder (the message names the option that widens
    /// the rule).
    pub(crate) fn resolve(&self, uri: &str) -> Result<PathBuf, String> {
        if let Some(scheme) = uri_scheme(uri) {
            return Err(format!(
                "URI `{uri}` uses the `{scheme}:` scheme; only relative paths and `data:` URIs \
                 are read (put the file in the scene's folder, or in a folder named by \
                 --asset-root, and refer to it by a relative path)"
            ));
        }
        let decoded = percent_decode(uri);
        if decoded.contains('\0') {
            return Err(format!("URI `{uri}` contains a NUL character"));
        }
        let relative = Path::new(&decoded);
        if decoded.starts_with('/') || decoded.starts_with('\\') || relative.has_root() {
            return Err(format!(
                "URI `{uri}` is an absolute path; only relative paths are read (refer to the \
                 file relative to the scene, inside its folder or one named by --asset-root)"
            ));
        }
        // Check the path as written first, so that nothing outside is even looked up, then
        // the file it resolves to through symbolic links.
        let joined = lexical_join(&self.scene_dir, relative);
        if !self.allows(&joined) {
            return Err(self.outside(uri, &joined));
        }
        let canonical = std::fs::canonicalize(&joined)
            .map_err(|e| format!("cannot read `{uri}` ({}): {e}", joined.display()))?;
        if !self.allows(&canonical) {
            return Err(self.outside(uri, &canonical));
        }
        Ok(canonical)
    }

    /// Reads the file `uri` names, at most `limit` bytes: [`AssetAccess::resolve`], then an
    /// open that never blocks, then, where the system tells which file was opened, the
    /// folder rule once more on that file (a link swapped in after the check must not lead
    /// outside). Returns the file's path and bytes.
    ///
    /// # Errors
    /// A message naming the URI, as [`AssetAccess::resolve`] gives, or saying why the file
    /// could not be read.
    pub(crate) fn read(&self, uri: &str, limit: u64) -> Result<(PathBuf, Vec<u8>), ReadError> {
        let file = self.resolve(uri).map_err(ReadError::Refused)?;
        let opened = open_regular(&file)?;
        if let Some(actual) = opened_path(&opened)
            && !self.allows(&actual)
        {
            return Err(ReadError::Refused(self.outside(uri, &actual)));
        }
        Ok((file, read_limited(opened, limit)?))
    }

    /// True when `path` (absolute, without `..`) lies in an allowed folder.
    fn allows(&self, path: &Path) -> bool {
        path.starts_with(&self.scene_dir)
            || self
                .asset_root
                .as_ref()
                .is_some_and(|root| path.starts_with(root))
    }

    /// The error for `uri`, which leads to `path` outside every allowed folder.
    fn outside(&self, uri: &str, path: &Path) -> String {
        let allowed = match &self.asset_root {
            Some(root) => format!(
                "the scene's folder {} and the asset root {}",
                self.scene_dir.display(),
                root.display()
            ),
            None => format!("the scene's folder {}", self.scene_dir.display()),
        };
        format!(
            "URI `{uri}` resolves to {}, outside {allowed}; --asset-root DIR \
             (LoadOptions::asset_root) allows files under DIR",
            path.display()
        )
    }
}

/// `base` joined with `relative`, with `.` and `..` components applied as written (no
/// look-up of symbolic links; `..` never climbs above the file system's root).
fn lexical_join(base: &Path, relative: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = base.to_path_buf();
    for part in relative.components() {
        match part {
            Component::ParentDir => {
                out.pop();
            }
            Component::Normal(name) => out.push(name),
            Component::CurDir | Component::RootDir | Component::Prefix(_) => {}
        }
    }
    out
}

/// The scheme of `uri` (`http` in `http://…`), if it has one. A one-letter "scheme" is a
/// Windows drive letter and counts as a scheme too: such a path is absolute.
fn uri_scheme(uri: &str) -> Option<&str> {
    let (scheme, _) = uri.split_once(':')?;
    let mut chars = scheme.chars();
    let first = chars.next()?;
    let valid = first.is_ascii_alphabetic()
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'));
    valid.then_some(scheme)
}

/// Decodes `%XX` escapes; malformed escapes are kept literally, as is a result that is not
/// UTF-8.
pub(crate) fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2]))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap_or_else(|_| s.to_owned())
}

/// Why [`read_regular_file`] or [`AssetAccess::read`] failed.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// The folder rule refuses the URI (the message names it).
    Refused(String),
    /// Opening or reading failed.
    Io(std::io::Error),
    /// The path is not a regular file (a folder, FIFO, device, socket).
    NotRegular,
    /// The file holds more than the bytes allowed.
    TooLarge {
        /// The file's size, bytes.
        size: u64,
        /// The most bytes allowed, bytes.
        limit: u64,
    },
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::Refused(m) => write!(f, "{m}"),
            ReadError::Io(e) => write!(f, "{e}"),
            ReadError::NotRegular => write!(f, "not a regular file"),
            ReadError::TooLarge { size, limit } => {
                write!(
                    f,
                    "the file holds {size} bytes, more than the {limit} allowed"
                )
            }
        }
    }
}

/// Reads the whole regular file at `path`, at most `limit` bytes of it.
///
/// The path is checked to be a regular file before it is opened (opening a FIFO blocks),
/// and the open handle is checked again (the path may have changed in between). A file
/// that grows while it is read is cut at `limit + 1` bytes and refused.
pub(crate) fn read_regular_file(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let file = open_regular(path)?;
    read_limited(file, limit)
}

/// Opens the regular file at `path` for reading, never blocking.
fn open_regular(path: &Path) -> Result<std::fs::File, ReadError> {
    let meta = std::fs::metadata(path).map_err(ReadError::Io)?;
    if !meta.is_file() {
        return Err(ReadError::NotRegular);
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Should the path turn into a FIFO after the check, opening it must not block.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(ReadError::Io)?;
    if !file.metadata().map_err(ReadError::Io)?.is_file() {
        return Err(ReadError::NotRegular);
    }
    Ok(file)
}

/// Reads all of `file`, refusing more than `limit` bytes.
fn read_limited(file: std::fs::File, limit: u64) -> Result<Vec<u8>, ReadError> {
    let size = file.metadata().map_err(ReadError::Io)?.len();
    if size > limit {
        return Err(ReadError::TooLarge { size, limit });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            size: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// The path the system says an open file has, where it can tell (Linux: the file's
/// `/proc/self/fd` link); `None` elsewhere.
fn opened_path(file: &std::fs::File) -> Option<PathBuf> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::io::AsRawFd;
        std::fs::read_link(format!("/proc/self/fd/{}", file.as_raw_fd())).ok()
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = file;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%zz"), "%zz");
        assert_eq!(percent_decode("%FF"), "%FF");
        assert_eq!(percent_decode("%2e%2e/x"), "../x");
    }

    #[test]
    fn schemes() {
        assert_eq!(uri_scheme("http://example.com/a.bin"), Some("http"));
        assert_eq!(uri_scheme("file:///etc/passwd"), Some("file"));
        assert_eq!(uri_scheme("C:/x.bin"), Some("C"));
        assert_eq!(uri_scheme("a.bin"), None);
        assert_eq!(uri_scheme("dir/a:b.bin"), None);
        assert_eq!(uri_scheme(":x"), None);
    }

    #[test]
    fn lexical_joins() {
        let base = Path::new("/a/b");
        assert_eq!(lexical_join(base, Path::new("c/../d")), Path::new("/a/b/d"));
        assert_eq!(lexical_join(base, Path::new("../../../x")), Path::new("/x"));
        assert_eq!(lexical_join(base, Path::new("./c")), Path::new("/a/b/c"));
    }

    #[test]
    fn folder_rule() {
        let outer = tempfile::tempdir().unwrap();
        let scene_dir = outer.path().join("scene");
        let assets = outer.path().join("assets");
        std::fs::create_dir_all(scene_dir.join("sub")).unwrap();
        std::fs::create_dir_all(&assets).unwrap();
        std::fs::write(scene_dir.join("a.bin"), b"a").unwrap();
        std::fs::write(scene_dir.join("sub/b.bin"), b"b").unwrap();
        std::fs::write(outer.path().join("secret.bin"), b"s").unwrap();
        std::fs::write(assets.join("c.bin"), b"c").unwrap();
        let scene = scene_dir.join("x.gltf");
        let access = AssetAccess::new(&scene, None).unwrap();
        assert!(access.resolve("a.bin").is_ok());
        assert!(access.resolve("sub/b.bin").is_ok());
        assert!(access.resolve("sub/../a.bin").is_ok());
        assert!(access.resolve("sub%2fb.bin").is_ok());
        for hostile in [
            "../secret.bin",
            "%2e%2e/secret.bin",
            "..%2fsecret.bin",
            "sub/../../secret.bin",
            "../assets/c.bin",
        ] {
            let e = access.resolve(hostile).unwrap_err();
            assert!(e.contains("outside") && e.contains("--asset-root"), "{e}");
        }
        let absolute = outer.path().join("secret.bin").display().to_string();
        for hostile in [absolute.as_str(), "/etc/passwd", "/proc/self/status"] {
            let e = access.resolve(hostile).unwrap_err();
            assert!(e.contains("absolute"), "{e}");
        }
        let file_uri = format!("file://{absolute}");
        assert!(access.resolve(&file_uri).unwrap_err().contains("`file:`"));
        // A symbolic link inside the folder to a file outside it is refused too.
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(outer.path().join("secret.bin"), scene_dir.join("l"))
                .unwrap();
            assert!(access.resolve("l").unwrap_err().contains("outside"));
        }
        // The asset root widens the rule to its folder, and only to it.
        let wide = AssetAccess::new(&scene, Some(&assets)).unwrap();
        assert!(wide.resolve("../assets/c.bin").is_ok());
        assert!(wide.resolve("../secret.bin").is_err());
        assert!(AssetAccess::new(&scene, Some(&outer.path().join("none"))).is_err());
    }

    #[test]
    fn only_regular_files_within_the_limit() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("f.bin");
        std::fs::write(&f, [7u8; 100]).unwrap();
        assert_eq!(read_regular_file(&f, 100).unwrap().len(), 100);
        assert!(matches!(
            read_regular_file(&f, 99),
            Err(ReadError::TooLarge {
                size: 100,
                limit: 99
            })
        ));
        assert!(matches!(
            read_regular_file(dir.path(), 1 << 20),
            Err(ReadError::NotRegular)
        ));
        #[cfg(unix)]
        {
            assert!(matches!(
                read_regular_file(Path::new("/dev/zero"), 1 << 20),
                Err(ReadError::NotRegular)
            ));
            let fifo = dir.path().join("fifo");
            let made = std::process::Command::new("mkfifo").arg(&fifo).status();
            if made.is_ok_and(|s| s.success()) {
                assert!(matches!(
                    read_regular_file(&fifo, 1 << 20),
                    Err(ReadError::NotRegular)
                ));
            }
        }
    }
}
