//! Names for log files: a new log never overwrites an earlier one.

use std::path::{Path, PathBuf};

/// `path` if nothing is there yet, else `stem-2.ext`, `stem-3.ext`, …: the first free name,
/// so that a log never overwrites an earlier one.
pub fn fresh_path(path: &Path) -> PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    (2..)
        .map(|n| path.with_file_name(format!("{stem}-{n}{ext}")))
        .find(|p| !p.exists())
        .expect("some name is free")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_path_never_returns_an_existing_file() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("actor-0.mcap");
        assert_eq!(fresh_path(&first), first);
        std::fs::write(&first, b"x").unwrap();
        let second = fresh_path(&first);
        assert_eq!(second, dir.path().join("actor-0-2.mcap"));
        std::fs::write(&second, b"y").unwrap();
        assert_eq!(fresh_path(&first), dir.path().join("actor-0-3.mcap"));
    }
}
