//! GAIfO: a discriminator `D(s, s') = σ(z(s, s'))` trained to tell expert transitions
//! (label 1) from the learner's (label 0), and the reward `−log(1 − D) = softplus(z)`,
//! optionally normalised by its running statistics on the learner's transitions.
//!
//! A file a concept: `reward.rs` ([`GaifoReward`], the inference half an actor needs),
//! `discriminator.rs` ([`Discriminator`]: its minibatch updates and the reward's running
//! statistics), `state.rs` (its training state in a checkpoint) and `penalty.rs` (the
//! gradient penalty).

mod discriminator;
mod penalty;
mod reward;
mod state;
#[cfg(test)]
mod tests;

pub use discriminator::{Discriminator, GaifoStats, REWARD_NORM_EPSILON};
pub use penalty::PENALTY_STEP;
pub use reward::{GaifoReward, GaifoScratch, LOGIT_CLIP};
