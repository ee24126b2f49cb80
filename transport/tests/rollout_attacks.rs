//! The attacks on the rollout decoders found by reading the code, each reproduced as an input.

use llpm_transport::{
    decode_rollout, encode_rollout, RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader,
    RolloutLayout,
};

const RUN: u64 = 5;
const LAYOUT: RolloutLayout = RolloutLayout {
    steps: 8,
    envs: 2,
    obs_dim: 6,
    act_dim: 1,
};
/// Acrobot's shape: six observations, one of three discrete actions.
const EXPECT: RolloutExpect = RolloutExpect {
    run_id: RUN,
    obs_dim: 6,
    act_dim: 1,
    steps: 8,
    envs: 2,
    discrete_actions: Some(3),
    max_episode_steps: 500,
};

fn valid() -> (RolloutHeader, Vec<f32>) {
    let mut body = vec![0.0; LAYOUT.body_len()];
    let b = RolloutBatchMut::new(&mut body, &LAYOUT);
    b.obs.fill(0.5);
    b.act.fill(2.0);
    b.logp.fill(-1.1);
    b.reward.fill(-1.0);
    b.task_reward.fill(-1.0);
    (RolloutHeader::new(RUN, 0, 1, LAYOUT), body)
}

fn parse(header: RolloutHeader, body: &[f32]) -> Result<(), String> {
    match std::panic::catch_unwind(|| RolloutBatch::parse(header, body, &EXPECT).map(|_| ())) {
        Ok(result) => result.map_err(|e| e.to_string()),
        Err(_) => panic!("RolloutBatch::parse panicked on {header:?}"),
    }
}

#[test]
fn wrapping_sizes_are_refused_not_a_panic() {
    let (mut header, _) = valid();
    header.steps = 2_454_267_026;
    header.envs = 1 << 31;
    let err = parse(header, &[]).unwrap_err();
    assert!(err.contains("steps"), "{err}");
}

#[test]
fn a_batch_of_another_shape_than_the_runs_is_refused() {
    let one = RolloutLayout {
        steps: 1,
        envs: 1,
        ..LAYOUT
    };
    let body = vec![0.0; one.body_len()];
    let err = parse(RolloutHeader::new(RUN, 0, 1, one), &body).unwrap_err();
    assert!(err.contains("steps is 1, expected 8"), "{err}");
}

#[test]
fn discrete_actions_outside_0_to_n_are_refused() {
    let (header, body) = valid();
    let act = (LAYOUT.steps + 1) * LAYOUT.envs * LAYOUT.obs_dim;
    for bad in [3.0, 0.5, -1.0, 1e9] {
        let mut b = body.clone();
        b[act + 3] = bad;
        let err = parse(header, &b).unwrap_err();
        assert!(err.contains(&format!("`act` entry 3 is {bad}")), "{err}");
    }
}

#[test]
fn huge_finite_values_are_refused_with_array_index_and_bound() {
    let (header, body) = valid();
    let te = LAYOUT.steps * LAYOUT.envs;
    let obs = (LAYOUT.steps + 1) * LAYOUT.envs * LAYOUT.obs_dim;
    let cases = [
        (5, 3e38, "`obs` entry 5"),
        (obs + te + 1, -3e38, "`logp` entry 1"),
        (obs + 2 * te + 7, 3e38, "`reward` entry 7"),
        (obs + 3 * te, -2e9, "`task_reward` entry 0"),
    ];
    for (at, value, expected) in cases {
        let mut b = body.clone();
        b[at] = value;
        let err = parse(header, &b).unwrap_err();
        assert!(err.contains(expected), "{err} (wanted {expected})");
    }
}

#[test]
fn decode_bounds_the_body_by_the_header_before_allocating() {
    let (header, body) = valid();
    let mut bytes = Vec::new();
    encode_rollout(&header, &body, &mut bytes);
    // A body longer than the header says: refused, nothing allocated.
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 4096]);
    let mut out = Vec::new();
    assert!(decode_rollout(&longer, &mut out).is_err());
    assert_eq!(out.capacity(), 0);
    // A header claiming a huge body over a short one.
    let mut huge = header;
    huge.steps = u32::MAX;
    huge.envs = u32::MAX;
    encode_rollout(&huge, &body, &mut bytes);
    assert!(decode_rollout(&bytes, &mut out).is_err());
    assert_eq!(out.capacity(), 0);
}

