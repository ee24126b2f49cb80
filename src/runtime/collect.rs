//! [`Collector`]: how the learner gets its rollout batches — from actor threads in its own
//! process, or from `llpm actor` processes over iceoryx2 and remote actors over Zenoh.
//!
//! Every batch from a process is validated on receipt ([`RolloutBatch::parse`], version
//! window, duplicate check); a bad one is counted, logged with its reason and dropped.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use llpm_actors::Actor;
use llpm_nn::Policy;
use llpm_proxy::RewardModel;
use llpm_transport::net::{NetSession, Subscription, WeightsPublisher};
use llpm_transport::shm::{RolloutReceiver, RolloutSample, ServiceSizes, ShmNode, WeightsSender};
use llpm_transport::{
    decode_rollout, weights, RolloutBatch, RolloutExpect, RolloutHeader, WeightsKind,
};

use super::admission::{Admission, Refusal};
use super::counters::Counters;
use super::cpu::cpu_seconds;
use super::supervisor::Supervisor;
use super::{actor_seed, run_key, WeightsParts};
use crate::config::RunConfig;

/// Repeated requests without any batch after which the learner gives up.
const MAX_STALLS: u32 = 3;

/// The learner was asked to stop (SIGINT/SIGTERM).
#[derive(Debug, thiserror::Error)]
#[error("interrupted by a termination signal")]
pub struct Interrupted;

/// A batch the learner holds for the current update.
pub enum Held {
    /// In shared memory, read in place; released when dropped.
    Shm(RolloutSample),
    /// Copied out of a Zenoh message.
    Owned(RolloutHeader, Vec<f32>),
}

impl Held {
    fn header(&self) -> RolloutHeader {
        match self {
            Held::Shm(s) => *s.user_header(),
            Held::Owned(h, _) => *h,
        }
    }
    fn body(&self) -> &[f32] {
        match self {
            Held::Shm(s) => s.payload(),
            Held::Owned(_, b) => b,
        }
    }
}

struct Remote {
    session: NetSession,
    weights: WeightsPublisher,
    _rollouts: Subscription,
    inbox: mpsc::Receiver<Vec<u8>>,
    encoded: Vec<u8>,
}

struct Processes {
    node: ShmNode,
    receiver: RolloutReceiver,
    weights: WeightsSender,
    remote: Option<Remote>,
    supervisor: Supervisor,
    run_id: u64,
    version: u64,
    request: u64,
    parts: WeightsParts,
    admission: Admission,
    stall_timeout: Duration,
    start_timeout: Duration,
    started: Instant,
    any_accepted: bool,
}

enum Kind {
    Threads {
        actors: Vec<Actor>,
        bodies: Vec<Vec<f32>>,
        headers: Vec<RolloutHeader>,
        incarnation: u32,
    },
    Processes(Box<Processes>),
}

/// The learner's source of rollout batches.
pub struct Collector {
    kind: Kind,
    held: Vec<Held>,
    counters: Counters,
    run_id: u64,
    version: u64,
}

impl Collector {
    /// Actors as threads of this process (built with seeds of `incarnation`).
    pub fn threads(actors: Vec<Actor>, run_id: u64, incarnation: u32) -> Self {
        let bodies = actors
            .iter()
            .map(|a| vec![0.0; a.layout().body_len()])
            .collect();
        Self {
            kind: Kind::Threads {
                actors,
                bodies,
                headers: Vec::new(),
                incarnation,
            },
            held: Vec::new(),
            counters: Counters::default(),
            run_id,
            version: 0,
        }
    }

