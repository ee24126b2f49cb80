//! `rollout`: a rollout message as the learner receives it, on both media. Over Zenoh the
//! bytes go through `decode_rollout` then `RolloutBatch::parse`; over iceoryx2 the header
//! and a body of whatever length arrived go to `RolloutBatch::parse` directly. Each is
//! checked against every env's `RolloutExpect`; whatever is accepted is read in full.
//!
//! Seeds: honest batches of 8 steps × 2 envs of every env (stepped with random actions,
//! one with an episode ended early), and a 1 × 1 batch no run accepts.

use llpm_sim::{ActionSpace, AnyEnv, Env};
use llpm_transport::rollout::ROLLOUT_HEADER_BYTES;
use llpm_transport::{
    decode_rollout, encode_rollout, RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader,
    RolloutLayout, EPISODE_RECORD,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::target::{Field, Rejection, Shape, Target};

const STEPS: usize = 8;
const ENVS: usize = 2;
const RUN: u64 = 0x5eed;

/// The rollout target.
pub struct Rollout {
    expects: Vec<RolloutExpect>,
    seeds: Vec<Vec<u8>>,
    body: Vec<f32>,
    shm_body: Vec<f32>,
}

impl Rollout {
    /// Builds the seeds by stepping every env.
    pub fn new() -> Self {
        let mut seeds = Vec::new();
        let mut expects = Vec::new();
        for (k, env) in super::envs::all().into_iter().enumerate() {
            expects.push(expect(&env, RUN));
            seeds.push(collect(&env, STEPS, ENVS, k as u64, None));
            seeds.push(collect(&env, STEPS, ENVS, 100 + k as u64, Some(3)));
        }
        let first = &super::envs::all()[0];
        seeds.push(collect(first, 1, 1, 7, None));
        Self {
            expects,
            seeds,
            body: Vec::new(),
            shm_body: Vec::new(),
        }
    }

    /// Parses against every expectation; `Ok` if one accepts.
    fn parse(&self, header: RolloutHeader, body: &[f32]) -> Result<(), Rejection> {
        let mut first_error = None;
        for expect in &self.expects {
            match RolloutBatch::parse(header, body, expect) {
                Ok(batch) => {
                    read_all(&batch);
                    return Ok(());
                }
                Err(e) if expect.obs_dim == header.obs_dim as usize => first_error = Some(e),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        Err(first_error.map_or_else(|| "no expectation".into(), Into::into))
    }
}

impl Target for Rollout {
    fn name(&self) -> &'static str {
        "rollout"
    }

    fn seeds(&self) -> Vec<Vec<u8>> {
        self.seeds.clone()
    }

    fn shape(&self) -> Shape {
        header_shape()
    }

    fn run(&mut self, input: &[u8]) -> Result<(), Rejection> {
        // iceoryx2: the header and the body as they arrived, with no length check before.
        let shm = RolloutHeader::from_bytes(input).map(|header| {
            self.shm_body.clear();
            let rest = &input[ROLLOUT_HEADER_BYTES..];
            self.shm_body.extend(
                rest.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            );
            self.parse(header, &self.shm_body).is_ok()
        });
        // Zenoh: the bytes as one message.
        let mut body = std::mem::take(&mut self.body);
        let zenoh = decode_rollout(input, &mut body)
            .map_err(Rejection::from)
            .and_then(|header| self.parse(header, &body));
        self.body = body;
        assert!(
            zenoh.is_err() || shm == Ok(true),
            "a message accepted over Zenoh is refused over iceoryx2"
        );
        zenoh
    }
}

/// Where a rollout message's header fields lie; the body of `f32`s follows.
pub(super) fn header_shape() -> Shape {
    let mut fields = vec![Field::new(0, 4), Field::new(4, 4)];
    fields.extend([8, 16, 24].map(|at| Field::new(at, 8)));
    fields.extend((32..64).step_by(4).map(|at| Field::new(at, 4)));
    Shape {
        fields,
        f32_body: Some(ROLLOUT_HEADER_BYTES),
        tokens: Vec::new(),
        structured: None,
    }
}

/// Every seed message of the rollout target.
pub(super) fn seed_messages() -> Vec<Vec<u8>> {
    Rollout::new().seeds
}

/// Reads every array of an accepted batch, as the learner would.
fn read_all(batch: &RolloutBatch<'_>) {
    let arrays = [
        batch.obs(),
        batch.act(),
        batch.logp(),
        batch.reward(),
        batch.task_reward(),
        batch.terminated(),
        batch.truncated(),
        batch.final_obs(),
        batch.episodes(),
    ];
    let sum: f64 = arrays
        .iter()
        .flat_map(|a| a.iter())
        .map(|&v| f64::from(v))
        .sum();
    std::hint::black_box((sum, batch.header(), batch.layout()));
}

/// The expectation of a run of `env` with this target's shape.
fn expect(env: &AnyEnv, run_id: u64) -> RolloutExpect {
    let spec = env.spec();
    RolloutExpect {
        run_id,
        obs_dim: spec.obs_dim(),
        act_dim: spec.action_dim(),
        steps: STEPS,
        envs: ENVS,
        discrete_actions: match spec.action_space {
            ActionSpace::Discrete { n } => Some(n),
            ActionSpace::Continuous { .. } => None,
        },
        max_episode_steps: spec.max_episode_steps,
    }
}

/// An honest batch of `steps × envs` of `env`, random actions; env 0's episode ends
/// (truncated) after step `end_at` if given.
fn collect(env: &AnyEnv, steps: usize, envs: usize, seed: u64, end_at: Option<usize>) -> Vec<u8> {
    let spec = env.spec().clone();
    let (d, w) = (spec.obs_dim(), spec.action_dim());
    let layout = RolloutLayout {
        steps,
        envs,
        obs_dim: d,
        act_dim: w,
    };
    let mut body = vec![0.0; layout.body_len()];
    let b = RolloutBatchMut::new(&mut body, &layout);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sims: Vec<AnyEnv> = (0..envs).map(|_| env.clone()).collect();
    for (e, sim) in sims.iter_mut().enumerate() {
        sim.reset(Some(seed * 31 + e as u64), &mut b.obs[e * d..(e + 1) * d]);
    }
    let (mut lengths, mut returns) = (vec![0usize; envs], vec![0f64; envs]);
    let mut count = 0;
    for t in 0..steps {
        for (e, sim) in sims.iter_mut().enumerate() {
            let i = t * envs + e;
            let act = &mut b.act[i * w..(i + 1) * w];
            match spec.action_space {
                ActionSpace::Discrete { n } => {
                    act[0] = rng.random_range(0..n) as f32;
                    b.logp[i] = -(n as f32).ln();
                }
                ActionSpace::Continuous { .. } => {
                    act.iter_mut()
                        .for_each(|a| *a = rng.random_range(-1.5..1.5));
                    b.logp[i] = -0.92 * w as f32 - rng.random_range(0.0..2.0);
                }
            }
            let next = &mut b.obs[(i + envs) * d..(i + envs + 1) * d];
            let info = sim.step(act, next).expect("a valid action");
            b.task_reward[i] = info.task_reward;
            b.reward[i] = info.task_reward;
            lengths[e] += 1;
            returns[e] += f64::from(info.task_reward);
            let forced = end_at == Some(t) && e == 0;
            if info.terminated || info.truncated || forced {
                b.terminated[i] = f32::from(u8::from(info.terminated));
                b.truncated[i] = f32::from(u8::from(info.truncated || forced));
                b.final_obs[i * d..(i + 1) * d].copy_from_slice(next);
                let rec = &mut b.episodes[count * EPISODE_RECORD..][..EPISODE_RECORD];
                rec.copy_from_slice(&[returns[e] as f32, lengths[e] as f32, returns[e] as f32]);
                (lengths[e], returns[e], count) = (0, 0.0, count + 1);
                sim.reset(Some(seed * 37 + e as u64), next);
            }
        }
    }
    let mut header = RolloutHeader::new(RUN, 1, 4, layout);
    header.episode_count = count as u32;
    header.batch_seq = seed;
    let mut bytes = Vec::new();
    encode_rollout(&header, &body, &mut bytes);
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_env_seed_is_accepted_and_the_small_one_refused() {
        let mut target = Rollout::new();
        let seeds = target.seeds();
        let (small, honest) = seeds.split_last().expect("seeds");
        for seed in honest {
            target.run(seed).expect("an honest batch");
        }
        let err = target.run(small).unwrap_err().to_string();
        assert!(err.contains("steps is 1, expected 8"), "{err}");
    }
}
