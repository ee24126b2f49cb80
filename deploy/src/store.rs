//! The last accepted policy on disk: the signed message as it arrived, written atomically, and
//! verified again at start so a restarted car drives only what it can still verify.

use std::path::{Path, PathBuf};

use crate::error::CarError;

/// File of the stored policy message in the car's state directory.
pub const STORED_POLICY: &str = "policy.llpm-car";

/// The car's state directory.
#[derive(Debug, Clone)]
pub struct PolicyStore {
    path: PathBuf,
}

impl PolicyStore {
    /// The store in `dir` (created if needed).
    ///
    /// # Errors
    /// [`CarError::File`] if `dir` cannot be made.
    pub fn open(dir: &Path) -> Result<Self, CarError> {
        std::fs::create_dir_all(dir).map_err(|e| CarError::File {
            path: dir.to_path_buf(),
            reason: format!("creating the car's state directory: {e}"),
        })?;
        Ok(Self {
            path: dir.join(STORED_POLICY),
        })
    }

    /// The stored message's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The stored message, if there is one.
    ///
    /// # Errors
    /// [`CarError::File`] if it exists but cannot be read.
    pub fn load(&self) -> Result<Option<Vec<u8>>, CarError> {
        match std::fs::read(&self.path) {
            Ok(bytes) => Ok(Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(CarError::File {
                path: self.path.clone(),
                reason: format!("reading the stored policy: {e}"),
            }),
        }
    }

    /// Replaces the stored message (temp file, fsync, rename).
    ///
    /// # Errors
    /// [`CarError::File`] if it cannot be written; the old one then stays.
    pub fn save(&self, message: &[u8]) -> Result<(), CarError> {
        llpm_nn::files::write_atomic(&self.path, |w| std::io::Write::write_all(w, message)).map_err(
            |e| CarError::File {
                path: self.path.clone(),
                reason: e.to_string(),
            },
        )
    }
}
