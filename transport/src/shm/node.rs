//! [`ShmNode`]: an llpm process's iceoryx2 node and config; the names and sizes of a run's
//! services; the event services; the cleanup of dead nodes.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use super::error::fail;
use super::ShmError;

/// An event service (wake-ups) of a run.
pub(super) type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// A publish–subscribe service of `[T]` samples with user header `H`.
pub(super) type PubSubService<T, H> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [T], H>;
/// The builder of a [`PubSubService`], before `create` or `open`.
pub(super) type PubSubBuilder<T, H> =
    iceoryx2::service::builder::publish_subscribe::Builder<[T], H, ipc::Service>;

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
    pub(super) node: Node<ipc::Service>,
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

    /// The config the node runs with.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The publish–subscribe service `name`: created with `sizes` (the learner) after
    /// `configure` set its limits, or opened with `None`.
    pub(super) fn pubsub<T: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
        configure: impl FnOnce(PubSubBuilder<T, H>, ServiceSizes) -> PubSubBuilder<T, H>,
    ) -> Result<PubSubService<T, H>, ShmError> {
        let builder = self
            .node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<[T]>()
            .user_header::<H>();
        match sizes {
            Some(s) => configure(builder, s)
                .create()
                .map_err(|e| fail(name, "creating the service")(&e)),
            None => builder
                .open()
                .map_err(|e| fail(name, "opening the service")(&e)),
        }
    }

    /// The event service `name`: created with `sizes` (the learner), opened with `None`.
    pub(super) fn event(
        &self,
        name: &str,
        sizes: Option<ServiceSizes>,
    ) -> Result<EventService, ShmError> {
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
}

/// The iceoryx2 name of service `name`.
fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(|e| fail(name, "naming the service")(&e))
}

/// A listener on event service `event` (named `name`).
pub(super) fn listener(
    event: &EventService,
    name: &str,
) -> Result<Listener<ipc::Service>, ShmError> {
    event
        .listener_builder()
        .create()
        .map_err(|e| fail(name, "creating the listener")(&e))
}

/// A notifier on event service `event` (named `name`).
pub(super) fn notifier(
    event: &EventService,
    name: &str,
) -> Result<Notifier<ipc::Service>, ShmError> {
    event
        .notifier_builder()
        .create()
        .map_err(|e| fail(name, "creating the notifier")(&e))
}

/// Waits on `listener` for up to `timeout`; returns the number of notifications.
pub(super) fn wait_on(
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

/// What the cleanup of dead nodes did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: usize,
    /// Dead nodes that could not be removed (e.g. another user's).
    pub failed: usize,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_sizes_double_the_actors_with_room_for_four_and_buffer_two_each() {
        for (actors, max_actors, buffer) in
            [(0, 4, 8), (1, 4, 8), (2, 4, 8), (3, 6, 12), (16, 32, 64)]
        {
            let sizes = ServiceSizes::for_actors(actors);
            assert_eq!(
                (sizes.max_actors, sizes.buffer),
                (max_actors, buffer),
                "{actors} actors"
            );
        }
    }

    #[test]
    fn run_services_are_named_for_the_run() {
        let names = RunServices::new("00ab");
        assert_eq!(names.rollouts, "llpm/00ab/rollouts");
        assert_eq!(names.rollouts_ready, "llpm/00ab/rollouts-ready");
        assert_eq!(names.weights, "llpm/00ab/weights");
        assert_eq!(names.weights_ready, "llpm/00ab/weights-ready");
    }
}
