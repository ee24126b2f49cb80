//! The expert normaliser: per-feature mean and `1/std` of the expert states, which the
//! networks' inputs, the settle radius and the quadratic proxy's weights are measured in.

use crate::dataset::ExpertDataset;

/// Per-feature mean and `1/std` of the expert states, the std floored at `std_floor`.
pub(crate) fn expert_normalizer(dataset: &ExpertDataset, std_floor: f64) -> (Vec<f32>, Vec<f32>) {
    let d = dataset.obs_dim();
    let n = dataset.num_states() as f64;
    let mut mean = vec![0.0f64; d];
    for s in dataset.observations().chunks_exact(d) {
        for i in 0..d {
            mean[i] += s[i] as f64 / n;
        }
    }
    let mut var = vec![0.0f64; d];
    for s in dataset.observations().chunks_exact(d) {
        for i in 0..d {
            var[i] += (s[i] as f64 - mean[i]).powi(2) / n;
        }
    }
    let inv_std = var
        .iter()
        .map(|v| 1.0 / v.sqrt().max(std_floor) as f32)
        .collect();
    (mean.iter().map(|&m| m as f32).collect(), inv_std)
}
