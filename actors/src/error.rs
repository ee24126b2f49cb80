//! [`ActorLoopError`]: what ends an actor's loop with an error. Each message names the actor,
//! the run or the part of the weights message at fault.

use std::path::PathBuf;
use std::time::Duration;

use llpm_nn::TensorFileError;
use llpm_proxy::ProxyError;
use llpm_transport::record::RecordError;
use llpm_transport::{SendError, TransportError, WireError};

use crate::{ActorError, ActorsConfigError};

/// Why an actor's loop ([`run_actor`](crate::run_actor)) ended with an error.
#[derive(Debug, thiserror::Error)]
pub enum ActorLoopError {
    /// No weights came within the wait for the first ones.
    #[error(
        "actor {id}: no weights from the learner of run {run_id:016x} within {wait:?}{}",
        link_note(.link.as_deref())
    )]
    NoWeights {
        /// The actor.
        id: u32,
        /// The run it waited for.
        run_id: u64,
        /// How long it waited.
        wait: Duration,
        /// Over a network: whether a peer was reached (`connected to 1 Zenoh peer`, or the
        /// last failed attempt).
        link: Option<String>,
    },
    /// The run config of a weights message does not parse.
    #[error("weights message: the run config does not parse")]
    ConfigSyntax(#[source] toml::de::Error),
    /// A table of the run config of a weights message is out of range.
    #[error("weights message: the run config is invalid: [env]")]
    EnvConfig(#[source] llpm_sim::ConfigError),
    /// The `[actors]` table of a weights message is out of range.
    #[error("weights message: the run config is invalid")]
    ActorsConfig(#[source] ActorsConfigError),
    /// The policy part of a weights message is unusable.
    #[error("weights message: bad policy")]
    Policy(#[source] TensorFileError),
    /// The reward-model part of a weights message is not a safetensors file.
    #[error("weights message: bad reward model")]
    RewardFile(#[source] TensorFileError),
    /// The reward-model part of a weights message is not a reward model.
    #[error("weights message: bad reward model")]
    Reward(#[source] ProxyError),
    /// The actor could not be built from the run config and models.
    #[error("actor {id}: building from the run config")]
    Build {
        /// The actor.
        id: u32,
        /// Why.
        #[source]
        source: ActorError,
    },
    /// New weights do not fit the actor built from the first ones.
    #[error("actor {id}: the new weights do not fit")]
    Weights {
        /// The actor.
        id: u32,
        /// Why.
        #[source]
        source: ActorError,
    },
    /// A weights message failed validation after its header was taken.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The medium failed while waiting or draining.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The rollout writer could not be opened (the learner's service is not there).
    #[error("actor {id}: reaching the learner")]
    OpenWriter {
        /// The actor.
        id: u32,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Collecting or sending a batch failed.
    #[error("actor {id}: {source}")]
    Send {
        /// The actor.
        id: u32,
        /// Why.
        #[source]
        source: SendError<ActorError>,
    },
    /// The log directory could not be made.
    #[error("creating the log directory {path:?}")]
    LogDir {
        /// The directory.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The actor's MCAP log failed.
    #[error(transparent)]
    Log(#[from] RecordError),
}

/// `; <link>` and what a peer that sends nothing may mean, for [`ActorLoopError::NoWeights`].
fn link_note(link: Option<&str>) -> String {
    match link {
        None => String::new(),
        Some(link) if link.starts_with("connected") => format!(
            "; {link}, which sent none: not this run's learner, or its access control does not \
             let this certificate's role receive weights"
        ),
        Some(link) => format!("; {link}"),
    }
}
