//! The roles within one process (actors as threads of the learner, and tests): rollouts over a
//! channel with owned bodies, weights over a broadcast that keeps the last message.
//!
//! [`rollout_channel`] gives a writer (clone it for more actors) and the learner's source;
//! [`InProcWeightsSink::source`] gives an actor a source that gets the last message published
//! before it was made (history 1, as iceoryx2 does) and every later one. Queues are unbounded.
//! An end whose other side is gone reports [`TransportError::Closed`], after what was sent
//! before has been read.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use crate::inbox::{inbox, Inbox, InboxCapacity, InboxSender, Overflow};
use crate::roles::{
    DrainedWeights, HeldBatch, Incoming, RolloutSource, RolloutWriter, WeightsSink, WeightsSource,
};
use crate::{RolloutHeader, RolloutLayout, SendError, TransportError, WeightsHeader};

/// An in-process rollout writer and the source its batches go to, for batches of `layout`.
pub fn rollout_channel(layout: RolloutLayout) -> (InProcRolloutWriter, InProcRolloutSource) {
    let (tx, inbox) = inbox(
        InboxCapacity::Unbounded,
        Overflow::DropNewest,
        "in-process rollout writers",
    );
    let writer = InProcRolloutWriter {
        tx,
        body_len: layout.body_len(),
    };
    (writer, InProcRolloutSource { inbox })
}

/// An actor's in-process rollout writer: each batch gets a new zeroed body that moves to the
/// source. Clones write to the same source.
#[derive(Debug, Clone)]
pub struct InProcRolloutWriter {
    tx: InboxSender<(RolloutHeader, Vec<f32>)>,
    body_len: usize,
}

impl RolloutWriter for InProcRolloutWriter {
    fn send_with<E>(
        &mut self,
        write: impl FnOnce(&mut [f32]) -> Result<RolloutHeader, E>,
    ) -> Result<(), SendError<E>> {
        let mut body = vec![0.0; self.body_len];
        let header = write(&mut body).map_err(SendError::Write)?;
        self.tx
            .send((header, body))
            .map_err(|_| TransportError::Closed {
                what: "in-process rollout source",
            })?;
        Ok(())
    }
}

/// The learner's in-process rollout source: batches in the order they were sent.
#[derive(Debug)]
pub struct InProcRolloutSource {
    inbox: Inbox<(RolloutHeader, Vec<f32>)>,
}

impl RolloutSource for InProcRolloutSource {
    fn remote(&self) -> bool {
        false
    }

    fn try_next(&mut self) -> Result<Option<Incoming>, TransportError> {
        Ok(self
            .inbox
            .try_next()?
            .map(|(header, body)| Incoming::Batch(HeldBatch::Owned { header, body })))
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inbox.wait(timeout)
    }
}

/// One published weights message, shared by every source.
#[derive(Debug)]
struct WeightsMessage {
    header: WeightsHeader,
    body: Vec<u8>,
}

/// What the sink shares with [`InProcWeightsSink::source`].
#[derive(Debug, Default)]
struct Subscribers {
    /// The last message published, for sources made later.
    last: Option<Arc<WeightsMessage>>,
    senders: Vec<InboxSender<Arc<WeightsMessage>>>,
}

/// The learner's in-process weights sink: a broadcast to every [`InProcWeightsSource`] made
/// from it, which keeps the last message for sources made later.
#[derive(Debug, Default)]
pub struct InProcWeightsSink {
    subscribers: Mutex<Subscribers>,
}

impl InProcWeightsSink {
    /// A sink with no sources and no message yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new source: it gets the last message published so far, if any, then every later one.
    pub fn source(&self) -> InProcWeightsSource {
        let (tx, inbox) = inbox(
            InboxCapacity::Unbounded,
            Overflow::DropOldest,
            "in-process weights sink",
        );
        let mut subscribers = self.lock();
        if let Some(last) = &subscribers.last {
            // The inbox is alive: it is in this function.
            let _ = tx.send(Arc::clone(last));
        }
        subscribers.senders.push(tx);
        InProcWeightsSource { inbox }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Subscribers> {
        self.subscribers
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }
}

impl WeightsSink for InProcWeightsSink {
    fn publish(&mut self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), TransportError> {
        let message = Arc::new(WeightsMessage {
            header: *header,
            body: parts.concat(),
        });
        let mut subscribers = self.lock();
        // Sources that were dropped are forgotten.
        subscribers
            .senders
            .retain(|tx| tx.send(Arc::clone(&message)).is_ok());
        subscribers.last = Some(message);
        Ok(())
    }
}

/// An actor's in-process weights source, made by [`InProcWeightsSink::source`].
#[derive(Debug)]
pub struct InProcWeightsSource {
    inbox: Inbox<Arc<WeightsMessage>>,
}

impl WeightsSource for InProcWeightsSource {
    fn drain(
        &mut self,
        visit: &mut dyn FnMut(DrainedWeights<'_>),
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        loop {
            match self.inbox.try_next() {
                Ok(Some(message)) => {
                    visit(Ok((message.header, &message.body)));
                    n += 1;
                }
                Ok(None) => return Ok(n),
                // Gone, but this call handed out what was left: report it on the next.
                Err(_) if n > 0 => return Ok(n),
                Err(err) => return Err(err),
            }
        }
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inbox.wait(timeout)
    }
}

#[cfg(test)]
mod tests;