    /// Starts the actors `config` asks for: `llpm actor` processes over iceoryx2 (and Zenoh
    /// for remote actors, if configured), or threads of this process, all built with seeds of
    /// `first_incarnation` from `policy` and `reward`.
    ///
    /// # Errors
    /// If an actor, a service, the Zenoh session or a process cannot be created.
    pub fn start(
        config: &RunConfig,
        run_id: u64,
        log_dir: PathBuf,
        first_incarnation: u32,
        policy: &Policy,
        reward: &RewardModel,
    ) -> Result<Self> {
        if config.actors.processes {
            let parts = WeightsParts::new(config, policy, reward)?;
            let local = config.actors.local_actors();
            return Self::processes(config, run_id, local, log_dir, first_incarnation, parts);
        }
        let a = &config.actors;
        let actors = (0..a.batches_per_iteration())
            .map(|i| {
                Actor::new(
                    i as u32,
                    &config.env,
                    a.envs_per_actor,
                    a.steps_per_env,
                    actor_seed(config.seed, first_incarnation),
                    policy.clone(),
                    reward.clone(),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::threads(actors, run_id, first_incarnation))
    }

    /// Creates the run's iceoryx2 services (and its Zenoh session if configured), then
    /// spawns `local` actor processes that log into `log_dir`.
    ///
    /// # Errors
    /// If a service, the Zenoh session or a process cannot be created.
    pub fn processes(
        config: &RunConfig,
        run_id: u64,
        local: usize,
        log_dir: PathBuf,
        first_incarnation: u32,
        parts: WeightsParts,
    ) -> Result<Self> {
        let run = run_key(run_id);
        let node = ShmNode::create(&format!("llpm-learner-{run}"))?;
        llpm_transport::shm::cleanup_dead_nodes(node.config());
        let sizes = ServiceSizes::for_actors(local.max(config.actors.actors));
        let receiver = RolloutReceiver::create(&node, &run, sizes)?;
        let bytes: usize = parts.slices().iter().map(|p| p.len()).sum();
        let weights = WeightsSender::create(&node, &run, sizes, bytes.next_power_of_two())?;
        let remote = match &config.transport.zenoh {
            Some(zc) => {
                let session = NetSession::open(zc, &run)
                    .with_context(|| format!("opening the learner's Zenoh session ({zc:?})"))?;
                let weights = session.weights_publisher()?;
                let (tx, inbox) = mpsc::channel();
                let rollouts = session.subscribe_rollouts(move |_actor, payload| {
                    let mut bytes = Vec::new();
                    payload.copy_into(&mut bytes);
                    let _ = tx.send(bytes);
                })?;
                tracing::info!(
                    "remote actors can join with `llpm actor --run {run} --zenoh <endpoint> --id <n>` (learner listens on {:?})",
                    zc.listen
                );
                Some(Remote {
                    session,
                    weights,
                    _rollouts: rollouts,
                    inbox,
                    encoded: Vec::new(),
                })
            }
            None => None,
        };
        let supervisor = Supervisor::spawn(local, &run, log_dir, first_incarnation)?;
        let t = &config.transport;
        Ok(Self {
            kind: Kind::Processes(Box::new(Processes {
                node,
                receiver,
                weights,
                remote,
                supervisor,
                run_id,
                version: 0,
                request: 0,
                parts,
                admission: Admission::new(config.actors.max_lag),
                stall_timeout: Duration::from_secs_f64(t.stall_timeout_s.max(0.1)),
                start_timeout: Duration::from_secs_f64(t.start_timeout_s.max(1.0)),
                started: Instant::now(),
                any_accepted: false,
            })),
            held: Vec::new(),
            counters: Counters::default(),
            run_id,
            version: 0,
        })
    }

    /// The transport's counts so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Continues counting from `counters` (those of a checkpoint).
    pub fn continue_counters(&mut self, counters: Counters) {
        self.counters = counters;
    }

    /// The highest actor incarnation used so far.
    pub fn max_incarnation(&self) -> u32 {
        match &self.kind {
            Kind::Processes(p) => p.supervisor.max_incarnation(),
            Kind::Threads { incarnation, .. } => *incarnation,
        }
    }

    /// True once SIGINT or SIGTERM reached the process.
    pub fn termination_requested(&self) -> bool {
        match &self.kind {
            Kind::Processes(p) => p.node.termination_requested(),
            Kind::Threads { .. } => false,
        }
    }

    /// Hands weights version `version` to every actor.
    ///
    /// # Errors
    /// If the weights cannot be published or do not fit the actors.
    pub fn publish(
        &mut self,
        version: u64,
        policy: &Policy,
        reward: &RewardModel,
        reward_changed: bool,
    ) -> Result<()> {
        self.held.clear();
        self.version = version;
        match &mut self.kind {
            Kind::Threads { actors, .. } => {
                if version > 0 {
                    for actor in actors {
                        actor.set_weights(policy.clone(), reward.clone())?;
                    }
                }
                Ok(())
            }
            Kind::Processes(p) => {
                p.parts.set_policy(policy)?;
                if reward_changed {
                    p.parts.set_reward(reward)?;
                }
                p.version = version;
                p.admission.set_version(version);
                p.request = 0;
                p.send(WeightsKind::Weights)
            }
        }
    }

    /// Collects `need` validated batches for the current version (or up to `max_lag`
    /// versions older) and returns them, ordered by actor, incarnation and sequence number
    /// so that a run is reproducible.
    ///
    /// # Errors
    /// [`Interrupted`] on SIGINT/SIGTERM; a timeout if no actor delivers; transport failures.
    pub fn gather(&mut self, need: usize, expect: &RolloutExpect) -> Result<Vec<RolloutBatch<'_>>> {
        match &mut self.kind {
            Kind::Threads {
                actors,
                bodies,
                headers,
                ..
            } => {
                let (run_id, version) = (self.run_id, self.version);
                *headers = std::thread::scope(|scope| {
                    let handles: Vec<_> = actors
                        .iter_mut()
                        .zip(bodies.iter_mut())
                        .map(|(actor, body)| {
                            scope.spawn(move || actor.collect(run_id, version, body))
                        })
                        .collect();
                    handles
                        .into_iter()
                        .map(|h| h.join().expect("actor thread panicked"))
                        .collect::<Result<Vec<_>, _>>()
                })?;
                self.counters.received += headers.len() as u64;
                self.counters.accepted += headers.len() as u64;
                let (headers, bodies) = (&*headers, &*bodies);
                headers
                    .iter()
                    .zip(bodies)
                    .map(|(h, b)| RolloutBatch::parse(*h, b, expect))
                    .collect::<Result<Vec<_>, _>>()
                    .context("a rollout batch failed validation")
            }
            Kind::Processes(p) => {
                let (wall, cpu) = (Instant::now(), cpu_seconds().unwrap_or(0.0));
                let filled = p.fill(need, expect, &mut self.held, &mut self.counters);
                self.counters.wait_s += wall.elapsed().as_secs_f64();
                self.counters.wait_cpu_s += cpu_seconds().unwrap_or(0.0) - cpu;
                filled?;
                self.held.sort_by_key(|h| {
                    let hd = h.header();
                    (hd.actor_id, hd.incarnation, hd.batch_seq)
                });
                self.held
                    .iter()
                    .map(|h| RolloutBatch::parse(h.header(), h.body(), expect))
                    .collect::<Result<Vec<_>, _>>()
                    .context("a held rollout batch failed validation")
            }
        }
    }

    /// Tells every actor to finish, waits for the local processes (killing any that do not
    /// exit within `timeout`) and returns the final counts.
    pub fn shutdown(mut self, timeout: Duration) -> Counters {
        self.held.clear();
        if let Kind::Processes(p) = &mut self.kind {
            if let Err(err) = p.send(WeightsKind::Shutdown) {
                tracing::warn!("sending the shutdown message: {err:#}");
            }
            let killed = p.stop_actors(timeout);
            if killed > 0 {
                tracing::warn!("{killed} actor(s) did not exit within {timeout:?} and were killed");
            }
        }
        self.counters
    }
}

impl Processes {
    /// Waits up to `timeout` for the local actors to exit after a shutdown message, then
    /// kills the rest; returns how many were killed. Meanwhile it keeps taking (and
    /// dropping) rollouts, so that an actor blocked on a full buffer can finish its send, and
    /// connects late subscribers so that a just-restarted actor also sees the shutdown.
    fn stop_actors(&mut self, timeout: Duration) -> usize {
        let (receiver, weights) = (&self.receiver, &self.weights);
        self.supervisor.shutdown(timeout, || {
            while let Ok(Some(_)) = receiver.receive() {}
            weights.update_connections();
        })
    }

