//! A small filled rollout shared by the rollout tests.

use super::{RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout};

pub(crate) fn layout() -> RolloutLayout {
    RolloutLayout {
        steps: 3,
        envs: 2,
        obs_dim: 4,
        act_dim: 1,
    }
}

pub(crate) fn filled(layout: &RolloutLayout) -> (RolloutHeader, Vec<f32>) {
    let mut body = vec![0.0; layout.body_len()];
    let arrays = RolloutBatchMut::new(&mut body, layout);
    for (i, v) in arrays.obs.iter_mut().enumerate() {
        *v = i as f32;
    }
    arrays.terminated[5] = 1.0;
    arrays.episodes[..3].copy_from_slice(&[-7.5, 4.0, 1.5]);
    let mut header = RolloutHeader::new(9, 1, 3, *layout);
    header.episode_count = 1;
    (header, body)
}

pub(crate) const EXPECT: RolloutExpect = RolloutExpect {
    run_id: 9,
    obs_dim: 4,
    act_dim: 1,
    steps: 3,
    envs: 2,
    discrete_actions: None,
    max_episode_steps: 500,
};
