//! [`Counters`]: what the transport received, accepted and refused, for metrics and logs.

/// Counts of the transport, for metrics and logs (cumulative over a run, across resumes).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    /// Batches received (local and remote).
    pub received: u64,
    /// Batches that went into a PPO update.
    pub accepted: u64,
    /// Of those, from remote actors.
    pub accepted_remote: u64,
    /// Of those, collected with an older policy version (only with `max_lag > 0`).
    #[serde(default)]
    pub accepted_lagged: u64,
    /// Batches that failed validation (malformed, another run, duplicate, future version).
    pub rejected: u64,
    /// Batches older than the accepted version window (surplus of a previous version).
    pub stale: u64,
    /// Batches missing from an actor's sequence numbers (sent but never received); the
    /// transport never drops a rollout, so anything but 0 is a bug or a killed sender.
    #[serde(default)]
    pub lost: u64,
    /// Extra collection requests (after an actor died or batches stopped coming).
    pub requests: u64,
    /// Actor processes restarted.
    pub restarts: u64,
    /// Local actor slots retired (their processes kept dying without delivering a batch).
    #[serde(default)]
    pub retired: u64,
    /// Wall seconds the learner spent waiting for batches.
    #[serde(default)]
    pub wait_s: f64,
    /// CPU seconds the learner process used meanwhile (all its threads).
    #[serde(default)]
    pub wait_cpu_s: f64,
}

impl Counters {
    /// The fraction of the batches the actors collected that went into an update: accepted
    /// over received plus lost (NaN before any batch). Batches received but not yet used
    /// count as unused.
    pub fn used_fraction(&self) -> f64 {
        let collected = self.received.saturating_add(self.lost);
        if collected == 0 {
            f64::NAN
        } else {
            self.accepted as f64 / collected as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Counters {
        Counters {
            received: 12,
            accepted: 10,
            accepted_remote: 4,
            accepted_lagged: 2,
            rejected: 1,
            stale: 1,
            lost: 5,
            requests: 3,
            restarts: 1,
            retired: 1,
            wait_s: 0.25,
            wait_cpu_s: 0.125,
        }
    }

    #[test]
    fn the_used_fraction_counts_lost_batches_as_collected() {
        assert_eq!(sample().used_fraction(), 10.0 / 17.0);
        assert!(Counters::default().used_fraction().is_nan());
    }

    #[test]
    fn counters_round_trip_through_json() {
        let json = serde_json::to_string(&sample()).unwrap();
        assert_eq!(serde_json::from_str::<Counters>(&json).unwrap(), sample());
    }

    /// A checkpoint written before `accepted_lagged`, `lost`, `retired` and the wait figures existed
    /// still resumes: those read as 0; the counters it had keep their values.
    #[test]
    fn counters_of_an_older_run_read_the_newer_fields_as_zero() {
        let old = r#"{"received": 12, "accepted": 10, "accepted_remote": 4, "rejected": 1,
                      "stale": 1, "requests": 3, "restarts": 1}"#;
        let got: Counters = serde_json::from_str(old).unwrap();
        let want = Counters {
            accepted_lagged: 0,
            lost: 0,
            retired: 0,
            wait_s: 0.0,
            wait_cpu_s: 0.0,
            ..sample()
        };
        assert_eq!(got, want);
        // The original counters are required: a record without one is refused, naming it.
        let err = serde_json::from_str::<Counters>(r#"{"received": 1}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("accepted"), "{err}");
    }
}
