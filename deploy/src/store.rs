//! The car's state directory: the last accepted policy message (as it arrived, written
//! atomically, verified again at start so a restarted car drives only what it can still
//! verify) and, in a file of its own, what the car accepted over its life ([`CarState`]: the
//! highest policy version, the rollbacks taken, the highest control counter), so that no
//! captured message can be replayed, not even after a restart.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::CarError;

/// File of the stored policy message in the car's state directory.
pub const STORED_POLICY: &str = "policy.llpm-car";
/// File of the car's [`CarState`] in its state directory.
pub const STATE_FILE: &str = "accepted.json";
/// Rollbacks remembered (their message digests); a rollback is accepted once.
pub const MAX_ROLLBACKS: usize = 1024;

/// What the car accepted over its life.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarState {
    /// The highest policy version ever accepted: a policy that is not a rollback must be newer.
    pub highest_version: Option<u64>,
    /// SHA-256 (hex) of every rollback message accepted, newest last (at most
    /// [`MAX_ROLLBACKS`]).
    pub rollbacks: Vec<String>,
    /// The highest control counter taken.
    pub control_counter: Option<u64>,
}

impl CarState {
    /// Notes an accepted policy of `version`; `rollback` is its digest if it was one.
    pub fn accepted(&mut self, version: u64, rollback: Option<&str>) {
        self.highest_version = Some(self.highest_version.map_or(version, |h| h.max(version)));
        if let Some(digest) = rollback {
            self.rollbacks.push(digest.to_owned());
            let over = self.rollbacks.len().saturating_sub(MAX_ROLLBACKS);
            self.rollbacks.drain(..over);
        }
    }

    /// Whether the rollback message of this digest was accepted before.
    pub fn rollback_taken(&self, digest: &str) -> bool {
        self.rollbacks.iter().any(|d| d == digest)
    }
}

/// The car's state directory.
#[derive(Debug, Clone)]
pub struct PolicyStore {
    dir: PathBuf,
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
            dir: dir.to_path_buf(),
            path: dir.join(STORED_POLICY),
        })
    }

    /// The stored message's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The state file's path.
    pub fn state_path(&self) -> PathBuf {
        self.dir.join(STATE_FILE)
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

    /// The car's state; a car that never accepted anything has the default.
    ///
    /// # Errors
    /// [`CarError::File`] if the file exists but cannot be read or parsed: a car that cannot
    /// tell what it accepted before refuses to start rather than accept a replay.
    pub fn load_state(&self) -> Result<CarState, CarError> {
        let path = self.state_path();
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(CarState::default()),
            Err(e) => {
                return Err(CarError::File {
                    path,
                    reason: format!("reading the car's state: {e}"),
                })
            }
        };
        serde_json::from_str(&text).map_err(|e| CarError::File {
            path,
            reason: format!("the car's state does not parse ({e}); it records the highest policy version and control counter accepted, so that nothing old is taken again: restore it, or remove it to start the car's history afresh"),
        })
    }

    /// Replaces the state file (temp file, fsync, rename).
    ///
    /// # Errors
    /// [`CarError::File`] if it cannot be written; the old one then stays.
    pub fn save_state(&self, state: &CarState) -> Result<(), CarError> {
        let path = self.state_path();
        // A state of numbers and hex strings always serialises.
        let json = serde_json::to_vec_pretty(state).unwrap_or_default();
        llpm_nn::files::write_atomic(&path, |w| std::io::Write::write_all(w, &json)).map_err(|e| {
            CarError::File {
                path: path.clone(),
                reason: e.to_string(),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_survives_a_restart_and_a_bad_file_refuses_to_start() {
        let dir = tempfile::tempdir().unwrap();
        let store = PolicyStore::open(dir.path()).unwrap();
        assert_eq!(store.load_state().unwrap(), CarState::default());
        let mut state = CarState::default();
        state.accepted(9, None);
        state.accepted(5, Some("ab"));
        state.control_counter = Some(3);
        assert_eq!(state.highest_version, Some(9), "a rollback lowers nothing");
        assert!(state.rollback_taken("ab") && !state.rollback_taken("cd"));
        store.save_state(&state).unwrap();
        let again = PolicyStore::open(dir.path()).unwrap();
        assert_eq!(again.load_state().unwrap(), state);
        std::fs::write(again.state_path(), b"{\"highest_version\": \"x\"}").unwrap();
        let err = again.load_state().unwrap_err().to_string();
        assert!(
            err.contains("accepted.json") && err.contains("does not parse"),
            "{err}"
        );
    }

    #[test]
    fn only_the_newest_rollbacks_are_remembered() {
        let mut state = CarState::default();
        for i in 0..MAX_ROLLBACKS + 5 {
            state.accepted(1, Some(&format!("{i}")));
        }
        assert_eq!(state.rollbacks.len(), MAX_ROLLBACKS);
        assert!(
            !state.rollback_taken("0") && state.rollback_taken(&format!("{}", MAX_ROLLBACKS + 4))
        );
    }
}