#[test]
fn flags_episode_records_and_the_reserved_field_are_checked() {
    let (header, body) = valid();
    let te = LAYOUT.steps * LAYOUT.envs;
    let obs = (LAYOUT.steps + 1) * LAYOUT.envs * LAYOUT.obs_dim;
    let (terminated, final_obs) = (obs + 4 * te, obs + 6 * te);
    let episodes = final_obs + te * LAYOUT.obs_dim;
    let ended = |b: &mut Vec<f32>, length: f32| {
        b[terminated + 4] = 1.0;
        b[episodes..episodes + 3].copy_from_slice(&[-30.0, length, -30.0]);
    };
    let one = RolloutHeader {
        episode_count: 1,
        ..header
    };
    let mut b = body.clone();
    ended(&mut b, 30.0);
    assert_eq!(parse(one, &b), Ok(()));
    let cases: Vec<(RolloutHeader, Vec<f32>, &str)> = vec![
        (
            header,
            b.clone(),
            "episode_count (one record per ended episode) is 0, expected 1",
        ),
        (
            one,
            body.clone(),
            "episode_count (one record per ended episode) is 1, expected 0",
        ),
        (
            one,
            {
                let mut b = body.clone();
                ended(&mut b, 0.0);
                b
            },
            "`episodes` entry 1 is 0 (expected an integer in 1..=500)",
        ),
        (
            one,
            {
                let mut b = body.clone();
                ended(&mut b, 501.0);
                b
            },
            "`episodes` entry 1 is 501",
        ),
        (
            one,
            {
                let mut b = body.clone();
                ended(&mut b, 2.5);
                b
            },
            "`episodes` entry 1 is 2.5",
        ),
        (
            one,
            {
                let mut b = body.clone();
                ended(&mut b, 3.0);
                b[episodes] = 3e38;
                b
            },
            "`episodes` entry 0 is 3e38",
        ),
        (
            header,
            {
                let mut b = body.clone();
                b[terminated + te + 2] = -1.0;
                b
            },
            "`truncated` entry 2 is -1 (expected 0 or 1)",
        ),
        (
            header,
            {
                let mut b = body.clone();
                b[final_obs + 3] = f32::INFINITY;
                b
            },
            "`final_obs` entry 3 is inf (expected a finite value)",
        ),
        (
            header,
            {
                let mut b = body.clone();
                b[obs + te] = 1e4;
                b
            },
            "`logp` entry 0 is 1e4 (expected a value in [-1e6, 1e3])",
        ),
        (
            RolloutHeader {
                reserved: 1,
                ..header
            },
            body.clone(),
            "reserved is 1, expected 0",
        ),
        (
            RolloutHeader {
                episode_count: 17,
                ..header
            },
            body.clone(),
            "episode_count is 17, expected 0..=16",
        ),
    ];
    for (header, body, expected) in cases {
        let err = parse(header, &body).unwrap_err();
        assert!(err.contains(expected), "{err} (wanted {expected})");
    }
}

#[test]
fn values_at_their_bounds_are_accepted() {
    let (header, mut body) = valid();
    let te = LAYOUT.steps * LAYOUT.envs;
    let obs = (LAYOUT.steps + 1) * LAYOUT.envs * LAYOUT.obs_dim;
    body[0] = 1e9;
    body[1] = -1e9;
    body[2] = -0.0;
    body[obs] = 0.0;
    body[obs + 1] = 2.0;
    body[obs + te] = -1e6;
    body[obs + te + 1] = 1e3;
    body[obs + 2 * te] = 1e9;
    assert_eq!(parse(header, &body), Ok(()));
}

#[test]
fn every_header_size_is_bounded_before_it_is_used() {
    let (header, body) = valid();
    let cases = [
        (
            RolloutHeader { steps: 0, ..header },
            "steps is 0, expected 1..=1048576",
        ),
        (
            RolloutHeader {
                envs: u32::MAX,
                ..header
            },
            "envs is 4294967295, expected 1..=65536",
        ),
        (
            RolloutHeader {
                obs_dim: 1 << 31,
                ..header
            },
            "obs_dim is 2147483648",
        ),
        (
            RolloutHeader {
                act_dim: 0,
                ..header
            },
            "act_dim is 0",
        ),
        (
            RolloutHeader {
                steps: 1 << 20,
                envs: 1 << 16,
                ..header
            },
            "body bytes is 5772437618688, expected 1..=268435456",
        ),
    ];
    for (header, expected) in cases {
        let err = parse(header, &body).unwrap_err();
        assert!(err.contains(expected), "{err} (wanted {expected})");
        let mut bytes = Vec::new();
        encode_rollout(&header, &body, &mut bytes);
        let mut out = Vec::new();
        let err = decode_rollout(&bytes, &mut out).unwrap_err().to_string();
        assert!(err.contains(expected), "{err} (wanted {expected})");
        assert_eq!(out.capacity(), 0);
    }
}
