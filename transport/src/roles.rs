//! The transport's roles as traits, so that an actor's loop and the learner's collection loop
//! are written once and the medium is chosen once.
//!
//! # Roles
//!
//! | role | who holds it | iceoryx2 ([`crate::shm`]) | Zenoh ([`crate::net`]) | in-process ([`crate::inproc`]) |
//! | --- | --- | --- | --- | --- |
//! | [`RolloutWriter`] | an actor | [`RolloutSender`](crate::shm::RolloutSender) | [`NetRolloutWriter`](crate::net::NetRolloutWriter) | [`InProcRolloutWriter`](crate::inproc::InProcRolloutWriter) |
//! | [`RolloutSource`] | the learner | [`RolloutReceiver`](crate::shm::RolloutReceiver) | [`NetRolloutSource`](crate::net::NetRolloutSource) | [`InProcRolloutSource`](crate::inproc::InProcRolloutSource) |
//! | [`WeightsSink`] | the learner | [`WeightsSender`](crate::shm::WeightsSender) | [`WeightsPublisher`](crate::net::WeightsPublisher) | [`InProcWeightsSink`](crate::inproc::InProcWeightsSink) |
//! | [`WeightsSource`] | an actor | [`WeightsReceiver`](crate::shm::WeightsReceiver) | [`NetWeightsSource`](crate::net::NetWeightsSource) | [`InProcWeightsSource`](crate::inproc::InProcWeightsSource) |
//!
//! Every medium carries the same bytes and keeps the same promises: a writer blocks rather than
//! drop a rollout when the learner falls behind, and a weights source created after a message
//! was published still gets that last message (iceoryx2: history 1; Zenoh: the learner's
//! queryable, asked by the source itself; in-process: the sink keeps it). Validation (run id,
//! dimensions, checksum) is the caller's: sources hand over what arrived, decoded as far as the
//! medium needs.
//!
//! Where the media differ: only an in-process end (or a Zenoh source whose session closed) sees
//! its peer go ([`TransportError::Closed`]); iceoryx2 and Zenoh ends outlive their peers. The
//! iceoryx2 weights subscriber keeps the 4 newest messages; the Zenoh queues are bounded by
//! their owner ([`crate::net::InboxCapacity`]: rollouts beyond the bound are dropped as they
//! arrive, weights drop the oldest waiting) and the in-process queues are unbounded.
//!
//! # Examples
//!
//! An actor's send and the learner's receive, written once and run in-process:
//!
//! ```
//! use std::time::Duration;
//! use llpm_transport::inproc::rollout_channel;
//! use llpm_transport::roles::{Incoming, RolloutSource, RolloutWriter};
//! use llpm_transport::{RolloutHeader, RolloutLayout};
//!
//! fn send_one(writer: &mut impl RolloutWriter, layout: RolloutLayout) {
//!     writer
//!         .send_with(|body| {
//!             body.fill(0.5);
//!             Ok::<_, std::convert::Infallible>(RolloutHeader::new(1, 0, 0, layout))
//!         })
//!         .expect("send");
//! }
//!
//! fn next(source: &mut impl RolloutSource) -> Incoming {
//!     loop {
//!         match source.try_next().expect("receive") {
//!             Some(incoming) => return incoming,
//!             None => source.wait(Duration::from_millis(200)).expect("wait"),
//!         }
//!     }
//! }
//!
//! let layout = RolloutLayout { steps: 2, envs: 1, obs_dim: 3, act_dim: 1 };
//! let (mut writer, mut source) = rollout_channel(layout);
//! send_one(&mut writer, layout);
//! let Incoming::Batch(batch) = next(&mut source) else { panic!("undecodable") };
//! assert_eq!(batch.body().len(), layout.body_len());
//! assert!(!source.remote());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The concrete types keep their own methods (`receive`, `publish`, `drain` with a header
//! reference, ...). Where a type has a method of a role's name, which of the two a call
//! resolves to depends on how the value is borrowed: code that means the role is generic over
//! it, or names it (`RolloutSource::wait(&mut rx, t)`).
//!
//! [`RolloutWriter`] is generic over the writer's error, so it is used as a bound
//! (`fn run(writer: &mut impl RolloutWriter)`); the other three also work as `dyn` objects.

