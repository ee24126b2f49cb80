//! The fit's data: `llpm` leaves out trajectories much longer than the median, and states
//! within the settle radius of `s*` count as settled.

use crate::config::{ProxyConfig, ProxyMethod};
use crate::dataset::ExpertDataset;
use crate::error::ProxyError;

/// `llpm`'s fit data: without the trajectories longer than `max_length_ratio` × the median
/// length, or `None` when that leaves out none (or the ratio is 0, or the method another).
pub(super) fn without_long_trajectories(
    data: &ExpertDataset,
    config: &ProxyConfig,
) -> Result<Option<ExpertDataset>, ProxyError> {
    if config.method != ProxyMethod::Llpm || config.max_length_ratio == 0.0 {
        return Ok(None);
    }
    let mut lengths: Vec<f32> = data.traj_lengths().iter().map(|&n| n as f32).collect();
    let limit = config.max_length_ratio * median(&mut lengths);
    let keep = |k: usize| data.traj_lengths()[k] as f32 <= limit;
    if (0..data.num_trajectories()).all(keep) {
        return Ok(None);
    }
    // The median trajectory and every shorter one stay (ratio >= 1), so the rest is a dataset.
    let (mut obs, mut kept) = (Vec::new(), Vec::new());
    for k in (0..data.num_trajectories()).filter(|&k| keep(k)) {
        obs.extend_from_slice(data.trajectory(k));
        kept.push(data.traj_lengths()[k]);
    }
    ExpertDataset::new(obs, data.obs_dim(), kept)
        .map(Some)
        .map_err(|e| ProxyError::Config {
            field: "max_length_ratio",
            value: format!("{} ({e})", config.max_length_ratio),
            expected: "a ratio that keeps a dataset with at least one transition",
        })
}

/// The distance of `s` from `goal` in units of the expert's per-feature spread (`inv_std`).
pub(super) fn scaled_distance(s: &[f32], goal: &[f32], inv_std: &[f32]) -> f32 {
    s.iter()
        .zip(goal)
        .zip(inv_std)
        .map(|((&x, &g), &w)| ((x - g) * w).powi(2))
        .sum::<f32>()
        .sqrt()
}

/// The settle radius: `settle_radius` × the median distance of the trajectories' first states
/// from `goal` ([`scaled_distance`]); 0 (nothing settles before the end) where trajectories
/// end in the goal set.
pub(super) fn settle_radius(
    data: &ExpertDataset,
    goal: &[f32],
    inv_std: &[f32],
    config: &ProxyConfig,
    final_is_goal: bool,
) -> f32 {
    let d = data.obs_dim();
    if final_is_goal {
        0.0
    } else {
        let mut start_dist: Vec<f32> = (0..data.num_trajectories())
            .map(|k| scaled_distance(&data.trajectory(k)[..d], goal, inv_std))
            .collect();
        config.settle_radius * median(&mut start_dist)
    }
}

/// The median of `values` (the upper one of an even count); sorts them.
pub(super) fn median(values: &mut [f32]) -> f32 {
    values.sort_by(f32::total_cmp);
    values[values.len() / 2]
}
