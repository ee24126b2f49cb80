//! [`IntakeConfig`]: what the learner's intake needs of the run's `[actors]` and
//! `[transport]` tables, resolved by the caller (the learner crate never reads a run config).

use llpm_transport::schedule::Take;
use llpm_transport::RolloutLayout;

/// How the intake is sized and timed.
#[derive(Debug, Clone, PartialEq)]
pub struct IntakeConfig {
    /// Batches an iteration takes (`[actors] actors`; with `take = "all"`, at least these).
    pub batches_per_iteration: usize,
    /// Accept batches up to this many policy versions old (`[actors] max_lag`).
    pub max_lag: u64,
    /// Which batches an iteration trains on (`[actors] take`).
    pub take: Take,
    /// With `take = "all"`: the longest wait (s) for the live actors once an iteration has
    /// `batches_per_iteration` (`[actors] elastic_wait_s`).
    pub elastic_wait_s: f64,
    /// The shape of every batch of the run.
    pub layout: RolloutLayout,
    /// Per observation entry, the `(low, high)` range of the env's observations: a batch
    /// with an observation (or final observation) outside is refused. Empty: only the
    /// transport's own bounds.
    pub obs_range: Vec<(f32, f32)>,
    /// Local actor slots started (retired slots are made up by the living).
    pub local_slots: usize,
    /// Seconds without an accepted batch before the actors are asked again
    /// (`[transport] stall_timeout_s`).
    pub stall_timeout_s: f64,
    /// Seconds the actors may take to deliver the first batch (`[transport] start_timeout_s`).
    pub start_timeout_s: f64,
}

impl Default for IntakeConfig {
    /// The intake of a default run: 2 actors of 4 envs × 256 steps of a 4 → 2 policy.
    fn default() -> Self {
        Self {
            batches_per_iteration: 2,
            max_lag: 0,
            take: Take::Fixed,
            elastic_wait_s: 0.5,
            layout: RolloutLayout {
                steps: 256,
                envs: 4,
                obs_dim: 4,
                act_dim: 2,
            },
            obs_range: Vec::new(),
            local_slots: 2,
            stall_timeout_s: 30.0,
            start_timeout_s: 120.0,
        }
    }
}
