//! Errors of llpm-nn: only file and byte I/O can fail; shape mismatches in the maths panic.

use std::path::PathBuf;

/// A safetensors file (or an in-memory safetensors buffer) could not be written, read or
/// interpreted as the expected tensors.
///
/// `source_name` is the file path, or the name the caller gave an in-memory buffer (for
/// example `"weights message v12"`), so that every message says which data was wrong.
#[derive(Debug, thiserror::Error)]
pub enum TensorFileError {
    /// The file could not be created, written, synced, renamed or read.
    #[error("{path:?}: {action}")]
    Io {
        /// The file the operation was about.
        path: PathBuf,
        /// What was being done (`"reading"`, `"renaming the temporary file onto it"`, ...).
        action: &'static str,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a valid safetensors buffer (truncated, bad header, bad offsets).
    #[error("{source_name}: not a valid safetensors buffer ({len} bytes): {reason}")]
    Format {
        /// File path or buffer name.
        source_name: String,
        /// Length of the buffer that was parsed, in bytes.
        len: usize,
        /// What the safetensors parser reported.
        reason: String,
    },
    /// A tensor that was asked for is not in the file.
    #[error("{source_name}: tensor `{name}` is missing (the file holds: {available})")]
    MissingTensor {
        /// File path or buffer name.
        source_name: String,
        /// The tensor that was expected.
        name: String,
        /// Comma-separated names the file does hold.
        available: String,
    },
    /// A tensor has a data type other than the expected one.
    #[error("{source_name}: tensor `{name}` has dtype {got}, expected {expected}")]
    Dtype {
        /// File path or buffer name.
        source_name: String,
        /// The tensor.
        name: String,
        /// The dtype found in the file.
        got: String,
        /// The dtype expected.
        expected: &'static str,
    },
    /// A tensor has a shape other than the expected one.
    #[error("{source_name}: tensor `{name}` has shape {got:?}, expected {expected:?}")]
    Shape {
        /// File path or buffer name.
        source_name: String,
        /// The tensor.
        name: String,
        /// The shape found in the file.
        got: Vec<usize>,
        /// The shape expected.
        expected: Vec<usize>,
    },
    /// A tensor holds a value out of range (not finite, negative where a variance is
    /// expected, ...).
    #[error("{source_name}: tensor `{name}`: {reason}")]
    Value {
        /// File path or buffer name.
        source_name: String,
        /// The tensor.
        name: String,
        /// Which entry is wrong and what was expected.
        reason: String,
    },
    /// A metadata entry is missing or cannot be parsed, or holds a value out of range.
    #[error("{source_name}: metadata `{key}`: {reason}")]
    Metadata {
        /// File path or buffer name.
        source_name: String,
        /// The metadata key.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Two tensors (or two metadata entries) would get the same name in one file.
    #[error("{source_name}: `{name}` is given twice")]
    Duplicate {
        /// File path or buffer name.
        source_name: String,
        /// The name given twice.
        name: String,
    },
}

/// A file could not be written atomically (see [`crate::files::write_atomic`]); `path` is
/// the file that was to be written, `action` the step that failed.
#[derive(Debug, thiserror::Error)]
#[error("{path:?}: {action}")]
pub struct AtomicWriteError {
    /// The file that was to be written (not its temporary file).
    pub path: PathBuf,
    /// What was being done (`"creating a temporary file beside it"`, `"writing"`, ...).
    pub action: &'static str,
    /// The underlying I/O error.
    #[source]
    pub source: std::io::Error,
}

/// A CSV file could not be read, or a line or cell of it is not what was expected.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("{path:?}: reading")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A line, or a cell of it, is malformed: `{path}: line L[, column C[ (`name`)]]: message`.
    #[error("{path:?}: line {line}{}: {message}", column_text(*column, column_name.as_deref()))]
    At {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// 1-based column number, when one cell is at fault.
        column: Option<usize>,
        /// The header's name of that column, when known.
        column_name: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// `, column C (`name`)`, `, column C` or nothing.
fn column_text(column: Option<usize>, name: Option<&str>) -> String {
    match (column, name) {
        (Some(c), Some(name)) => format!(", column {c} (`{name}`)"),
        (Some(c), None) => format!(", column {c}"),
        (None, _) => String::new(),
    }
}
