//! [`IntakeError`]: why the learner could not get its batches or publish its weights.

use std::time::Duration;

use llpm_transport::{TransportError, WireError};

/// The learner was asked to stop (SIGINT/SIGTERM).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted by a termination signal")]
pub struct Interrupted;

/// Why the intake failed.
#[derive(Debug, thiserror::Error)]
pub enum IntakeError {
    /// SIGINT or SIGTERM reached the process.
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    /// No actor delivered a batch in time after the start.
    #[error("no actor delivered a rollout within {timeout:?} of the start (transport.start_timeout_s); see the actors' log lines above")]
    NoStart {
        /// The wait.
        timeout: Duration,
    },
    /// Batches stopped coming although the actors were asked again.
    #[error("no rollout arrived for {stalls} × transport.stall_timeout_s ({timeout:?}) although the actors were asked again each time: they are alive but stuck, or the remote actors left")]
    Stalled {
        /// Repeated requests without a batch.
        stalls: u32,
        /// `stall_timeout_s`.
        timeout: Duration,
    },
    /// A held batch failed validation when handed to the update (it had passed on receipt).
    #[error("a held rollout batch failed validation")]
    Held(#[source] WireError),
    /// A medium failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The local actors could not be kept running (the run cannot go on without them).
    #[error(transparent)]
    LocalActors(Box<dyn std::error::Error + Send + Sync>),
    /// A part of the weights message could not be made.
    #[error(transparent)]
    Weights(#[from] WeightsPartError),
}

/// Why a part of a weights message could not be made: the policy or reward model would not
/// read back as an actor reads it, so it is never published.
#[derive(Debug, thiserror::Error)]
pub enum WeightsPartError {
    /// The policy does not serialise.
    #[error("serialising the policy")]
    PolicyWrite(#[source] llpm_nn::TensorFileError),
    /// The policy does not read back as an actor reads it.
    #[error("the PPO update left a policy that no actor would accept (not published; the last checkpoint holds the last good one)")]
    Policy(#[source] llpm_nn::TensorFileError),
    /// The reward model does not serialise.
    #[error("serialising the reward model")]
    RewardWrite(#[source] llpm_proxy::ProxyError),
    /// The reward model's bytes do not read back as a safetensors file.
    #[error("the updated reward model")]
    RewardFile(#[source] llpm_nn::TensorFileError),
    /// The reward model does not read back.
    #[error("the update left a reward model that no actor would accept (not published)")]
    Reward(#[source] llpm_proxy::ProxyError),
}
