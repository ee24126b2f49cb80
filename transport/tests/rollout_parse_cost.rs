//! [`RolloutBatch::parse`] on a 2 MB batch: it accepts a valid one and checks every value of
//! it — a single bad value at the very end of any array is found and named. What it costs is
//! printed (run with `--release --nocapture`; the figure, not an assertion).

use std::time::Instant;

use llpm_transport::{RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout};

/// Walker's dims, 512 steps × 21 envs: 2.07 MB of `f32`.
const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 512,
    envs: 21,
    obs_dim: 17,
    act_dim: 6,
};

/// Sets the last entry of one of a batch's arrays.
type SetLast = fn(&mut RolloutBatchMut<'_>, f32);

#[test]
fn parse_checks_every_value_of_a_2_mb_batch_and_prints_its_cost() {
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
    // Every array is read to its end: one bad value in its last entry is refused by name.
    let bad: [(&str, SetLast); 5] = [
        ("obs", |b, v| *b.obs.last_mut().unwrap() = v),
        ("act", |b, v| *b.act.last_mut().unwrap() = v),
        ("logp", |b, v| *b.logp.last_mut().unwrap() = v),
        ("reward", |b, v| *b.reward.last_mut().unwrap() = v),
        ("task_reward", |b, v| *b.task_reward.last_mut().unwrap() = v),
    ];
    for (array, entry) in bad {
        let mut broken = body.clone();
        let mut b = RolloutBatchMut::new(&mut broken, &LAYOUT);
        entry(&mut b, f32::NAN);
        let err = RolloutBatch::parse(header, &broken, &expect).unwrap_err();
        assert!(
            err.to_string().contains(&format!("`{array}`")),
            "{array}: {err}"
        );
        let mut b = RolloutBatchMut::new(&mut broken, &LAYOUT);
        entry(&mut b, 1e12);
        assert!(
            RolloutBatch::parse(header, &broken, &expect).is_err(),
            "{array}: 1e12"
        );
    }
    println!(
        "RolloutBatch::parse of {:.2} MB: median {:.1} µs, best {:.1} µs, worst {:.1} µs ({rounds} rounds)",
        (body.len() * 4) as f64 / 1e6,
        times[rounds / 2],
        times[0],
        times[rounds - 1],
    );
}
