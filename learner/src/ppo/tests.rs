//! PPO's gradients against finite differences, and chunked against unchunked.

use super::chunk::MinibatchInfo;
use super::*;

fn samples(n: usize, d: usize, w: usize, discrete: bool) -> Samples {
    let f = |i: usize, k: f32| ((i as f32 * 12.9898 + k).sin() * 43758.547).fract();
    Samples {
        obs: (0..n * d).map(|i| f(i, 1.0) * 2.0 - 1.0).collect(),
        act: (0..n * w)
            .map(|i| {
                if discrete {
                    (i % 3) as f32
                } else {
                    f(i, 2.0) * 2.0 - 1.0
                }
            })
            .collect(),
        logp: (0..n).map(|i| -1.0 - f(i, 3.0)).collect(),
        adv: (0..n).map(|i| f(i, 4.0) * 2.0 - 1.0).collect(),
        ret: (0..n).map(|i| f(i, 5.0)).collect(),
        value: (0..n).map(|i| f(i, 6.0) * 0.8).collect(),
    }
}

/// The minibatch loss recomputed from scratch in f64-accumulated f32, for finite differences.
fn total_loss(ppo: &mut Ppo, s: &Samples, idx: &[usize], info: MinibatchInfo) -> f32 {
    let (policy, critic) = (&mut ppo.policy_chunks[0], &mut ppo.critic_chunks[0]);
    policy.compute(&ppo.policy, s, idx, info, &ppo.config);
    critic.compute(&ppo.critic, s, idx, info.size, &ppo.config);
    let c = &ppo.config;
    policy.stats.pg_loss + c.vf_coef * critic.v_loss - c.ent_coef * policy.stats.entropy
        + policy.stats.bound_loss
}

/// Parameter `p` of the actor (0), the log-std (1) or the critic (2).
fn param_mut(ppo: &mut Ppo, which: usize, p: usize) -> &mut f32 {
    match which {
        0 => &mut ppo.policy.net.params_mut()[p],
        1 => &mut ppo.policy.log_std[p],
        _ => &mut ppo.critic.params_mut()[p],
    }
}

fn check_gradients(action: PolicyAction, bound_coef: f32) {
    let config = PpoConfig {
        hidden: vec![8],
        minibatch_size: 6,
        chunk_size: 6,
        ent_coef: 0.05,
        clip: 0.3,
        bound_coef,
        ..PpoConfig::default()
    };
    let discrete = matches!(action, PolicyAction::Discrete { .. });
    let mut ppo = Ppo::new(3, action, config, 11);
    ppo.policy.log_std.iter_mut().for_each(|l| *l = -0.3);
    if bound_coef > 0.0 {
        // Output biases that put the means of the first action beyond +1 and of the second
        // beyond −1 for most samples (the initial output weights are small).
        let last = ppo.policy.net.num_layers() - 1;
        let (_, bias) = ppo.policy.net.layer_mut(last);
        bias.copy_from_slice(&[1.3, -1.2]);
    }
    let mut s = samples(6, 3, action.wire_dim(), discrete);
    // Behaviour log-probabilities near the current policy's: four ratios inside the clip range
    // 1 ± 0.3 and two outside it (none near its edges, where the loss has a kink), so that
    // both branches of the surrogate are differentiated.
    let mut scratch = ppo.policy.net.scratch(6);
    let out = ppo.policy.net.forward(&s.obs, 6, &mut scratch);
    let mut logp = vec![0.0; 6];
    match action {
        PolicyAction::Continuous { act_dim } => llpm_nn::DiagGaussian::new(act_dim).log_prob_into(
            out,
            &ppo.policy.log_std,
            &s.act,
            &mut logp,
        ),
        PolicyAction::Discrete { n } => {
            llpm_nn::Categorical::new(n).log_prob_into(out, &s.act, &mut logp)
        }
    }
    let log_ratio = [0.4, -0.1, 0.05, 0.15, -0.2, -0.5];
    s.logp = logp.iter().zip(log_ratio).map(|(l, r)| l - r).collect();
    let idx: Vec<usize> = (0..6).collect();
    let info = MinibatchInfo {
        size: 6,
        adv_mean: 0.1,
        adv_std: 0.7,
    };
    total_loss(&mut ppo, &s, &idx, info);
    assert_eq!(
        ppo.policy_chunks[0].stats.bound_loss > 0.0,
        bound_coef > 0.0,
        "the bound loss is on exactly when asked for"
    );
    let clip_frac = ppo.policy_chunks[0].stats.clip_frac;
    assert!(
        (clip_frac - 2.0 / 6.0).abs() < 1e-6,
        "{action:?}: {clip_frac} of the samples clipped, expected 2 of 6"
    );
    let (ga, gl, gc) = (
        ppo.policy_chunks[0].grads.actor.clone(),
        ppo.policy_chunks[0].grads.log_std.clone(),
        ppo.critic_chunks[0].grads.clone(),
    );
    let h = 1e-2f32;
    let mut checked = 0;
    for which in 0..3 {
        let len = [ga.len(), gl.len(), gc.len()][which];
        // Each part with parameters (a discrete policy has no log-std) gets a gradient that is
        // not 0, or a 0 from a broken backward pass would match a 0 finite difference.
        let mut largest = 0.0f64;
        for p in (0..len).step_by(3) {
            let orig = *param_mut(&mut ppo, which, p);
            *param_mut(&mut ppo, which, p) = orig + h;
            let lp = total_loss(&mut ppo, &s, &idx, info) as f64;
            *param_mut(&mut ppo, which, p) = orig - h;
            let lm = total_loss(&mut ppo, &s, &idx, info) as f64;
            *param_mut(&mut ppo, which, p) = orig;
            let fd = (lp - lm) / (2.0 * h as f64);
            let g = [&ga, &gl, &gc][which][p] as f64;
            assert!(
                (fd - g).abs() < 2e-3 + 5e-2 * g.abs(),
                "{action:?} part {which} param {p}: fd {fd} vs analytic {g}"
            );
            largest = largest.max(fd.abs());
            checked += 1;
        }
        assert!(
            len == 0 || largest > 1e-3,
            "{action:?} part {which}: every checked gradient is 0 (largest {largest})"
        );
    }
    assert!(checked > 10);
}

