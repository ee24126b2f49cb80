//! What the checkpoint tests share: a small learner and discriminator, rollouts and GAIfO
//! transitions made from seeds, and the bits to compare.

use llpm_nn::{Policy, PolicyAction};
use llpm_proxy::{Discriminator, ExpertDataset, GaifoConfig, GaifoStats};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::save::checkpoint_file;
use crate::config::PpoConfig;
use crate::ppo::{Ppo, PpoStats};
use llpm_transport::{RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout};
use rand::Rng;

pub(super) const OBS: usize = 3;
pub(super) const K: u64 = 5;
pub(super) const SAVE_AT: u64 = 2;
pub(super) const CONT: PolicyAction = PolicyAction::Continuous { act_dim: 2 };

pub(super) fn config() -> PpoConfig {
    PpoConfig {
        hidden: vec![16, 16],
        minibatch_size: 32,
        chunk_size: 16,
        epochs: 3,
        ent_coef: 0.01,
        log_std_init: -0.5,
        ..PpoConfig::default()
    }
}

/// A rollout of 16 steps × 4 envs, actions sampled from the learner's current policy,
/// with some terminations and truncations; `k` seeds it.
pub(super) fn rollout(ppo: &Ppo, k: u64) -> (RolloutHeader, Vec<f32>) {
    let layout = RolloutLayout {
        steps: 16,
        envs: 4,
        obs_dim: OBS,
        act_dim: ppo.policy.action.wire_dim(),
    };
    let te = layout.steps * layout.envs;
    let mut body = vec![0.0; layout.body_len()];
    let mut rng = ChaCha8Rng::seed_from_u64(1000 + k);
    let b = RolloutBatchMut::new(&mut body, &layout);
    for v in b.obs.iter_mut() {
        *v = rng.random_range(-2.0..2.0) + k as f32 * 0.1;
    }
    let mut scratch = ppo.policy.scratch(te);
    ppo.policy.act_into(
        &b.obs[..te * OBS],
        &mut scratch,
        Some(&mut rng),
        b.act,
        b.logp,
    );
    let mut ended = 0;
    for i in 0..te {
        b.reward[i] = rng.random_range(-1.0..1.0);
        b.task_reward[i] = b.reward[i];
        if i % 7 == 3 {
            b.terminated[i] = 1.0;
        } else if i % 11 == 5 {
            b.truncated[i] = 1.0;
            for v in &mut b.final_obs[i * OBS..(i + 1) * OBS] {
                *v = rng.random_range(-2.0..2.0);
            }
        } else {
            continue;
        }
        // The transport wants one episode record (task return, length, return) per end.
        b.episodes[ended * 3..ended * 3 + 3].copy_from_slice(&[b.reward[i], 1.0, b.reward[i]]);
        ended += 1;
    }
    let mut header = RolloutHeader::new(1, 0, k, layout);
    header.episode_count = ended as u32;
    (header, body)
}

/// What the learner expects of [`rollout`]'s batches for `policy`.
pub(super) fn expect(policy: &Policy) -> RolloutExpect {
    RolloutExpect {
        run_id: 1,
        obs_dim: OBS,
        act_dim: policy.action.wire_dim(),
        steps: 16,
        envs: 4,
        discrete_actions: match policy.action {
            PolicyAction::Discrete { n } => Some(n),
            PolicyAction::Continuous { .. } => None,
        },
        max_episode_steps: 1000,
    }
}

/// GAIfO "learner transitions" of iteration `k`.
pub(super) fn transitions(k: u64) -> (Vec<f32>, Vec<f32>) {
    let s: Vec<f32> = (0..60 * OBS)
        .map(|i| ((i as u64 + 7 * k) as f32 * 0.37).sin())
        .collect();
    let next = s.iter().map(|x| x * 1.1 + 0.05).collect();
    (s, next)
}

pub(super) fn expert() -> ExpertDataset {
    let obs: Vec<f32> = (0..40 * OBS).map(|i| (i as f32 * 0.61).cos()).collect();
    ExpertDataset::new(obs, OBS, vec![10; 4]).unwrap()
}

pub(super) fn gaifo_config() -> GaifoConfig {
    GaifoConfig {
        hidden: vec![8, 8],
        updates_per_iteration: 3,
        batch_size: 16,
        ..GaifoConfig::default()
    }
}

/// PPO (and GAIfO) iterations `range` of `K`: two rollouts per update.
pub(super) fn iterate(
    ppo: &mut Ppo,
    mut disc: Option<&mut Discriminator>,
    range: std::ops::Range<u64>,
) -> Vec<(PpoStats, Option<GaifoStats>)> {
    let expect = expect(&ppo.policy);
    range
        .map(|k| {
            let gaifo = disc.as_deref_mut().map(|d| {
                let (s, n) = transitions(k);
                d.update(&s, &n)
            });
            let raw = [rollout(ppo, 2 * k), rollout(ppo, 2 * k + 1)];
            let batches: Vec<RolloutBatch<'_>> = raw
                .iter()
                .map(|(h, b)| RolloutBatch::parse(*h, b, &expect).unwrap())
                .collect();
            let zeros = vec![0.0; 2 * 16 * 4];
            let stats = ppo.update(&batches, 0, &zeros, k as f32 / K as f32);
            (stats, gaifo)
        })
        .collect()
}

/// Every stored bit of a learner (and discriminator): the checkpoint's bytes.
pub(super) fn state_bytes(ppo: &Ppo, disc: Option<&Discriminator>) -> Vec<u8> {
    checkpoint_file(ppo, disc, "{}")
        .unwrap()
        .to_bytes()
        .unwrap()
}

pub(super) fn stats_bits(stats: &[(PpoStats, Option<GaifoStats>)]) -> Vec<Vec<u64>> {
    stats
        .iter()
        .map(|(u, g)| {
            let mut bits: Vec<u64> = [
                u.pg_loss,
                u.v_loss,
                u.entropy,
                u.approx_kl,
                u.clip_frac,
                u.explained_var,
                u.lr,
            ]
            .iter()
            .map(|v| v.to_bits() as u64)
            .collect();
            bits.extend([u.epochs as u64, u.samples as u64]);
            if let Some(g) = g {
                bits.extend([g.loss, g.d_expert, g.d_learner].map(|v| v.to_bits() as u64));
            }
            bits
        })
        .collect()
}

pub(super) fn params_bits(ppo: &Ppo) -> Vec<u32> {
    ppo.policy
        .net
        .params()
        .iter()
        .chain(&ppo.policy.log_std)
        .chain(ppo.critic.params())
        .map(|v| v.to_bits())
        .collect()
}