    fn send(&mut self, kind: WeightsKind) -> Result<()> {
        let header = self
            .parts
            .header(self.run_id, self.version, self.request, kind);
        self.weights.publish(&header, self.parts.slices())?;
        if let Some(remote) = &mut self.remote {
            weights::encode(&header, self.parts.slices(), &mut remote.encoded);
            remote.weights.put(&remote.encoded)?;
        }
        Ok(())
    }

    /// Asks every actor for one more batch of the current version.
    fn request_more(&mut self, counters: &mut Counters, why: &str) -> Result<()> {
        self.request += 1;
        counters.requests += 1;
        tracing::warn!(
            "{why}: asking the actors for more batches of version {} (request {})",
            self.version,
            self.request
        );
        self.send(WeightsKind::Weights)
    }

    /// Accepts `held` if [`Admission`] does (validating it first); counts and logs it either way.
    fn admit(
        &mut self,
        held: Held,
        remote: bool,
        expect: &RolloutExpect,
        out: &mut Vec<Held>,
        counters: &mut Counters,
    ) {
        let h = held.header();
        let validation = RolloutBatch::parse(h, held.body(), expect)
            .map(|_| ())
            .map_err(|e| e.to_string());
        let verdict = self.admission.admit(&h, remote, validation, counters);
        let source = if remote { "remote" } else { "local" };
        if verdict.lost > 0 {
            tracing::warn!(
                "{} batch(es) of {source} actor {} (incarnation {}) never arrived",
                verdict.lost,
                h.actor_id,
                h.incarnation
            );
        }
        match verdict.outcome {
            Ok(_) => {
                self.any_accepted = true;
                out.push(held);
            }
            Err(Refusal::Stale) => tracing::debug!(
                "stale rollout of actor {} (version {}, learner at {})",
                h.actor_id,
                h.policy_version,
                self.version
            ),
            Err(why) => tracing::warn!(
                "dropped a {source} rollout of actor {} (incarnation {}, batch {}, version {}): {why}",
                h.actor_id,
                h.incarnation,
                h.batch_seq,
                h.policy_version
            ),
        }
    }

