//! Where the training loop's wall time goes, phase by phase, summed over the iterations:
//! what `llpm bench scale` prints as shares of the loop, so that the serial part of an
//! iteration is visible.

use std::time::Instant;

use serde::Serialize;

/// Wall seconds of each phase of the training loop, summed over its iterations. The phases
/// follow one another on the learner's thread; collection overlaps only the learner's own
/// phases that happen while the actors hold weights (with `max_lag > 0`, the update).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseTimes {
    /// Serialising, signing and sending the weights.
    pub publish_s: f64,
    /// Waiting for the iteration's batches: the actors' collection and the transfer.
    pub collect_s: f64,
    /// Sorting and validating the batches received (`RolloutBatch::parse`).
    pub validate_s: f64,
    /// The learner's step besides PPO: the GAIfO discriminator, the terminal values and
    /// the episode statistics.
    pub reward_s: f64,
    /// PPO's samples: normalised observations, values, GAE or V-trace; and the update of
    /// the observation statistics after the epochs.
    pub advantages_s: f64,
    /// PPO's epochs of gradient steps.
    pub update_s: f64,
    /// The metrics row, the MCAP record, the progress line, a push and a checkpoint.
    pub record_s: f64,
    /// Writing and flushing the iteration's TensorBoard event.
    pub tensorboard_s: f64,
    /// The whole loop, from its first publish to its last iteration.
    pub total_s: f64,
}

impl PhaseTimes {
    /// The phases with their names, in the loop's order.
    pub fn named(&self) -> [(&'static str, f64); 8] {
        [
            ("publish", self.publish_s),
            ("collect", self.collect_s),
            ("validate", self.validate_s),
            ("reward", self.reward_s),
            ("advantages", self.advantages_s),
            ("update", self.update_s),
            ("record", self.record_s),
            ("tensorboard", self.tensorboard_s),
        ]
    }
}

/// A stopwatch that hands out the seconds since its last lap.
#[derive(Debug)]
pub struct Laps(Instant);

impl Laps {
    /// Starts timing now.
    pub fn start() -> Self {
        Self(Instant::now())
    }

    /// Seconds since the start or the last lap.
    pub fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let s = now.duration_since(self.0).as_secs_f64();
        self.0 = now;
        s
    }
}