use std::time::Duration;

#[cfg(feature = "shm")]
use crate::shm::RolloutSample;
use crate::{RolloutHeader, SendError, TransportError, WeightsHeader, WireError};

/// An actor's outlet for rollout batches.
pub trait RolloutWriter {
    /// Hands `write` a body of the layout's size (the writer's), lets it fill every value and
    /// return the header, then sends header and body. Blocks while the receiver is full
    /// (iceoryx2) or the link is congested (Zenoh), never dropping the batch.
    ///
    /// The body starts zeroed on iceoryx2 and in-process; on Zenoh it holds the previous
    /// batch's values, so `write` must write every value the receiver reads.
    ///
    /// # Errors
    /// [`SendError::Write`] with `write`'s error (nothing is sent), or
    /// [`SendError::Transport`].
    fn send_with<E>(
        &mut self,
        write: impl FnOnce(&mut [f32]) -> Result<RolloutHeader, E>,
    ) -> Result<(), SendError<E>>;
}

/// A batch the learner holds through its update: in shared memory (read in place, released
/// on drop) or owned.
#[derive(Debug)]
pub enum HeldBatch {
    /// An iceoryx2 sample, read in place.
    #[cfg(feature = "shm")]
    Shm(RolloutSample),
    /// A batch decoded from Zenoh, or handed over in-process.
    Owned {
        /// The header.
        header: RolloutHeader,
        /// The body, `header.layout().body_len()` values if the sender was honest.
        body: Vec<f32>,
    },
}

impl HeldBatch {
    /// The header (a copy: it is 64 bytes).
    pub fn header(&self) -> RolloutHeader {
        match self {
            #[cfg(feature = "shm")]
            HeldBatch::Shm(sample) => *sample.user_header(),
            HeldBatch::Owned { header, .. } => *header,
        }
    }

    /// The body, not validated (see [`crate::RolloutBatch::parse`]).
    pub fn body(&self) -> &[f32] {
        match self {
            #[cfg(feature = "shm")]
            HeldBatch::Shm(sample) => sample.payload(),
            HeldBatch::Owned { body, .. } => body,
        }
    }
}

/// What a [`RolloutSource`] hands over.
#[derive(Debug)]
pub enum Incoming {
    /// A batch, not validated yet: the learner validates it.
    Batch(HeldBatch),
    /// A batch that came on a key naming its sender (Zenoh: `llpm/<run>/rollouts/<ID>`,
    /// which access control binds to the certificate `llpm-actor-<ID>`), not validated yet:
    /// the learner refuses it unless its header's `actor_id` is `key_actor` (`None`: the
    /// key's last chunk is not an id).
    Keyed {
        /// The actor id in the key.
        key_actor: Option<u32>,
        /// The batch.
        held: HeldBatch,
    },
    /// A message that could not even be decoded into a header and a body (Zenoh).
    Undecodable(WireError),
}

/// Where the learner's batches come from.
pub trait RolloutSource {
    /// Whether the batches crossed the network (for counts and logs).
    fn remote(&self) -> bool;

    /// The next message, if one is waiting (never blocks).
    ///
    /// # Errors
    /// [`TransportError`] if the medium failed, or [`TransportError::Closed`] once every
    /// in-process writer is gone and nothing is left to read.
    fn try_next(&mut self) -> Result<Option<Incoming>, TransportError>;

    /// Sleeps until a message may have arrived or `timeout` passed (no busy loop).
    ///
    /// `&mut self`: a channel-backed source keeps the message its wait took for the next
    /// [`Self::try_next`].
    ///
    /// # Errors
    /// As [`Self::try_next`].
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError>;

