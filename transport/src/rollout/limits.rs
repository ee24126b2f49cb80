//! The limits a received rollout must keep: header sizes, checked before anything is allocated
//! or sliced, and value bounds, checked in one pass over the body by [`RolloutBatch::parse`].
//!
//! The size limits hold any run llpm can train with room to spare (a default Walker batch,
//! 256 steps × 4 envs, is 197 kB; 2048 steps × 64 envs would be 26 MB); the value bounds are orders of magnitude beyond
//! anything an honest actor writes: observations are angles, positions and velocities
//! clipped at ±10 to ±9π (Hopper and Walker clip velocities at ±10), task rewards lie in
//! `[−1, 1]`, proxy and GAIfO rewards within a few hundred (V clamped to `[0, v_clip]`, the
//! ascent penalty capped at `β2`, GAIfO logits clipped). They are tight enough that no sum
//! or square PPO forms of them (GAE over `T` steps, advantage normalisation, running
//! observation statistics) leaves the `f32` range.
//!
//! [`RolloutBatch::parse`]: super::RolloutBatch::parse

/// Most steps per env (`T`) a header may declare.
pub const MAX_STEPS: usize = 1 << 20;
/// Most envs (`E`) a header may declare.
pub const MAX_ENVS: usize = 1 << 16;
/// Widest observation a header may declare.
pub const MAX_OBS_DIM: usize = 1 << 12;
/// Widest action a header may declare.
pub const MAX_ACT_DIM: usize = 1 << 12;
/// Largest body a receiver accepts, in bytes: 256 MiB.
pub const MAX_BODY_BYTES: usize = 256 << 20;

/// Bound on `|x|` for every observation and final observation.
pub const OBS_BOUND: f32 = 1e9;
/// Bound on `|a|` for every continuous action (the policy's unclipped Gaussian sample).
pub const ACT_BOUND: f32 = 1e9;
/// Bound on `|r|` for every reward and task reward.
pub const REWARD_BOUND: f32 = 1e9;
/// Least behaviour log-probability accepted.
pub const LOGP_MIN: f32 = -1e6;
/// Greatest behaviour log-probability accepted (a density can exceed 1; a probability
/// cannot, so discrete batches stay at or below 0 in practice).
pub const LOGP_MAX: f32 = 1e3;
/// Bound on `|R|` for an episode record's task return and reward return.
pub const RETURN_BOUND: f32 = 1e15;
