//! How the learner sizes what it holds of its actors' rollouts: the remote rollout queue, the
//! batches one read may leave waiting and each sender's share of them, and a run's batch
//! layout.

use llpm_nn::Policy;
use llpm_transport::net::InboxCapacity;
use llpm_transport::rollout::ROLLOUT_HEADER_BYTES;
use llpm_transport::RolloutLayout;

use crate::config::RunConfig;

/// How many batches one read of the sources may leave waiting (with `take = "all"` at least
/// an iteration's cap): every actor's batches of the versions admission still accepts and
/// one more (`max_lag + 2` per batch an iteration takes), so that all an actor sent is seen
/// before any of it goes stale; at most as many as the remote rollout queue holds, so that a
/// remote flood costs at most about twice that queue's memory. Each sender keeps at most an
/// iteration's batches waiting (its newest; see [`Waiting`]).
pub(super) fn waiting_limit(config: &RunConfig) -> usize {
    let batches = config.actors.batches_per_iteration();
    let lag = usize::try_from(config.actors.max_lag).unwrap_or(usize::MAX);
    batches
        .saturating_mul(lag.saturating_add(2))
        .min(remote_rollout_messages(config))
}

/// The queue of remote rollouts: messages of exactly the run's batch size, four per batch
/// an iteration takes (and at least 64), so that a flood, or a fleet far larger than the run
/// needs, costs a bounded amount of memory while the learner is busy with an update.
pub(super) fn remote_rollout_capacity(config: &RunConfig, policy: &Policy) -> InboxCapacity {
    let body_bytes = batch_layout(config, policy).body_len().saturating_mul(4);
    InboxCapacity::Bounded {
        messages: remote_rollout_messages(config),
        message_bytes: ROLLOUT_HEADER_BYTES.saturating_add(body_bytes),
    }
}

/// How many admissible batches of one sender may wait (its newest): an iteration's batches,
/// and with `take = "all"` also all one actor sends per version (`max_lag + 1`), which such
/// an iteration trains on.
pub(super) fn waiting_per_sender(actors: &llpm_actors::ActorsConfig) -> usize {
    let batches = actors.batches_per_iteration();
    match actors.take {
        llpm_actors::Take::Fixed => batches,
        llpm_actors::Take::All => {
            let lag = usize::try_from(actors.max_lag).unwrap_or(usize::MAX);
            batches.max(lag.saturating_add(1))
        }
    }
}

/// Messages the remote rollout queue holds: four per batch an iteration takes, at least 64.
fn remote_rollout_messages(config: &RunConfig) -> usize {
    config
        .actors
        .batches_per_iteration()
        .saturating_mul(4)
        .max(64)
}

/// The batch layout of `config`'s actors for a policy of `policy`'s widths.
pub(super) fn batch_layout(config: &RunConfig, policy: &Policy) -> RolloutLayout {
    RolloutLayout {
        steps: config.actors.steps_per_env,
        envs: config.actors.envs_per_actor,
        obs_dim: policy.obs_dim(),
        act_dim: policy.action.wire_dim(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn car_policy() -> Policy {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        Policy::new(
            4,
            llpm_nn::PolicyAction::Continuous { act_dim: 2 },
            &[8],
            llpm_nn::Activation::Tanh,
            &mut rng,
        )
    }

    #[test]
    fn the_remote_rollout_queue_holds_four_batches_an_iteration_takes_and_at_least_64() {
        let policy = car_policy();
        let mut config = RunConfig::default();
        let layout = batch_layout(&config, &policy);
        assert_eq!((layout.obs_dim, layout.act_dim), (4, 2));
        assert_eq!(layout.steps, config.actors.steps_per_env);
        let InboxCapacity::Bounded {
            messages,
            message_bytes,
        } = remote_rollout_capacity(&config, &policy)
        else {
            panic!("the remote queue is bounded");
        };
        assert_eq!(
            messages,
            (4 * config.actors.batches_per_iteration()).max(64)
        );
        assert_eq!(message_bytes, ROLLOUT_HEADER_BYTES + 4 * layout.body_len());
        config.actors.actors = 40;
        let InboxCapacity::Bounded { messages, .. } = remote_rollout_capacity(&config, &policy)
        else {
            panic!("the remote queue is bounded");
        };
        assert_eq!(messages, 4 * config.actors.batches_per_iteration());
        assert!(messages > 64, "{messages}");
    }

    #[test]
    fn waiting_holds_what_an_iteration_can_train_on_and_what_the_lag_window_spans() {
        let mut config = RunConfig::default();
        config.actors.actors = 3;
        config.actors.max_lag = 4;
        // Fixed: three batches an iteration, of any senders; up to 6 per batch wait.
        assert_eq!(waiting_per_sender(&config.actors), 3);
        assert_eq!(waiting_limit(&config), 18);
        // All: an iteration trains on every batch of the window, 5 per version of one actor.
        config.actors.take = llpm_actors::Take::All;
        assert_eq!(waiting_per_sender(&config.actors), 5);
        config.actors.max_lag = u64::MAX;
        assert_eq!(waiting_per_sender(&config.actors), usize::MAX);
        assert_eq!(
            waiting_limit(&config),
            64,
            "no more than the remote queue holds"
        );
    }
}