    /// Messages this source dropped unread so far, its queue being full or a message too
    /// long (only bounded Zenoh sources drop).
    fn dropped(&self) -> u64 {
        0
    }
}

/// The learner's outlet for weights messages.
pub trait WeightsSink {
    /// Publishes one message: `header` (from [`WeightsHeader::new`] over `parts`) and the three
    /// parts (config, policy, reward model), and wakes the actors.
    ///
    /// # Errors
    /// [`TransportError`] if the message cannot be sent.
    fn publish(&mut self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), TransportError>;

    /// Lets subscribers that appeared since the last publish get the last message: iceoryx2
    /// needs it called while the learner waits; elsewhere it does nothing.
    fn update_connections(&self) {}
}

/// One message as [`WeightsSource::drain`] hands it over: header and body (config, policy,
/// reward model), or why its header could not be read.
pub type DrainedWeights<'a> = Result<(WeightsHeader, &'a [u8]), WireError>;

/// An actor's inlet for weights messages.
pub trait WeightsSource {
    /// Hands every waiting message, oldest first, to `visit`: `Ok((header, body))`, or `Err`
    /// with the decode error for a message whose header could not be read (Zenoh). Returns how
    /// many messages there were. Validation (run id, checksum) is the caller's.
    ///
    /// # Errors
    /// [`TransportError`] if receiving failed, or [`TransportError::Closed`] once the
    /// in-process sink is gone and nothing is left to read.
    fn drain(&mut self, visit: &mut dyn FnMut(DrainedWeights<'_>))
        -> Result<usize, TransportError>;

    /// Sleeps until a message may have arrived or `timeout` passed. The Zenoh source also asks
    /// the learner's queryable for the latest weights: until the first message, and when
    /// nothing came for 1 s (at most once a second), so that late joiners and lost puts are
    /// handled inside the medium.
    ///
    /// # Errors
    /// As [`Self::drain`].
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError>;

    /// Messages this source dropped unread so far (only bounded Zenoh sources drop: the
    /// oldest waiting when full, or one too long).
    fn dropped(&self) -> u64 {
        0
    }

    /// For a source over a network, whether it reached a peer (see
    /// [`NetSession::link_status`](crate::net::NetSession::link_status)); `None` for local ones.
    fn link_status(&self) -> Option<String> {
        None
    }
}

impl<S: RolloutSource + ?Sized> RolloutSource for Box<S> {
    fn remote(&self) -> bool {
        (**self).remote()
    }
    fn try_next(&mut self) -> Result<Option<Incoming>, TransportError> {
        (**self).try_next()
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        (**self).wait(timeout)
    }
    fn dropped(&self) -> u64 {
        (**self).dropped()
    }
}

impl<S: WeightsSink + ?Sized> WeightsSink for Box<S> {
    fn publish(&mut self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), TransportError> {
        (**self).publish(header, parts)
    }
    fn update_connections(&self) {
        (**self).update_connections()
    }
}

impl<S: WeightsSource + ?Sized> WeightsSource for Box<S> {
    fn drain(
        &mut self,
        visit: &mut dyn FnMut(DrainedWeights<'_>),
    ) -> Result<usize, TransportError> {
        (**self).drain(visit)
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        (**self).wait(timeout)
    }
    fn dropped(&self) -> u64 {
        (**self).dropped()
    }
    fn link_status(&self) -> Option<String> {
        (**self).link_status()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RolloutLayout;

    #[test]
    fn an_owned_batch_hands_back_its_header_and_body() {
        let layout = RolloutLayout {
            steps: 2,
            envs: 1,
            obs_dim: 1,
            act_dim: 1,
        };
        let mut header = RolloutHeader::new(5, 3, 7, layout);
        header.batch_seq = 4;
        let body: Vec<f32> = (0..layout.body_len()).map(|i| i as f32).collect();
        let held = HeldBatch::Owned {
            header,
            body: body.clone(),
        };
        assert_eq!(held.header(), header);
        assert_eq!(held.body(), &body[..]);
    }
}