    fn fill(
        &mut self,
        need: usize,
        expect: &RolloutExpect,
        held: &mut Vec<Held>,
        counters: &mut Counters,
    ) -> Result<()> {
        let mut last_progress = Instant::now();
        let mut stalls = 0;
        let wait = if self.remote.is_some() {
            Duration::from_millis(20)
        } else {
            Duration::from_millis(200)
        };
        while held.len() < need {
            let before = held.len();
            while held.len() < need {
                let Some(sample) = self.receiver.receive()? else {
                    break;
                };
                self.admit(Held::Shm(sample), false, expect, held, counters);
            }
            while held.len() < need {
                let Some(bytes) = self.remote.as_ref().and_then(|r| r.inbox.try_recv().ok()) else {
                    break;
                };
                let mut body = Vec::new();
                match decode_rollout(&bytes, &mut body) {
                    Ok(header) => {
                        self.admit(Held::Owned(header, body), true, expect, held, counters)
                    }
                    Err(err) => {
                        counters.received += 1;
                        counters.rejected += 1;
                        tracing::warn!("dropped a remote rollout: {err}");
                    }
                }
            }
            if held.len() >= need {
                break;
            }
            if held.len() > before {
                last_progress = Instant::now();
                stalls = 0;
            }
            if self.node.termination_requested() {
                return Err(Interrupted.into());
            }
            let restarts = self.supervisor.poll()?;
            if !restarts.is_empty() {
                // Free the dead processes' ports and memory for their successors.
                llpm_transport::shm::cleanup_dead_nodes(self.node.config());
                counters.restarts += restarts.len() as u64;
                self.request_more(counters, &format!("actor(s) {restarts:?} died"))?;
                last_progress = Instant::now();
            }
            if !self.any_accepted && self.started.elapsed() > self.start_timeout {
                bail!(
                    "no actor delivered a rollout within {:?} of the start (transport.start_timeout_s); see the actors' log lines above",
                    self.start_timeout
                );
            }
            if self.any_accepted && last_progress.elapsed() > self.stall_timeout {
                stalls += 1;
                if stalls > MAX_STALLS {
                    bail!(
                        "no rollout arrived for {MAX_STALLS} × transport.stall_timeout_s ({:?}) although the actors were asked again each time: they are alive but stuck, or the remote actors left",
                        self.stall_timeout
                    );
                }
                self.request_more(counters, "no rollout arrived for transport.stall_timeout_s")?;
                last_progress = Instant::now();
            }
            self.weights.update_connections();
            self.receiver.wait(wait)?;
        }
        Ok(())
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        // Also on an error path: tell the actors (local and remote) that the run is over and
        // give them a moment to finish their logs before the supervisor kills the rest.
        let _ = self.send(WeightsKind::Shutdown);
        self.stop_actors(Duration::from_secs(2));
        if let Some(r) = &self.remote {
            tracing::debug!("closing Zenoh session {}", r.session.zid());
        }
    }
}
