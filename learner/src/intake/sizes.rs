//! How the learner sizes what it holds of its actors' rollouts: the remote rollout queue, the
//! batches one read may leave waiting and each sender's share of them.

use llpm_transport::net::InboxCapacity;
use llpm_transport::rollout::ROLLOUT_HEADER_BYTES;
use llpm_transport::schedule::Take;

use super::config::IntakeConfig;
use super::waiting::Shares;

/// How many batches one read of the sources may leave waiting (with `take = "all"` at least
/// an iteration's cap): every actor's batches of the versions admission still accepts and
/// one more (`max_lag + 2` per batch an iteration takes), so that all an actor sent is seen
/// before any of it goes stale; at most as many as the remote rollout queue holds, so that a
/// remote flood costs at most about twice that queue's memory. Each sender keeps at most an
/// iteration's batches waiting (its newest; see [`Waiting`](super::waiting::Waiting)).
pub(super) fn waiting_limit(config: &IntakeConfig) -> usize {
    let lag = usize::try_from(config.max_lag).unwrap_or(usize::MAX);
    config
        .batches_per_iteration
        .saturating_mul(lag.saturating_add(2))
        .min(remote_rollout_messages(config))
}

/// The queue of remote rollouts: messages of exactly the run's batch size, four per batch
/// an iteration takes (and at least 64), so that a flood, or a fleet far larger than the run
/// needs, costs a bounded amount of memory while the learner is busy with an update.
pub fn remote_rollout_capacity(config: &IntakeConfig) -> InboxCapacity {
    let body_bytes = config.layout.body_len().saturating_mul(4);
    InboxCapacity::Bounded {
        messages: remote_rollout_messages(config),
        message_bytes: ROLLOUT_HEADER_BYTES.saturating_add(body_bytes),
    }
}

/// How many admissible batches of one sender may wait (its newest): an iteration's batches,
/// and with `take = "all"` also all one actor sends within the lag window (`max_lag + 1` per
/// version, `max_lag + 1` versions), which such an iteration trains on. (Only one version's
/// worth, `max_lag + 1`, pushed 12–15% of a 2 local + 3 remote fleet's batches out as stale.)
pub(super) fn waiting_per_sender(config: &IntakeConfig) -> usize {
    let batches = config.batches_per_iteration;
    match config.take {
        Take::Fixed => batches,
        Take::All => {
            let per_version = usize::try_from(config.max_lag)
                .unwrap_or(usize::MAX)
                .saturating_add(1);
            batches.max(per_version.saturating_mul(per_version))
        }
    }
}

/// What an iteration may take of one sender (as many as may wait of it) and of the remote
/// senders it never trained on before, together: half the batches an iteration needs
/// (at least 1), so that made-up sender ids cannot fill one; and the room their batches may
/// take while they wait: half of what one read may leave waiting.
pub(super) fn shares(config: &IntakeConfig) -> Shares {
    Shares {
        per_sender: waiting_per_sender(config),
        newcomers: config.batches_per_iteration.div_ceil(2).max(1),
        newcomers_waiting: (waiting_limit(config) / 2).max(waiting_per_sender(config)),
    }
}

/// Messages the remote rollout queue holds: four per batch an iteration takes, at least 64.
fn remote_rollout_messages(config: &IntakeConfig) -> usize {
    config.batches_per_iteration.saturating_mul(4).max(64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_remote_rollout_queue_holds_four_batches_an_iteration_takes_and_at_least_64() {
        let mut config = IntakeConfig::default();
        let layout = config.layout;
        let InboxCapacity::Bounded {
            messages,
            message_bytes,
        } = remote_rollout_capacity(&config)
        else {
            panic!("the remote queue is bounded");
        };
        assert_eq!(messages, (4 * config.batches_per_iteration).max(64));
        assert_eq!(message_bytes, ROLLOUT_HEADER_BYTES + 4 * layout.body_len());
        config.batches_per_iteration = 40;
        let InboxCapacity::Bounded { messages, .. } = remote_rollout_capacity(&config) else {
            panic!("the remote queue is bounded");
        };
        assert_eq!(messages, 4 * config.batches_per_iteration);
        assert!(messages > 64, "{messages}");
    }

    #[test]
    fn waiting_holds_what_an_iteration_can_train_on_and_what_the_lag_window_spans() {
        let mut config = IntakeConfig {
            batches_per_iteration: 3,
            max_lag: 4,
            ..IntakeConfig::default()
        };
        // Fixed: three batches an iteration, of any senders; up to 6 per batch wait.
        assert_eq!(waiting_per_sender(&config), 3);
        assert_eq!(
            shares(&config),
            Shares {
                per_sender: 3,
                newcomers: 2,
                newcomers_waiting: 9
            }
        );
        assert_eq!(waiting_limit(&config), 18);
        // All: an iteration trains on every batch of the window, 5 per version of one actor
        // over 5 versions.
        config.take = Take::All;
        assert_eq!(waiting_per_sender(&config), 25);
        config.max_lag = u64::MAX;
        assert_eq!(waiting_per_sender(&config), usize::MAX);
        assert_eq!(
            waiting_limit(&config),
            64,
            "no more than the remote queue holds"
        );
    }
}
