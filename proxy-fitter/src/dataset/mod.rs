//! Expert datasets: state-only trajectories, read from and written to NPZ or CSV.

mod csv_format;
mod expert;
mod npy;
mod npz;
#[cfg(test)]
mod robustness;

pub use expert::{DatasetFormat, ExpertDataset};

/// Most values one array of an expert file may hold (observations, or trajectory lengths):
/// 2^28, 1 GiB of f32 (a million states of 268 features), checked before allocating.
pub const MAX_DATASET_VALUES: usize = 1 << 28;
