//! The rollout services of a run: many actors' [`RolloutSender`]s → the learner's
//! [`RolloutReceiver`], with the `rollouts-ready` event service for wake-ups.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use super::error::fail;
use super::node::{listener, notifier, wait_on, EventService, PubSubService};
use super::{RunServices, SendError, ServiceSizes, ShmError, ShmNode};
use crate::roles::{HeldBatch, Incoming, RolloutSource, RolloutWriter};
use crate::rollout::{RolloutHeader, RolloutLayout};
use crate::TransportError;

/// The rollout publish–subscribe service of a run.
type RolloutService = PubSubService<f32, RolloutHeader>;

impl ShmNode {
    /// The rollout service `name`: created with `sizes` (the learner), opened with `None`.
    fn pubsub_rollouts(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
    ) -> Result<RolloutService, ShmError> {
        self.pubsub(name, sizes, |b, s| {
            b.max_publishers(s.max_actors)
                .max_subscribers(2)
                .max_nodes(s.max_actors + 4)
                .subscriber_max_buffer_size(s.buffer)
                .subscriber_max_borrowed_samples(s.buffer)
                .history_size(0)
                .enable_safe_overflow(false)
        })
    }
}

/// The learner's end of the rollout service: creates the services, receives in place.
pub struct RolloutReceiver {
    subscriber: Subscriber<ipc::Service, [f32], RolloutHeader>,
    listener: Listener<ipc::Service>,
    names: RunServices,
    _services: (RolloutService, EventService),
}

/// A received rollout sample, read in place in shared memory; dropping it releases it.
pub type RolloutSample = Sample<ipc::Service, [f32], RolloutHeader>;

impl RolloutReceiver {
    /// Creates run `run`'s rollout services with `sizes` and subscribes to them.
    ///
    /// # Errors
    /// [`ShmError`] if a service of that name exists already or cannot be created.
    pub fn create(node: &ShmNode, run: &str, sizes: ServiceSizes) -> Result<Self, ShmError> {
        let names = RunServices::new(run);
        let service = node.pubsub_rollouts(&names.rollouts, Some(sizes))?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(sizes.buffer)
            .create()
            .map_err(|e| fail(&names.rollouts, "creating the subscriber")(&e))?;
        let event = node.event(&names.rollouts_ready, Some(sizes))?;
        let listener = listener(&event, &names.rollouts_ready)?;
        Ok(Self {
            subscriber,
            listener,
            names,
            _services: (service, event),
        })
    }

    /// The next rollout, if one is waiting; none while the learner holds as many samples of
    /// every actor with more waiting as the service lets it borrow (until it drops some).
    ///
    /// # Errors
    /// [`ShmError::Service`] if a connection broke.
    pub fn receive(&self) -> Result<Option<RolloutSample>, ShmError> {
        match self.subscriber.receive() {
            Err(ReceiveError::ExceedsMaxBorrows) => Ok(None),
            other => other.map_err(|e| fail(&self.names.rollouts, "receiving")(&e)),
        }
    }

    /// Sleeps until an actor announces a rollout or `timeout` passes (no busy loop).
    ///
    /// # Errors
    /// [`ShmError::Service`] if the wait fails.
    pub fn wait(&self, timeout: Duration) -> Result<u64, ShmError> {
        wait_on(&self.listener, &self.names.rollouts_ready, timeout)
    }
}

/// An actor's end of the rollout service: loans a slice, lets the actor write it, sends it.
pub struct RolloutSender {
    publisher: Publisher<ipc::Service, [f32], RolloutHeader>,
    notifier: Notifier<ipc::Service>,
    names: RunServices,
    body_len: usize,
    _services: (RolloutService, EventService),
}

impl RolloutSender {
    /// Opens run `run`'s rollout services (created by the learner) for batches of `layout`.
    ///
    /// # Errors
    /// [`ShmError`] if the services do not exist or all publisher slots are taken.
    pub fn open(node: &ShmNode, run: &str, layout: RolloutLayout) -> Result<Self, ShmError> {
        let names = RunServices::new(run);
        let service = node.pubsub_rollouts(&names.rollouts, None)?;
        let body_len = layout.body_len();
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(body_len)
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(|e| fail(&names.rollouts, "creating the publisher")(&e))?;
        let event = node.event(&names.rollouts_ready, None)?;
        let notifier = notifier(&event, &names.rollouts_ready)?;
        Ok(Self {
            publisher,
            notifier,
            names,
            body_len,
            _services: (service, event),
        })
    }

    /// Loans a body in shared memory, lets `write` fill it (every value; it starts zeroed) and
    /// return the header, then sends it and wakes the learner. Meant to block while the
    /// learner's buffer is full; iceoryx2 0.10 drops the batch instead (transport/tests/shm.rs,
    /// ignored test), which the learner counts as lost and recovers by asking again.
    ///
    /// # Errors
    /// [`SendError::Write`] with `write`'s error, or [`SendError::Transport`] with the
    /// [`ShmError`].
    pub fn send_with<E>(
        &self,
        write: impl FnOnce(&mut [f32]) -> Result<RolloutHeader, E>,
    ) -> Result<(), SendError<E>> {
        let mut sample = self
            .publisher
            .loan_slice(self.body_len)
            .map_err(|e| fail(&self.names.rollouts, "loaning a sample")(&e))?;
        let header = write(sample.payload_mut()).map_err(SendError::Write)?;
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| fail(&self.names.rollouts, "sending")(&e))?;
        self.notifier
            .notify()
            .map_err(|e| fail(&self.names.rollouts_ready, "notifying")(&e))?;
        Ok(())
    }
}

impl RolloutWriter for RolloutSender {
    fn send_with<E>(
        &mut self,
        write: impl FnOnce(&mut [f32]) -> Result<RolloutHeader, E>,
    ) -> Result<(), SendError<E>> {
        RolloutSender::send_with(self, write)
    }
}

impl RolloutSource for RolloutReceiver {
    fn remote(&self) -> bool {
        false
    }

    fn try_next(&mut self) -> Result<Option<Incoming>, TransportError> {
        Ok(self
            .receive()?
            .map(|sample| Incoming::Batch(HeldBatch::Shm(sample))))
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        RolloutReceiver::wait(self, timeout)?;
        Ok(())
    }
}
