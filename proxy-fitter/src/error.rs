//! Error types of llpm-proxy.

use std::path::PathBuf;

/// An expert dataset could not be read, written or validated.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be opened or read.
    #[error("{path:?}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file could not be written (atomically: a file already there is left as it was).
    #[error(transparent)]
    Write(#[from] llpm_nn::files::AtomicWriteError),
    /// The file is not a valid NPZ (zip) archive.
    #[error("{path:?}: not a valid NPZ archive: {reason}")]
    Zip {
        /// The file.
        path: PathBuf,
        /// What the zip reader reported.
        reason: String,
    },
    /// The archive lacks an array the format requires.
    #[error("{path:?}: missing array `{name}` (expected `observations` and `traj_lengths`)")]
    MissingArray {
        /// The file.
        path: PathBuf,
        /// The missing array's name.
        name: String,
    },
    /// An array in the archive is not a valid `.npy` array of a supported type.
    #[error("{path:?}: array `{name}`: {reason}")]
    BadArray {
        /// The file.
        path: PathBuf,
        /// The array's name.
        name: String,
        /// What is wrong and what was expected.
        reason: String,
    },
    /// A CSV cell or line is malformed.
    #[error("{path:?}: line {line}, column {column}: {reason}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number (0 when the whole line is at fault).
        column: usize,
        /// What is wrong and what was expected.
        reason: String,
    },
    /// The observations have a different width than the environment's.
    #[error("{path:?}: `observations` has {got} columns, expected {expected}")]
    ObsDim {
        /// The file.
        path: PathBuf,
        /// Width found.
        got: usize,
        /// Width expected.
        expected: usize,
    },
    /// The contents are inconsistent (lengths, non-finite values, no transition).
    #[error("{path:?}: {reason}")]
    Invalid {
        /// The file (or `<memory>` for a dataset built in memory).
        path: PathBuf,
        /// What is wrong and what was expected.
        reason: String,
    },
    /// The file extension names no known dataset format.
    #[error("{path:?}: unknown dataset format (expected a directory holding observations.npz, or a .npz or .csv file)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
}

/// A proxy model could not be fitted, stored or loaded.
#[derive(Debug, thiserror::Error)]
pub enum ProxyError {
    /// Reading or writing the tensors failed.
    #[error(transparent)]
    File(#[from] llpm_nn::TensorFileError),
    /// A metadata entry is missing or malformed.
    #[error("{source_name}: metadata `{key}`: {reason}")]
    Metadata {
        /// The file or message.
        source_name: String,
        /// The metadata key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The dataset does not fit the environment.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A configuration value is out of range.
    #[error("[proxy] {field} = {value}: {expected}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// The fitted landscape is degenerate (for example constant), so it cannot guide PPO.
    #[error("the {method} fit is degenerate: {reason} (V(s*) = {v_goal:.4}, V on expert states in [{v_min:.4}, {v_max:.4}], V decreases on {descending:.1}% of the moving expert transitions); try other `proxy.beta1`, `proxy.c` or more updates")]
    Degenerate {
        /// The method.
        method: &'static str,
        /// Which check failed.
        reason: String,
        /// V at the goal.
        v_goal: f32,
        /// Minimum V over expert states.
        v_min: f32,
        /// Maximum V over expert states.
        v_max: f32,
        /// Percentage of moving expert transitions along which V decreases.
        descending: f32,
    },
}

/// A `[proxy]` value out of range (see [`ProxyConfig::validate`](crate::ProxyConfig::validate)).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[proxy] {field} = {value}: {expected}")]
pub struct ProxyConfigError {
    /// The key.
    pub field: &'static str,
    /// Its value, as text.
    pub value: String,
    /// What is expected.
    pub expected: &'static str,
}

impl From<ProxyConfigError> for ProxyError {
    fn from(e: ProxyConfigError) -> Self {
        ProxyError::Config {
            field: e.field,
            value: e.value,
            expected: e.expected,
        }
    }
}

/// A `[gaifo]` value out of range (see [`GaifoConfig::validate`](crate::GaifoConfig::validate)).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[gaifo] {field} = {value}: {expected}")]
pub struct GaifoConfigError {
    /// The key.
    pub field: &'static str,
    /// Its value, as text.
    pub value: String,
    /// What is expected.
    pub expected: &'static str,
}
