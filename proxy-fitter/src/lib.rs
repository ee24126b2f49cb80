//! llpm-proxy: proxy models (LLPM, Lyapunov risk, quadratic), the GAIfO discriminator,
//! reward transforms, and expert dataset I/O (NPZ and CSV).
//! Depends on llpm-nn only: knows nothing of simulators or transport.
#![warn(missing_docs)]

mod atomic;
pub mod dataset;
mod error;

pub use dataset::ExpertDataset;
pub use error::DatasetError;