#[test]
fn ppo_loss_gradient_matches_finite_differences_continuous() {
    check_gradients(PolicyAction::Continuous { act_dim: 2 }, 0.0);
}

#[test]
fn ppo_loss_gradient_with_the_action_bound_loss_matches_finite_differences() {
    check_gradients(PolicyAction::Continuous { act_dim: 2 }, 0.7);
}

#[test]
fn ppo_loss_gradient_matches_finite_differences_discrete() {
    check_gradients(PolicyAction::Discrete { n: 3 }, 0.0);
}

#[test]
fn chunked_gradient_equals_single_chunk_gradient() {
    let s = samples(32, 3, 2, false);
    let action = PolicyAction::Continuous { act_dim: 2 };
    let run = |chunk_size| {
        let config = PpoConfig {
            hidden: vec![8],
            minibatch_size: 32,
            chunk_size,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(3, action, config, 2);
        ppo.samples = Samples {
            obs: s.obs.clone(),
            act: s.act.clone(),
            logp: s.logp.clone(),
            adv: s.adv.clone(),
            ret: s.ret.clone(),
            value: s.value.clone(),
        };
        let idx: Vec<usize> = (0..32).collect();
        let (mut policy, mut critic, e) = ppo.sides(32);
        policy.step(e.samples, &idx, e.cfg);
        critic.step(e.samples, &idx, e.cfg);
        let g = &ppo.policy_grads;
        [g.actor.clone(), g.log_std.clone(), ppo.critic_grads.clone()]
    };
    let (one, four) = (run(32), run(8));
    for (part, (one, four)) in ["actor", "log-std", "critic"]
        .iter()
        .zip(one.iter().zip(&four))
    {
        assert!(
            one.iter().any(|g| g.abs() > 1e-4),
            "{part}: the unchunked gradient is 0"
        );
        assert_eq!(one.len(), four.len(), "{part}");
        for (k, (a, b)) in one.iter().zip(four).enumerate() {
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                "{part} param {k}: {a} vs {b}"
            );
        }
    }
}

