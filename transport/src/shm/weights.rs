//! The weights services of a run: the learner's [`WeightsSender`] → every actor's
//! [`WeightsReceiver`] (history 1: a late actor gets the last message), with the
//! `weights-ready` event service for wake-ups.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::error::fail;
use super::node::{listener, notifier, wait_on, EventService, PubSubService};
use super::{RunServices, ServiceSizes, ShmError, ShmNode};
use crate::roles::{DrainedWeights, WeightsSink, WeightsSource};
use crate::weights::WeightsHeader;
use crate::TransportError;

/// The weights publish–subscribe service of a run.
type WeightsService = PubSubService<u8, WeightsHeader>;

impl ShmNode {
    /// The weights service `name`: created with `sizes` (the learner), opened with `None`.
    fn pubsub_weights(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
    ) -> Result<WeightsService, ShmError> {
        self.pubsub(name, sizes, |b, s| {
            b.max_publishers(2)
                .max_subscribers(s.max_actors + 2)
                .max_nodes(s.max_actors + 4)
                .subscriber_max_buffer_size(4)
                .history_size(1)
                .enable_safe_overflow(true)
        })
    }
}
/// The learner's end of the weights service (history 1: a late actor gets the last message).
pub struct WeightsSender {
    publisher: Publisher<ipc::Service, [u8], WeightsHeader>,
    notifier: Notifier<ipc::Service>,
    names: RunServices,
    _services: (WeightsService, EventService),
}

impl WeightsSender {
    /// Creates run `run`'s weights services; `initial_bytes` sizes the first segment (it grows
    /// in powers of two when a larger message comes).
    ///
    /// # Errors
    /// [`ShmError`] if a service of that name exists already or cannot be created.
    pub fn create(
        node: &ShmNode,
        run: &str,
        sizes: ServiceSizes,
        initial_bytes: usize,
    ) -> Result<Self, ShmError> {
        Self::build(node, run, Some(sizes), initial_bytes)
    }

    /// Opens run `run`'s existing weights services as a second publisher (the service has
    /// one spare slot, e.g. for tools and tests).
    ///
    /// # Errors
    /// [`ShmError`] if the services do not exist or no publisher slot is free.
    pub fn open(node: &ShmNode, run: &str, initial_bytes: usize) -> Result<Self, ShmError> {
        Self::build(node, run, None, initial_bytes)
    }

    /// Creates the services with `sizes`, or opens them with `None`, then the ports.
    fn build(
        node: &ShmNode,
        run: &str,
        sizes: Option<ServiceSizes>,
        initial_bytes: usize,
    ) -> Result<Self, ShmError> {
        let names = RunServices::new(run);
        let service = node.pubsub_weights(&names.weights, sizes)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(initial_bytes.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| fail(&names.weights, "creating the publisher")(&e))?;
        let event = node.event(&names.weights_ready, sizes)?;
        let notifier = notifier(&event, &names.weights_ready)?;
        Ok(Self {
            publisher,
            notifier,
            names,
            _services: (service, event),
        })
    }

    /// Publishes one message (`header` from [`WeightsHeader::new`] over `parts`) and wakes
    /// the actors.
    ///
    /// # Errors
    /// [`ShmError`] if the sample cannot be loaned or sent.
    pub fn publish(&self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), ShmError> {
        let len: usize = parts.iter().map(|p| p.len()).sum();
        let sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| fail(&self.names.weights, "loaning a sample")(&e))?;
        let mut bytes = parts.iter().flat_map(|p| p.iter().copied());
        let mut sample = sample.write_from_fn(|_| bytes.next().unwrap_or(0));
        *sample.user_header_mut() = *header;
        sample
            .send()
            .map_err(|e| fail(&self.names.weights, "sending")(&e))?;
        self.notifier
            .notify()
            .map_err(|e| fail(&self.names.weights_ready, "notifying")(&e))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last send and hands them the history
    /// (the last weights): call it while waiting, or a late actor never starts.
    pub fn update_connections(&self) {
        if let Err(err) = self.publisher.update_connections() {
            tracing::debug!(
                "iceoryx2 {}: update_connections: {err:?}",
                self.names.weights
            );
        }
    }

    /// Wakes every actor without new weights (e.g. so that they notice a shutdown).
    pub fn notify(&self) {
        let _ = self.notifier.notify();
    }
}

/// An actor's end of the weights service.
pub struct WeightsReceiver {
    subscriber: Subscriber<ipc::Service, [u8], WeightsHeader>,
    listener: Listener<ipc::Service>,
    names: RunServices,
    _services: (WeightsService, EventService),
}

impl WeightsReceiver {
    /// Opens run `run`'s weights services, waiting up to `wait` for the learner to create them.
    ///
    /// # Errors
    /// [`ShmError::NotFound`] after `wait`, or [`ShmError::Service`].
    pub fn open(node: &ShmNode, run: &str, wait: Duration) -> Result<Self, ShmError> {
        let names = RunServices::new(run);
        let start = std::time::Instant::now();
        let (service, event) = loop {
            let opened = node
                .pubsub_weights(&names.weights, None)
                .and_then(|s| Ok((s, node.event(&names.weights_ready, None)?)));
            match opened {
                Ok(pair) => break pair,
                Err(_) if start.elapsed() < wait && !node.termination_requested() => {
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(ShmError::Service { .. }) => {
                    return Err(ShmError::NotFound {
                        service: names.weights,
                        waited: start.elapsed(),
                    })
                }
                Err(e) => return Err(e),
            }
        };
        let subscriber = service
            .subscriber_builder()
            .history_request(1)
            .create()
            .map_err(|e| fail(&names.weights, "creating the subscriber")(&e))?;
        let listener = listener(&event, &names.weights_ready)?;
        Ok(Self {
            subscriber,
            listener,
            names,
            _services: (service, event),
        })
    }

    /// Hands every waiting message, oldest first, to `visit` (header and body in place);
    /// returns how many there were.
    ///
    /// # Errors
    /// [`ShmError::Service`] if receiving fails.
    pub fn drain(&self, mut visit: impl FnMut(&WeightsHeader, &[u8])) -> Result<usize, ShmError> {
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| fail(&self.names.weights, "receiving")(&e))?
        {
            visit(sample.user_header(), sample.payload());
            n += 1;
        }
        Ok(n)
    }

    /// Sleeps until the learner announces weights or `timeout` passes.
    ///
    /// # Errors
    /// [`ShmError::Service`] if the wait fails.
    pub fn wait(&self, timeout: Duration) -> Result<u64, ShmError> {
        wait_on(&self.listener, &self.names.weights_ready, timeout)
    }
}

impl WeightsSink for WeightsSender {
    fn publish(&mut self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), TransportError> {
        Ok(WeightsSender::publish(self, header, parts)?)
    }

    fn update_connections(&self) {
        WeightsSender::update_connections(self);
    }
}

impl WeightsSource for WeightsReceiver {
    fn drain(
        &mut self,
        visit: &mut dyn FnMut(DrainedWeights<'_>),
    ) -> Result<usize, TransportError> {
        Ok(WeightsReceiver::drain(self, |header, body| {
            visit(Ok((*header, body)))
        })?)
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        WeightsReceiver::wait(self, timeout)?;
        Ok(())
    }
}
