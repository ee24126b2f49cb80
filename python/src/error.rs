//! [`BindingError`]: every failure of the bindings, turned into a Python exception whose
//! message names the file, field or argument at fault (`OSError` for I/O, else `ValueError`).

use std::path::PathBuf;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::PyErr;

/// What went wrong in a call from Python.
#[derive(Debug, thiserror::Error)]
pub enum BindingError {
    /// A file could not be read or written.
    #[error("{path:?}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A config file or text that is not what llpm reads.
    #[error("{origin}: {reason}")]
    Config {
        /// The file or the shipped config's name.
        origin: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad argument (shape, length, value).
    #[error("{0}")]
    Argument(String),
    /// A policy or proxy file that llpm cannot use.
    #[error(transparent)]
    TensorFile(#[from] llpm_nn::TensorFileError),
    /// A reward model file that llpm cannot use.
    #[error(transparent)]
    Proxy(#[from] llpm_proxy::ProxyError),
    /// An expert dataset that llpm cannot read.
    #[error(transparent)]
    Dataset(#[from] llpm_proxy::DatasetError),
    /// A bad env option.
    #[error(transparent)]
    EnvConfig(#[from] llpm_sim::ConfigError),
    /// A bad action.
    #[error(transparent)]
    Action(#[from] llpm_sim::ActionError),
    /// A bad simulator state.
    #[error(transparent)]
    State(#[from] llpm_sim::StateError),
    /// A vector env's bad buffer or action.
    #[error(transparent)]
    VecEnv(#[from] llpm_sim::VecEnvError),
}

impl From<BindingError> for PyErr {
    fn from(err: BindingError) -> PyErr {
        let io = matches!(
            err,
            BindingError::Io { .. }
                | BindingError::TensorFile(llpm_nn::TensorFileError::Io { .. })
                | BindingError::Dataset(llpm_proxy::DatasetError::Io { .. })
                | BindingError::Proxy(llpm_proxy::ProxyError::File(
                    llpm_nn::TensorFileError::Io { .. }
                ))
        );
        // The message and its causes (an OS error's text), each once.
        let mut message = err.to_string();
        let mut cause = std::error::Error::source(&err);
        while let Some(c) = cause {
            let text = c.to_string();
            if !message.contains(&text) {
                message = format!("{message}: {text}");
            }
            cause = c.source();
        }
        if io {
            PyOSError::new_err(message)
        } else {
            PyValueError::new_err(message)
        }
    }
}

/// The bindings' result type.
pub type Result<T> = std::result::Result<T, BindingError>;

/// A [`BindingError::Argument`] from a message.
pub fn argument(message: impl Into<String>) -> BindingError {
    BindingError::Argument(message.into())
}
