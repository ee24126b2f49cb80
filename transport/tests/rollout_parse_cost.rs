//! What [`RolloutBatch::parse`] costs on a 2 MB batch, printed (the learner runs it on every
//! batch; run with `--release --nocapture` to read the figure). Asserts only that it accepts.

use std::time::Instant;

use llpm_transport::{RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout};

/// Walker's dims, 512 steps × 21 envs: 2.07 MB of `f32`.
const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 512,
    envs: 21,
    obs_dim: 17,
    act_dim: 6,
};

#[test]
fn parse_cost_of_a_2_mb_batch() {
    let mut body = vec![0.0f32; LAYOUT.body_len()];
    let b = RolloutBatchMut::new(&mut body, &LAYOUT);
    for (i, v) in b.obs.iter_mut().enumerate() {
        *v = (i % 97) as f32 * 0.1 - 4.0;
    }
    for (i, v) in b.act.iter_mut().enumerate() {
        *v = (i % 13) as f32 * 0.2 - 1.2;
    }
    b.logp.fill(-5.5);
    b.reward.fill(0.25);
    b.task_reward.fill(0.5);
    let header = RolloutHeader::new(1, 0, 0, LAYOUT);
    let expect = RolloutExpect {
        run_id: 1,
        obs_dim: 17,
        act_dim: 6,
        steps: 512,
        envs: 21,
        discrete_actions: None,
        max_episode_steps: 1000,
    };
    let rounds = if cfg!(debug_assertions) { 3 } else { 200 };
    let mut times = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let start = Instant::now();
        let batch = RolloutBatch::parse(header, std::hint::black_box(&body), &expect);
        let us = start.elapsed().as_secs_f64() * 1e6;
        assert!(batch.is_ok(), "{batch:?}");
        times.push(us);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "RolloutBatch::parse of {:.2} MB: median {:.1} µs, best {:.1} µs, worst {:.1} µs ({rounds} rounds)",
        (body.len() * 4) as f64 / 1e6,
        times[rounds / 2],
        times[0],
        times[rounds - 1],
    );
}
