//! An actor builds itself from a run config and a weights message that may come from a
//! remote peer: sizes out of range, a reward model of another width, or networks of other
//! widths than the last version's are errors or handled, never a panic or an absurd
//! allocation.

use std::panic::{catch_unwind, AssertUnwindSafe};

use llpm_nn::mutation::Mutator;
use llpm_nn::{Activation, Init, Mlp, Policy, PolicyAction, TensorFile};
use llpm_proxy::{ProxyMethod, ProxyModel, ProxyReward, RewardModel, RewardShape, RewardTransform};
use llpm_sim::EnvConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Actor, ActorError, ActorsConfig};

fn policy(hidden: &[usize]) -> Policy {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let action = PolicyAction::Discrete { n: 3 };
    Policy::new(6, action, hidden, Activation::Tanh, &mut rng)
}

/// A scalar MLP proxy on `obs_dim` observations with hidden width `width`.
fn proxy(obs_dim: usize, width: usize) -> RewardModel {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let acts = [Activation::Tanh, Activation::Identity];
    let net = Mlp::with_init(
        &[obs_dim, width, 1],
        &acts,
        Init::Orthogonal { gain: 1.0 },
        &mut rng,
    );
    let model = ProxyModel::mlp(
        ProxyMethod::LlpmPaper,
        vec![0.0; obs_dim],
        vec![0.0; obs_dim],
        vec![1.0; obs_dim],
        net,
        0.0,
    );
    let transform = RewardTransform {
        shape: RewardShape::Log,
        k: 1.0,
        epsilon: 0.01,
        beta2: 0.1,
        v_clip: 100.0,
        dt_s: 0.2,
    };
    RewardModel::Proxy(ProxyReward { model, transform })
}

fn acrobot() -> EnvConfig {
    EnvConfig::named("acrobot").unwrap()
}

fn build(envs: usize, steps: usize, reward: RewardModel) -> Result<Actor, ActorError> {
    Actor::new(1, &acrobot(), envs, steps, 3, policy(&[16]), reward)
}

fn collect(actor: &mut Actor) {
    let mut body = vec![0.0; actor.layout().body_len()];
    actor.collect(1, 0, &mut body).unwrap();
}

#[test]
fn absurd_sizes_are_errors_before_anything_is_allocated() {
    for (envs, steps, needle) in [
        (1 << 62, 10, "envs_per_actor = 4611686018427387904"),
        (0, 10, "envs_per_actor = 0"),
        (4, usize::MAX, "steps_per_env = 18446744073709551615"),
        (4096, 1_000_000, "a rollout body of"),
    ] {
        let result = catch_unwind(|| build(envs, steps, RewardModel::Task).map(|_| ()));
        let err = result.expect("no panic").unwrap_err().to_string();
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn a_reward_model_of_another_width_than_the_env_is_an_error() {
    let err = build(2, 5, proxy(3, 8)).unwrap_err();
    assert!(
        matches!(
            err,
            ActorError::RewardShape {
                reward_obs: 3,
                env_obs: 6
            }
        ),
        "{err}"
    );
    let mut actor = build(2, 5, proxy(6, 8)).unwrap();
    let err = actor.set_weights(policy(&[16]), proxy(4, 8)).unwrap_err();
    assert!(
        err.to_string()
            .contains("takes 4 observations, the env has 6"),
        "{err}"
    );
    // The actor is left as it was and still collects.
    collect(&mut actor);
}

#[test]
fn new_weights_of_other_widths_get_new_buffers() {
    let mut actor = build(2, 5, proxy(6, 8)).unwrap();
    collect(&mut actor);
    actor.set_weights(policy(&[32, 8]), proxy(6, 24)).unwrap();
    collect(&mut actor);
    actor.set_weights(policy(&[16]), RewardModel::Task).unwrap();
    collect(&mut actor);
}

#[test]
fn networks_whose_buffers_would_be_huge_are_refused() {
    let wide = proxy(6, llpm_nn::MAX_LAYER_WIDTH);
    let err = build(64, 1000, wide).unwrap_err();
    assert!(
        matches!(
            err,
            ActorError::TooLarge {
                what: "reward model",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn mutated_actors_tables_validate_or_build_without_panics() {
    let mut m = Mutator::new(61);
    let mut built = 0;
    for case in 0..300 {
        let mut config = ActorsConfig::default();
        let text = m.text(&config.steps_per_env.to_string());
        let value: usize = text.parse().unwrap_or(m.rng().random_range(0..3));
        match case % 3 {
            0 => config.envs_per_actor = value,
            1 => config.steps_per_env = value,
            _ => config.actors = value,
        }
        if config.validate().is_err() {
            continue;
        }
        let result = catch_unwind(AssertUnwindSafe(|| {
            build(
                config.envs_per_actor,
                config.steps_per_env,
                RewardModel::Task,
            )
            .map(|_| ())
        }));
        assert!(result.is_ok(), "case {case}: {config:?} panicked");
        built += 1;
    }
    assert!(built > 10, "{built}");
    // Weights messages: whatever `Policy::read_from` and `RewardModel::read_from` accept,
    // `set_weights` takes or refuses, and the actor collects.
    let mut actor = build(2, 4, RewardModel::Task).unwrap();
    let mut file = TensorFile::new();
    proxy(6, 8).write_to(&mut file).unwrap();
    policy(&[16]).write_to(&mut file).unwrap();
    for case in 0..300 {
        let mutated = m.tensor_file(&file);
        let result = catch_unwind(AssertUnwindSafe(|| {
            let (Ok(p), Ok(r)) = (
                Policy::read_from(&mutated),
                RewardModel::read_from(&mutated),
            ) else {
                return;
            };
            if actor.set_weights(p, r).is_ok() {
                collect(&mut actor);
            }
        }));
        assert!(result.is_ok(), "weights case {case} panicked");
    }
}
