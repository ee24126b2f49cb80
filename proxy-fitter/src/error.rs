//! Error types of llpm-proxy.

use std::path::PathBuf;

/// An expert dataset could not be read, written or validated.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be opened, read or written.
    #[error("{path:?}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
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
