//! Image files: PNG (8-bit sRGB) and OpenEXR (linear float), written
//! atomically — to a temporary name in the same folder, then renamed — so a
//! failed or interrupted render never leaves a partial file behind.

pub mod exr;
pub mod png;

use std::io;
use std::path::Path;

/// Image formats, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// `.png`
    Png,
    /// `.exr`
    Exr,
}

impl ImageFormat {
    /// The format for `path`'s extension (case-insensitive), if supported.
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(Self::Png),
            "exr" => Some(Self::Exr),
            _ => None,
        }
    }
}

/// Runs `write` on a temporary path beside `path`, then renames it to
/// `path`; on failure the temporary file is removed, and `path` is left as
/// it was.
///
/// The temporary name is unique (created exclusively by `tempfile`), so
/// any number of writers, threads of one process included, may write the
/// same `path` at once: each rename is atomic and the last one wins. The
/// file is created with the permissions of any new file (`0o666` less the
/// umask on Unix), not the owner-only ones of a temporary file.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // Hidden, and named after the target, should a crash leave it behind.
    let prefix = format!(".{}.", path.file_name().unwrap_or_default().to_string_lossy());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    // Closed at once, so that `write` is the only one with the file open;
    // the path still removes the file when dropped.
    let tmp = builder.tempfile_in(dir)?.into_temp_path();
    write(&tmp)?;
    tmp.persist(path).map_err(|e| e.error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("rc-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("x.png");
        let r = write_atomically(&target, |tmp| {
            std::fs::write(tmp, b"partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        write_atomically(&target, |tmp| std::fs::write(tmp, b"ok")).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"ok");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Many writers of the same path in one process (threads of a library
    /// user): every write succeeds, the result is one whole file, and no
    /// temporary file is left.
    #[test]
    fn concurrent_writes_to_one_path_all_succeed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("same.png");
        // Different lengths too, so that a mixture of two cannot pass.
        let contents: Vec<Vec<u8>> = (0..8u8).map(|i| vec![b'a' + i; 4096 + 97 * i as usize]).collect();
        std::thread::scope(|s| {
            for c in &contents {
                let target = &target;
                s.spawn(move || {
                    for _ in 0..20 {
                        write_atomically(target, |tmp| {
                            use std::io::Write;
                            let mut f = std::fs::File::create(tmp)?;
                            // In pieces, so that the writers interleave.
                            for piece in c.chunks(1024) {
                                f.write_all(piece)?;
                                std::thread::yield_now();
                            }
                            Ok(())
                        })
                        .expect("every write succeeds");
                    }
                });
            }
        });
        let written = std::fs::read(&target).unwrap();
        assert!(contents.contains(&written), "a mixture of {} bytes", written.len());
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["same.png"], "temporary files left");
    }

    /// The image gets the permissions of any new file (the umask's), not
    /// the owner-only ones of a temporary file.
    #[cfg(unix)]
    #[test]
    fn written_file_has_ordinary_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        std::fs::write(&plain, b"x").unwrap();
        let target = dir.path().join("x.png");
        write_atomically(&target, |tmp| std::fs::write(tmp, b"ok")).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&target), mode(&plain));
    }

    #[test]
    fn formats_by_extension() {
        assert_eq!(ImageFormat::from_path(Path::new("a/b.PNG")), Some(ImageFormat::Png));
        assert_eq!(ImageFormat::from_path(Path::new("b.exr")), Some(ImageFormat::Exr));
        assert_eq!(ImageFormat::from_path(Path::new("b.jpg")), None);
    }
}
