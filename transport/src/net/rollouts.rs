//! The Zenoh rollout roles: a remote actor's [`NetRolloutWriter`] and the learner's
//! [`NetRolloutSource`].

use std::time::Duration;

use super::{BytesPublisher, NetError, NetSession, Subscription};
use crate::inbox::{inbox, Inbox, InboxCapacity, Overflow};
use crate::roles::{HeldBatch, Incoming, RolloutSource, RolloutWriter};
use crate::{
    decode_rollout, encode_rollout, RolloutHeader, RolloutLayout, SendError, TransportError,
};

/// A remote actor's rollout writer: writes each batch into a body it keeps, encodes it
/// ([`encode_rollout`]) into a buffer it keeps, and puts it on `llpm/<run>/rollouts/<actor>`.
#[derive(Debug)]
pub struct NetRolloutWriter {
    publisher: BytesPublisher,
    body: Vec<f32>,
    bytes: Vec<u8>,
}

impl NetRolloutWriter {
    /// Declares actor `actor`'s rollout publisher for batches of `layout`, then waits up to
    /// `wait` for the learner's subscriber: zenoh drops a put made before it knows of one.
    ///
    /// # Errors
    /// [`NetError::NoSubscriber`] after `wait`, or the declaration's [`NetError`].
    pub fn open(
        session: &NetSession,
        actor: u32,
        layout: RolloutLayout,
        wait: Duration,
    ) -> Result<Self, NetError> {
        let publisher = session.rollout_publisher(actor)?;
        if !publisher.wait_for_subscribers(wait) {
            return Err(NetError::NoSubscriber {
                key: publisher.key().to_owned(),
                waited: wait,
            });
        }
        Ok(Self {
            publisher,
            body: vec![0.0; layout.body_len()],
            bytes: Vec::new(),
        })
    }

    /// The key expression the batches go to.
    pub fn key(&self) -> &str {
        self.publisher.key()
    }
}

impl RolloutWriter for NetRolloutWriter {
    fn send_with<E>(
        &mut self,
        write: impl FnOnce(&mut [f32]) -> Result<RolloutHeader, E>,
    ) -> Result<(), SendError<E>> {
        let header = write(&mut self.body).map_err(SendError::Write)?;
        encode_rollout(&header, &self.body, &mut self.bytes);
        self.publisher.put(&self.bytes)?;
        Ok(())
    }
}

/// The learner's source of remote batches: a subscriber on `llpm/<run>/rollouts/*` whose
/// callback copies each message, with the actor id of its key, into an inbox;
/// [`RolloutSource::try_next`] decodes it into an [`Incoming::Keyed`].
#[derive(Debug)]
pub struct NetRolloutSource {
    // Undeclared before the inbox goes.
    _subscription: Subscription,
    /// Each message with the actor id of its key.
    inbox: Inbox<(Option<u32>, Vec<u8>)>,
}

impl NetRolloutSource {
    /// Subscribes to every remote actor's rollouts of the session's run, queueing up to
    /// `capacity` messages.
    ///
    /// # Errors
    /// The declaration's [`NetError`].
    pub fn open(session: &NetSession, capacity: InboxCapacity) -> Result<Self, NetError> {
        let (tx, inbox) = inbox(capacity, Overflow::DropNewest, "zenoh rollout subscriber");
        let subscription = session.subscribe_rollouts(move |actor, payload| {
            // Measured before it is copied: an oversized message costs nothing.
            tx.send_copy(payload.len(), || (actor, payload.to_vec()));
        })?;
        Ok(Self {
            _subscription: subscription,
            inbox,
        })
    }
}

impl RolloutSource for NetRolloutSource {
    fn remote(&self) -> bool {
        true
    }

    fn try_next(&mut self) -> Result<Option<Incoming>, TransportError> {
        let Some((key_actor, bytes)) = self.inbox.try_next()? else {
            return Ok(None);
        };
        let mut body = Vec::new();
        Ok(Some(match decode_rollout(&bytes, &mut body) {
            Ok(header) => Incoming::Keyed {
                key_actor,
                held: HeldBatch::Owned { header, body },
            },
            Err(err) => Incoming::Undecodable(err),
        }))
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inbox.wait(timeout)
    }

    fn dropped(&self) -> u64 {
        self.inbox.dropped()
    }
}
