//! [`LocalActors`]: the learner's own actors, as `llpm actor` processes ([`Supervisor`]) or as
//! threads of the learner ([`ActorThreads`]); both run the same actor loop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use llpm_transport::inproc::{InProcRolloutWriter, InProcWeightsSink};

use super::actor_loop::{run_actor, ActorReport, ActorSpec};
use super::supervisor::{SlotChanges, Supervisor};

/// The actors a learner starts itself.
pub trait LocalActors {
    /// Restarts (or reports) the actors that ended since the last call; returns the slots
    /// restarted and retired.
    ///
    /// # Errors
    /// If an actor cannot be replaced, or keeps dying and the run cannot go on without it.
    fn poll(&mut self) -> Result<SlotChanges>;

    /// The highest incarnation in use.
    fn max_incarnation(&self) -> u32;

    /// Notes that actor `id`'s incarnation `incarnation` delivered an admissible batch (so
    /// that its slot is not taken for one that cannot work).
    fn delivered(&mut self, _id: u32, _incarnation: u32) {}

    /// Waits up to `timeout` for the actors to end (after a shutdown message), calling
    /// `meanwhile` between checks; returns how many had to be killed or abandoned.
    fn shutdown(&mut self, timeout: Duration, meanwhile: &mut dyn FnMut()) -> usize;
}

impl LocalActors for Supervisor {
    fn poll(&mut self) -> Result<SlotChanges> {
        Supervisor::poll(self)
    }

    fn max_incarnation(&self) -> u32 {
        Supervisor::max_incarnation(self)
    }

    fn delivered(&mut self, id: u32, incarnation: u32) {
        Supervisor::delivered(self, id, incarnation)
    }

    fn shutdown(&mut self, timeout: Duration, meanwhile: &mut dyn FnMut()) -> usize {
        Supervisor::shutdown(self, timeout, meanwhile)
    }
}

/// Actors as threads of the learner, over the in-process transport.
pub struct ActorThreads {
    handles: Vec<(u32, JoinHandle<Result<ActorReport>>)>,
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
                    run_actor(&spec, &mut source, |_| Ok(writer), &stop)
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
                let result = h
                    .join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("actor thread {id} panicked")));
                (id, result)
            })
            .collect()
    }
}

impl LocalActors for ActorThreads {
    fn poll(&mut self) -> Result<SlotChanges> {
        if let Some((id, result)) = self.join_finished().into_iter().next() {
            match result {
                Err(err) => return Err(err.context(format!("actor thread {id} failed"))),
                Ok(_) => bail!("actor thread {id} ended before the run did"),
            }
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
