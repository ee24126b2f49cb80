//! [`write_atomic`]: temporary file in the same directory, fill, flush, fsync, rename.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::AtomicWriteError;

/// Counter making temporary names unique within the process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes the file at `path` so that a reader sees either the old file or the complete new
/// one, never a partial one, even if the process dies or the machine loses power.
///
/// `fill` writes the contents into a buffered temporary file beside `path` (named
/// `.{name}.tmp-{pid}-{n}`); the file is then flushed, given the permissions `0o644` (on
/// unix), fsynced and renamed over `path`, and the directory is fsynced (where the platform
/// can). On any error the temporary file is removed and the file at `path` is left as it was.
///
/// # Errors
/// An [`AtomicWriteError`] naming `path` and the step that failed (an error returned by
/// `fill` is reported as `"writing"`). The directory must exist.
///
/// # Examples
/// ```
/// use std::io::Write;
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("notes.txt");
/// llpm_nn::files::write_atomic(&path, |w| writeln!(w, "hello"))?;
/// assert_eq!(std::fs::read_to_string(&path)?, "hello\n");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write_atomic(
    path: impl AsRef<Path>,
    fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), AtomicWriteError> {
    write_atomic_mode(path.as_ref(), 0o644, fill)
}

/// As [`write_atomic`], for a secret (a private key): the temporary file is created with the
/// permissions `0o600` (on unix), so the contents are never readable by other users, not even
/// while being written, and the file at `path` ends with `0o600`.
///
/// # Errors
/// As [`write_atomic`].
///
/// # Examples
/// ```
/// use std::io::Write;
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("secret.key");
/// llpm_nn::files::write_atomic_private(&path, |w| writeln!(w, "key"))?;
/// # #[cfg(unix)]
/// # {
/// use std::os::unix::fs::PermissionsExt;
/// assert_eq!(std::fs::metadata(&path)?.permissions().mode() & 0o777, 0o600);
/// # }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write_atomic_private(
    path: impl AsRef<Path>,
    fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), AtomicWriteError> {
    write_atomic_mode(path.as_ref(), 0o600, fill)
}

/// [`write_atomic`] with the final permissions `mode` (unix; the temporary file is created
/// with them too).
fn write_atomic_mode(
    path: &Path,
    mode: u32,
    fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), AtomicWriteError> {
    let error = |action: &'static str| {
        move |source| AtomicWriteError {
            path: path.to_path_buf(),
            action,
            source,
        }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        error("choosing a temporary file name")(io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path has no file name",
        ))
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(mode);
    }
    #[cfg(not(unix))]
    let _ = mode;
    // A leftover of a dead process with the same pid would make `create_new` fail.
    let _ = std::fs::remove_file(&tmp);
    let file = options
        .open(&tmp)
        .map_err(error("creating a temporary file beside it"))?;
    let result = (|| {
        let mut out = BufWriter::new(file);
        fill(&mut out).map_err(error("writing"))?;
        out.flush().map_err(error("writing"))?;
        let file = out
            .into_inner()
            .map_err(|e| error("writing")(e.into_error()))?;
        #[cfg(unix)]
        {
            // Exactly `mode`, whatever the process's umask made of it.
            use std::os::unix::fs::PermissionsExt;
            file.set_permissions(std::fs::Permissions::from_mode(mode))
                .map_err(error("setting the permissions of the temporary file"))?;
        }
        file.sync_all()
            .map_err(error("syncing the temporary file"))?;
        drop(file);
        std::fs::rename(&tmp, path).map_err(error("renaming the temporary file onto it"))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result?;
    // Make the rename durable; not all platforms can sync a directory, so this is best effort.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary_behind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "old").unwrap();
        write_atomic(&path, |w| write!(w, "new")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(names_in(dir.path()), ["x.txt"]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o644);
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_private_file_is_never_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("key");
        write_atomic_private(&path, |w| {
            // The temporary file, while being written, is already private.
            let tmp = names_in(dir.path());
            let tmp = dir
                .path()
                .join(tmp.iter().find(|n| n.starts_with(".key.tmp")).unwrap());
            let mode = std::fs::metadata(tmp).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "temporary file mode {mode:o}");
            write!(w, "secret")
        })
        .unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
    }

    #[test]
    fn a_failed_fill_leaves_the_old_file_and_names_path_and_step() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "old").unwrap();
        let err = write_atomic(&path, |w| {
            write!(w, "half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.action, "writing");
        assert_eq!(err.path, path);
        assert!(err.to_string().contains("x.txt") && err.to_string().contains("writing"));
        assert_eq!(err.source.to_string(), "disk full");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(names_in(dir.path()), ["x.txt"]);
    }

    #[test]
    fn a_failed_rename_or_a_missing_directory_is_an_error_naming_the_step() {
        let dir = tempfile::tempdir().unwrap();
        let blocked = dir.path().join("blocked");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("keep"), b"x").unwrap();
        let err = write_atomic(&blocked, |w| write!(w, "new")).unwrap_err();
        assert_eq!(err.action, "renaming the temporary file onto it");
        assert_eq!(names_in(dir.path()), ["blocked"]);

        let missing = dir.path().join("no/such/dir/x.txt");
        let err = write_atomic(&missing, |_| Ok(())).unwrap_err();
        assert_eq!(err.action, "creating a temporary file beside it");
        assert!(err.to_string().contains("no/such/dir/x.txt"), "{err}");
        assert!(!dir.path().join("no").exists());

        let err = write_atomic("/", |_| Ok(())).unwrap_err();
        assert_eq!(err.action, "choosing a temporary file name");
    }
}
