//! Expert datasets: state-only trajectories, read from and written to NPZ or CSV.

mod csv_format;
mod expert;
mod npy;
mod npz;

pub use expert::{DatasetFormat, ExpertDataset};
