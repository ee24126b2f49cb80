//! iceoryx2 services of one run on one host: rollouts (many actors → the learner) and weights
//! (the learner → every actor, history 1), each paired with an event service for wake-ups.
//!
//! Service names carry the run: `llpm/<run>/rollouts`, `…/rollouts-ready`, `…/weights`,
//! `…/weights-ready`, so two runs (or two tests) on one host never meet. Rollouts are never
//! dropped silently: safe overflow is off and a publisher whose subscriber buffer is full
//! waits (`RetryUntilDelivered`) until the learner takes a sample.
//!
//! Memory: each rollout publisher preallocates its data segment for `max_loans + buffer` samples of
//! one batch size, in `/dev/shm` (about 28 MB for a 1 MiB batch with the sizes used here).

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use crate::rollout::{RolloutHeader, RolloutLayout};
use crate::weights::WeightsHeader;

/// Why an iceoryx2 service or port could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    /// A node, service or port could not be created or opened, or an operation on it failed.
    #[error("iceoryx2 service `{service}`: {action} failed: {reason}")]
    Service {
        /// The service (or node) name.
        service: String,
        /// What was attempted.
        action: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The service did not appear within the wait.
    #[error("iceoryx2 service `{service}` did not appear within {waited:?}: is the learner of this run running on this host?")]
    NotFound {
        /// The service name.
        service: String,
        /// How long it was waited for.
        waited: Duration,
    },
}

fn fail(service: &str, action: &'static str) -> impl FnOnce(&dyn std::fmt::Debug) -> ShmError {
    let service = service.to_string();
    move |reason| ShmError::Service {
        service,
        action,
        reason: format!("{reason:?}"),
    }
}

/// The rollout publish–subscribe service of a run.
type RolloutService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [f32],
    RolloutHeader,
>;
/// The weights publish–subscribe service of a run.
type WeightsService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [u8],
    WeightsHeader,
>;
/// An event service (wake-ups) of a run.
type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(|e| fail(name, "naming the service")(&e))
}

/// The four service names of a run.
#[derive(Debug, Clone)]
pub struct RunServices {
    /// Rollout publish–subscribe service.
    pub rollouts: String,
    /// Event service: a rollout was sent.
    pub rollouts_ready: String,
    /// Weights publish–subscribe service.
    pub weights: String,
    /// Event service: weights were published.
    pub weights_ready: String,
}

impl RunServices {
    /// The names for run `run` (a key-safe string, e.g. the run id in hex).
    pub fn new(run: &str) -> Self {
        Self {
            rollouts: format!("llpm/{run}/rollouts"),
            rollouts_ready: format!("llpm/{run}/rollouts-ready"),
            weights: format!("llpm/{run}/weights"),
            weights_ready: format!("llpm/{run}/weights-ready"),
        }
    }
}

/// How a run's services are sized; the learner creates them with these sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSizes {
    /// Rollout publishers the service admits at once: the actors plus spares for restarts.
    pub max_actors: usize,
    /// Samples the learner's subscriber buffers (and may hold) at once.
    pub buffer: usize,
}

impl ServiceSizes {
    /// Sizes for `actors` local actors: twice as many publisher slots (a restarted actor may
    /// open its port before the dead one's is cleaned up), a buffer of two batches each.
    pub fn for_actors(actors: usize) -> Self {
        let max_actors = (2 * actors).max(4);
        Self {
            max_actors,
            buffer: 2 * max_actors,
        }
    }
}

/// An iceoryx2 node of an llpm process, with its own config (no config file is read, so no
/// process prints iceoryx2's "no config file" warning).
pub struct ShmNode {
    node: Node<ipc::Service>,
    config: Config,
    /// Set once a termination signal was seen (iceoryx2 reports it once).
    terminated: std::cell::Cell<bool>,
}

impl std::fmt::Debug for ShmNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmNode")
            .field("name", &self.node.name().as_str())
            .finish()
    }
}

/// What the cleanup of dead nodes did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: usize,
    /// Dead nodes that could not be removed (e.g. another user's).
    pub failed: usize,
}

