//! The learner's own actors as the intake sees them ([`LocalActors`]): `llpm actor` processes
//! ([`ProcessActors`]: the [`Supervisor`] and the learner's iceoryx2 node) or threads of the
//! learner ([`ActorThreads`]); both run the same actor loop, [`run_actor`].
#![cfg(feature = "train")]

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Result;
use llpm_actors::{run_actor, ActorLoopError, ActorReport, ActorSpec};
use llpm_learner::intake::{LocalActors, SlotChanges};
use llpm_transport::inproc::{InProcRolloutWriter, InProcWeightsSink};
use llpm_transport::shm::ShmNode;

use super::supervisor::Supervisor;

/// Boxed errors of [`LocalActors::poll`].
type PollResult = Result<SlotChanges, Box<dyn std::error::Error + Send + Sync>>;

/// The learner's `llpm actor` processes: the [`Supervisor`] and the iceoryx2 node that watches
/// for signals and frees the memory of dead processes.
pub struct ProcessActors {
    /// The children.
    pub supervisor: Supervisor,
    /// The learner's node: termination signals, dead-node cleanup.
    pub node: ShmNode,
}

impl LocalActors for ProcessActors {
    fn poll(&mut self) -> PollResult {
        let changes = self.supervisor.poll()?;
        if !changes.is_empty() {
            // Free the dead processes' ports and memory for their successors.
            llpm_transport::shm::cleanup_dead_nodes(self.node.config());
        }
        Ok(changes)
    }

    fn max_incarnation(&self) -> u32 {
        self.supervisor.max_incarnation()
    }

    fn delivered(&mut self, id: u32, incarnation: u32) {
        self.supervisor.delivered(id, incarnation)
    }

    fn termination_requested(&self) -> bool {
        self.node.termination_requested()
    }

    fn shutdown(&mut self, timeout: Duration, meanwhile: &mut dyn FnMut()) -> usize {
        self.supervisor.shutdown(timeout, meanwhile)
    }
}

/// Actors as threads of the learner, over the in-process transport.
pub struct ActorThreads {
    handles: Vec<(u32, JoinHandle<Result<ActorReport, ActorLoopError>>)>,
    stop: Arc<AtomicBool>,
    incarnation: u32,
}

impl ActorThreads {
    /// Starts actors `0..n`, each `like` but for its id, getting weights from `sink` and
    /// writing batches with a clone of `writer`.
    pub fn spawn(
        n: usize,
        like: &ActorSpec,
        sink: &InProcWeightsSink,
        writer: &InProcRolloutWriter,
    ) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut handles = Vec::with_capacity(n);
        for id in 0..n as u32 {
            let spec = ActorSpec { id, ..like.clone() };
            let (mut source, writer, stop) = (sink.source(), writer.clone(), Arc::clone(&stop));
            let handle = std::thread::Builder::new()
                .name(format!("actor-{id}"))
                .spawn(move || {
                    let stop = || {
                        stop.load(Ordering::Relaxed)
                            .then(|| "the learner stopped".to_string())
                    };
                    run_actor(
                        &spec,
                        &mut source,
                        |_| Ok::<_, std::convert::Infallible>(writer),
                        &stop,
                    )
                })?;
            handles.push((id, handle));
        }
        Ok(Self {
            handles,
            stop,
            incarnation: like.incarnation,
        })
    }

    fn join_finished(&mut self) -> Vec<(u32, Result<ActorReport>)> {
        let (done, running): (Vec<_>, Vec<_>) = std::mem::take(&mut self.handles)
            .into_iter()
            .partition(|(_, h)| h.is_finished());
        self.handles = running;
        done.into_iter()
            .map(|(id, h)| {
                let result = match h.join() {
                    Ok(ended) => ended.map_err(anyhow::Error::from),
                    Err(_) => Err(anyhow::anyhow!("actor thread {id} panicked")),
                };
                (id, result)
            })
            .collect()
    }
}

impl LocalActors for ActorThreads {
    fn poll(&mut self) -> PollResult {
        if let Some((id, result)) = self.join_finished().into_iter().next() {
            let err = match result {
                Err(err) => err.context(format!("actor thread {id} failed")),
                Ok(_) => anyhow::anyhow!("actor thread {id} ended before the run did"),
            };
            return Err(err.into());
        }
        Ok(SlotChanges::default())
    }

    fn max_incarnation(&self) -> u32 {
        self.incarnation
    }

    fn shutdown(&mut self, timeout: Duration, meanwhile: &mut dyn FnMut()) -> usize {
        let start = Instant::now();
        while !self.handles.is_empty() && start.elapsed() < timeout {
            meanwhile();
            for (id, result) in self.join_finished() {
                if let Err(err) = result {
                    tracing::warn!("actor thread {id}: {err:#}");
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        // A thread cannot be killed: tell the rest to stop and leave them.
        self.stop.store(true, Ordering::Relaxed);
        self.handles.len()
    }
}

impl Drop for ActorThreads {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