/// A 16 × 4 rollout of `ppo`'s policy (3 observations, 2 actions), stamped with
/// `policy_version`; `shift` is added to every behaviour log-probability, as if an older
/// policy had been less (shift < 0) or more likely to take the actions.
fn rollout(
    ppo: &Ppo,
    policy_version: u64,
    shift: f32,
) -> (llpm_transport::RolloutHeader, Vec<f32>) {
    use llpm_transport::{RolloutBatchMut, RolloutHeader, RolloutLayout};
    let layout = RolloutLayout {
        steps: 16,
        envs: 4,
        obs_dim: 3,
        act_dim: 2,
    };
    let te = layout.steps * layout.envs;
    let mut body = vec![0.0; layout.body_len()];
    let b = RolloutBatchMut::new(&mut body, &layout);
    let f = |i: usize, k: f32| ((i as f32 * 12.9898 + k).sin() * 43758.547).fract();
    for (i, v) in b.obs.iter_mut().enumerate() {
        *v = f(i, 1.0) * 2.0 - 1.0;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut scratch = ppo.policy.scratch(te);
    ppo.policy.act_into(
        &b.obs[..te * 3],
        &mut scratch,
        Some(&mut rng),
        b.act,
        b.logp,
    );
    b.logp.iter_mut().for_each(|l| *l += shift);
    for (i, r) in b.reward.iter_mut().enumerate() {
        *r = f(i, 2.0);
    }
    b.task_reward.copy_from_slice(b.reward);
    (RolloutHeader::new(1, 0, policy_version, layout), body)
}

/// The advantages, returns and policy after one update on the `rollout` of
/// (`policy_version`, `shift`) at `version`, with `ppo.vtrace` as given.
fn update_on(vtrace: bool, policy_version: u64, shift: f32, version: u64) -> [Vec<f32>; 3] {
    let action = PolicyAction::Continuous { act_dim: 2 };
    let config = PpoConfig {
        hidden: vec![8],
        minibatch_size: 32,
        chunk_size: 16,
        epochs: 2,
        vtrace,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(3, action, config, 3);
    let (header, body) = rollout(&ppo, policy_version, shift);
    let expect = llpm_transport::RolloutExpect {
        run_id: 1,
        obs_dim: 3,
        act_dim: 2,
        steps: 16,
        envs: 4,
        discrete_actions: None,
        max_episode_steps: 1000,
    };
    let batch = RolloutBatch::parse(header, &body, &expect).unwrap();
    ppo.update(&[batch], version, &[0.0; 64], 0.0);
    [
        ppo.samples.adv.clone(),
        ppo.samples.ret.clone(),
        ppo.policy.net.params().to_vec(),
    ]
}

#[test]
fn a_batch_of_the_current_version_gets_plain_gae() {
    // The same bits with V-trace on or off: it only touches batches of older versions.
    assert_eq!(update_on(true, 4, 1.0, 4), update_on(false, 4, 1.0, 4));
}

#[test]
fn a_lagged_batch_gets_vtrace_advantages_and_targets() {
    let plain = update_on(false, 3, -1.0, 4);
    let vtrace = update_on(true, 3, -1.0, 4);
    // Behaviour log-probabilities 1 lower: every ratio π/μ is e ≈ 2.7, truncated to 1 by
    // ρ̄ = c̄ = 1, so V-trace is GAE here.
    assert_eq!(plain, vtrace);
    // 1 higher: ratios e^-1 cut the traces, and the targets move towards the critic's values.
    let plain = update_on(false, 3, 1.0, 4);
    let vtrace = update_on(true, 3, 1.0, 4);
    for (k, name) in ["advantages", "returns", "policy"].iter().enumerate() {
        assert_ne!(plain[k], vtrace[k], "{name}");
    }
    // The same batch stamped with the current version is not corrected.
    assert_eq!(plain, update_on(true, 4, 1.0, 4));
}

/// The bits of `xs`, so that a comparison tells -0.0 from 0.0 and NaN from NaN.
fn bits(xs: &[f32]) -> Vec<u32> {
    xs.iter().map(|x| x.to_bits()).collect()
}

/// Everything two updates leave behind (networks, log-std, Adam moments, the stats of both
/// updates), as bits, from a learner whose update runs on a rayon pool of `threads`.
fn two_updates_on(threads: usize) -> Vec<Vec<u32>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let action = PolicyAction::Continuous { act_dim: 2 };
    let config = PpoConfig {
        hidden: vec![8, 8],
        minibatch_size: 32,
        // 4 chunks per minibatch: with more than one thread they run in parallel.
        chunk_size: 8,
        epochs: 3,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(3, action, config, 7);
    let expect = llpm_transport::RolloutExpect {
        run_id: 1,
        obs_dim: 3,
        act_dim: 2,
        steps: 16,
        envs: 4,
        discrete_actions: None,
        max_episode_steps: 1000,
    };
    let mut out = Vec::new();
    for version in [1, 2] {
        // One batch of the current version (GAE) and one a version behind (V-trace).
        let (h_now, b_now) = rollout(&ppo, version, 0.0);
        let (h_old, b_old) = rollout(&ppo, version - 1, 0.5);
        let batches = [
            RolloutBatch::parse(h_now, &b_now, &expect).unwrap(),
            RolloutBatch::parse(h_old, &b_old, &expect).unwrap(),
        ];
        let stats = pool.install(|| ppo.update(&batches, version, &[0.0; 128], 0.3));
        let p = stats;
        out.push(bits(&[
            p.pg_loss,
            p.v_loss,
            p.entropy,
            p.approx_kl,
            p.clip_frac,
            p.explained_var,
        ]));
    }
    let s = ppo.state();
    out.push(bits(s.policy.net.params()));
    out.push(bits(&s.policy.log_std));
    out.push(bits(s.critic.params()));
    for adam in [&s.adam_actor, &s.adam_log_std, &s.adam_critic] {
        out.push(bits(adam.first_moment()));
    }
    out
}

#[test]
fn an_update_gives_the_same_bits_on_1_2_and_3_threads() {
    let one = two_updates_on(1);
    // The update changed the networks, so equal bits are not two untouched inits.
    let fresh = Ppo::new(
        3,
        PolicyAction::Continuous { act_dim: 2 },
        PpoConfig {
            hidden: vec![8, 8],
            ..PpoConfig::default()
        },
        7,
    );
    assert_ne!(
        one[2],
        bits(fresh.policy.net.params()),
        "the update did nothing"
    );
    for threads in [2, 3] {
        let many = two_updates_on(threads);
        for (k, (a, b)) in one.iter().zip(&many).enumerate() {
            assert_eq!(a, b, "part {k}: 1 thread vs {threads}");
        }
    }
}

#[test]
fn ppo_trains_on_the_batch_reward_and_never_on_the_task_reward() {
    // The same rollout twice, once with its task reward replaced by junk: the update must not
    // move. Then with its reward scaled: the advantages must.
    let action = PolicyAction::Continuous { act_dim: 2 };
    let config = PpoConfig {
        hidden: vec![8],
        minibatch_size: 32,
        chunk_size: 16,
        epochs: 1,
        ..PpoConfig::default()
    };
    let expect = llpm_transport::RolloutExpect {
        run_id: 1,
        obs_dim: 3,
        act_dim: 2,
        steps: 16,
        envs: 4,
        discrete_actions: None,
        max_episode_steps: 1000,
    };
    let update = |edit: &dyn Fn(&mut llpm_transport::RolloutBatchMut<'_>)| {
        let mut ppo = Ppo::new(3, action, config.clone(), 3);
        let (header, mut body) = rollout(&ppo, 0, 0.0);
        let layout = header.layout();
        edit(&mut llpm_transport::RolloutBatchMut::new(
            &mut body, &layout,
        ));
        let batch = RolloutBatch::parse(header, &body, &expect).unwrap();
        ppo.update(&[batch], 0, &[0.0; 64], 0.0);
        (bits(&ppo.samples.ret), bits(ppo.policy.net.params()))
    };
    let plain = update(&|_| {});
    let other_task = update(&|b| b.task_reward.iter_mut().for_each(|r| *r = -7.0));
    assert_eq!(plain, other_task, "the task reward reached the update");
    let other_reward = update(&|b| b.reward.iter_mut().for_each(|r| *r *= 2.0));
    assert_ne!(
        plain.0, other_reward.0,
        "the batch reward did not reach the returns"
    );
}

/// The observation statistics after one update on `rollout` with obs entry `at` set to
/// `value`, clipping to `ranges`.
fn normaliser_after(ranges: Vec<(f32, f32)>, at: usize, value: f32) -> (Vec<f64>, Vec<f64>) {
    let action = PolicyAction::Continuous { act_dim: 2 };
    let mut ppo = Ppo::new(3, action, PpoConfig::default(), 3);
    ppo.clip_observations_to(ranges);
    let (header, mut body) = rollout(&ppo, 0, 0.0);
    body[at] = value;
    let expect = llpm_transport::RolloutExpect {
        run_id: 1,
        obs_dim: 3,
        act_dim: 2,
        steps: 16,
        envs: 4,
        discrete_actions: None,
        max_episode_steps: 1000,
    };
    let batch = RolloutBatch::parse(header, &body, &expect).unwrap();
    ppo.update(&[batch], 0, &[0.0; 64], 0.0);
    let norm = &ppo.policy.obs_norm;
    (norm.mean().to_vec(), norm.m2().to_vec())
}

#[test]
fn a_forged_observation_reaches_the_normaliser_clipped_to_its_range() {
    // The rollout's observations are in (−3, 1).
    let ranges = vec![(-4.0, 4.0); 3];
    // An observation of 1e6 (within the transport's ±1e9) moves the statistics no further
    // than one at the range's edge: the same bits.
    let forged = normaliser_after(ranges.clone(), 4, 1e6);
    let edge = normaliser_after(ranges.clone(), 4, 4.0);
    assert_eq!(forged, edge);
    // Without ranges it would have moved the mean of entry 1 by about 1e6 / 64.
    let unclipped = normaliser_after(Vec::new(), 4, 1e6);
    assert!(unclipped.0[1] > 1e4, "{:?}", unclipped.0);
    assert!(forged.0[1].abs() < 2.0, "{:?}", forged.0);
    // Values within their ranges pass unchanged: the same bits as without clipping.
    assert_eq!(
        normaliser_after(ranges, 4, 0.5),
        normaliser_after(Vec::new(), 4, 0.5)
    );
}