impl ShmNode {
    /// Creates a node named `name`. The learner then calls [`cleanup_dead_nodes`]; actors
    /// do not, so that many processes starting at once do not race to clean the same nodes.
    ///
    /// # Errors
    /// [`ShmError::Service`] if the node cannot be created.
    pub fn create(name: &str) -> Result<Self, ShmError> {
        iceoryx2::prelude::set_log_level(LogLevel::Error);
        let mut config = Config::default();
        config.global.node.cleanup_dead_nodes_on_creation = false;
        let node_name = NodeName::new(name).map_err(|e| fail(name, "naming the node")(&e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|e| fail(name, "creating the node")(&e))?;
        Ok(Self {
            node,
            config,
            terminated: std::cell::Cell::new(false),
        })
    }

    /// True once SIGINT or SIGTERM reached the process.
    pub fn termination_requested(&self) -> bool {
        if !self.terminated.get() && self.node.wait(Duration::ZERO).is_err() {
            self.terminated.set(true);
        }
        self.terminated.get()
    }

    fn pubsub_rollouts(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
    ) -> Result<RolloutService, ShmError> {
        let builder = self
            .node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<[f32]>()
            .user_header::<RolloutHeader>();
        match sizes {
            Some(s) => builder
                .max_publishers(s.max_actors)
                .max_subscribers(2)
                .max_nodes(s.max_actors + 4)
                .subscriber_max_buffer_size(s.buffer)
                .subscriber_max_borrowed_samples(s.buffer)
                .history_size(0)
                .enable_safe_overflow(false)
                .create()
                .map_err(|e| fail(name, "creating the service")(&e)),
            None => builder
                .open()
                .map_err(|e| fail(name, "opening the service")(&e)),
        }
    }

    fn pubsub_weights(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
    ) -> Result<WeightsService, ShmError> {
        let builder = self
            .node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<[u8]>()
            .user_header::<WeightsHeader>();
        match sizes {
            Some(s) => builder
                .max_publishers(2)
                .max_subscribers(s.max_actors + 2)
                .max_nodes(s.max_actors + 4)
                .subscriber_max_buffer_size(4)
                .history_size(1)
                .enable_safe_overflow(true)
                .create()
                .map_err(|e| fail(name, "creating the service")(&e)),
            None => builder
                .open()
                .map_err(|e| fail(name, "opening the service")(&e)),
        }
    }

    fn event(&self, name: &str, sizes: Option<ServiceSizes>) -> Result<EventService, ShmError> {
        let builder = self.node.service_builder(&service_name(name)?).event();
        match sizes {
            Some(s) => builder
                .max_notifiers(s.max_actors + 2)
                .max_listeners(s.max_actors + 2)
                .max_nodes(s.max_actors + 4)
                .create()
                .map_err(|e| fail(name, "creating the event service")(&e)),
            None => builder
                .open()
                .map_err(|e| fail(name, "opening the event service")(&e)),
        }
    }

    /// The config the node runs with.
    pub fn config(&self) -> &Config {
        &self.config
    }
}

/// The iceoryx2 nodes of this host as (name, process id, alive), for tools and tests.
pub fn list_nodes() -> Vec<(String, u32, bool)> {
    use iceoryx2::node::NodeView;
    let mut nodes = Vec::new();
    let config = Config::default();
    let _ = Node::<ipc::Service>::list(&config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => (None, false),
        };
        if let Some(d) = details {
            nodes.push((
                d.name().as_str().to_string(),
                d.process_id().value() as u32,
                alive,
            ));
        }
        CallbackProgression::Continue
    });
    nodes
}

/// Removes the resources of dead nodes (processes that died without cleaning up).
pub fn cleanup_dead_nodes(config: &Config) -> Cleanup {
    let mut dead = Vec::new();
    let listed = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    if let Err(err) = listed {
        tracing::warn!("iceoryx2: listing nodes for cleanup failed: {err:?}");
    }
    let mut cleanup = Cleanup::default();
    let mut first_error = None;
    for view in dead {
        use iceoryx2::node::NodeView;
        let name = view
            .details()
            .as_ref()
            .map(|d| d.name().as_str().to_string())
            .unwrap_or_default();
        match view.try_remove_stale_resources() {
            Ok(()) => cleanup.cleaned += 1,
            Err(err) => {
                cleanup.failed += 1;
                first_error.get_or_insert(format!("{name}: {err:?}"));
            }
        }
    }
    if cleanup.cleaned > 0 {
        tracing::info!(
            "iceoryx2: removed the shared memory of {} dead node(s)",
            cleanup.cleaned
        );
    }
    if let Some(err) = first_error {
        // Typically another process cleaning the same node at the same moment.
        tracing::debug!(
            "iceoryx2: {} dead node(s) could not be removed now (first: {err})",
            cleanup.failed
        );
    }
    cleanup
}

/// Waits on `listener` for up to `timeout`; returns the number of notifications.
fn wait_on(
    listener: &Listener<ipc::Service>,
    name: &str,
    timeout: Duration,
) -> Result<u64, ShmError> {
    match listener.timed_wait(|_| {}, timeout) {
        // A signal (SIGINT/SIGTERM) ends the wait early; the caller's next
        // `termination_requested()` sees it.
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(0),
        other => other.map_err(|e| fail(name, "waiting for an event")(&e)),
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
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| fail(&names.rollouts_ready, "creating the listener")(&e))?;
        Ok(Self {
            subscriber,
            listener,
            names,
            _services: (service, event),
        })
    }

    /// The next rollout, if one is waiting.
    ///
    /// # Errors
    /// [`ShmError::Service`] if the learner holds too many samples or a connection broke.
    pub fn receive(&self) -> Result<Option<RolloutSample>, ShmError> {
        self.subscriber
            .receive()
            .map_err(|e| fail(&self.names.rollouts, "receiving")(&e))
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

/// Why a rollout could not be sent.
#[derive(Debug, thiserror::Error)]
pub enum SendError<E> {
    /// The transport failed.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The function writing the body failed (the loaned sample is released unsent).
    #[error("writing the rollout: {0}")]
    Write(E),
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
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| fail(&names.rollouts_ready, "creating the notifier")(&e))?;
        Ok(Self {
            publisher,
            notifier,
            names,
            body_len,
            _services: (service, event),
        })
    }

    /// Loans a body in shared memory, lets `write` fill it (every value; it starts zeroed) and
    /// return the header, then sends it and wakes the learner. Blocks while the learner's
    /// buffer is full.
    ///
    /// # Errors
    /// [`SendError::Write`] with `write`'s error, or [`SendError::Shm`].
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
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| fail(&names.weights_ready, "creating the notifier")(&e))?;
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
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| fail(&names.weights_ready, "creating the listener")(&e))?;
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
