//! [`Collector`]: how the learner gets its rollout batches. The caller chooses the media once
//! (`llpm actor` processes over iceoryx2 or actor threads over the in-process transport, plus
//! remote actors over Zenoh) and hands them over as [`Media`]; from then on there is one loop
//! over [`RolloutSource`]s and [`WeightsSink`]s.
//!
//! Every batch is validated on receipt (shape, values, the env's observation ranges, and for
//! a remote batch that its header names the actor of its key) and judged by [`Admission`]; a
//! bad one is counted as rejected, logged with its reason and dropped.

use std::time::{Duration, Instant};

use llpm_nn::Policy;
use llpm_proxy::RewardModel;
use llpm_transport::net::NetSession;
use llpm_transport::roles::{HeldBatch, Incoming, RolloutSource, WeightsSink};
use llpm_transport::signing::WeightsSigner;
use llpm_transport::{RolloutBatch, RolloutExpect, WeightsKind};

use super::admission::{Admission, Refusal};
use super::asks::LaggedAsks;
use super::config::IntakeConfig;
use super::counters::Counters;
use super::error::{IntakeError, Interrupted};
use super::local_actors::LocalActors;
use super::sizes::{shares, waiting_limit, waiting_per_sender};
use super::take::TakeRule;
use super::waiting::Waiting;
use super::waiting::NEWCOMER_GRACE;
use super::weights_parts::WeightsParts;
use crate::process_stats::cpu_seconds;

/// One call of `take_waiting` reads at most this many times the waiting limit.
mod receive;

const READS_PER_LIMIT: usize = 4;

/// Repeated requests without any batch after which the learner gives up.
const MAX_STALLS: u32 = 3;

/// The media a collector works over, chosen and started by the caller.
pub struct Media {
    /// Where rollouts come from (iceoryx2 or in-process for the local actors, Zenoh for remote
    /// ones).
    pub sources: Vec<Box<dyn RolloutSource>>,
    /// Where weights go, on the same media.
    pub sinks: Vec<Box<dyn WeightsSink>>,
    /// The actors the learner started itself.
    pub local: Box<dyn LocalActors>,
    /// The Zenoh session of the remote actors, kept open for the run.
    pub session: Option<NetSession>,
}

/// The learner's source of rollout batches and outlet of weights.
pub struct Collector {
    sources: Vec<Box<dyn RolloutSource>>,
    sinks: Vec<Box<dyn WeightsSink>>,
    local: Box<dyn LocalActors>,
    session: Option<NetSession>,
    parts: WeightsParts,
    signer: WeightsSigner,
    admission: Admission,
    counters: Counters,
    held: Vec<HeldBatch>,
    /// Admissible batches not trained on yet (kept across versions: lagged batches).
    waiting: Waiting,
    /// How many batches one read of the sources may leave waiting.
    waiting_limit: usize,
    run_id: u64,
    version: u64,
    request: u64,
    stall_timeout: Duration,
    start_timeout: Duration,
    started: Instant,
    any_accepted: bool,
    /// Remote rollouts the bounded Zenoh queue dropped, as last logged.
    dropped_unread: u64,
    /// Local actor slots started, and of those retired (they died too often).
    local_slots: usize,
    retired: usize,
    /// Batches accepted since the last weights message (version or request).
    accepted_since_send: usize,
    /// When a lagged iteration asks the actors again.
    asks: LaggedAsks,
    /// Which batches an iteration trains on (`[actors] take`).
    take: TakeRule,
    /// The env's observation ranges, one per entry (empty: none).
    obs_range: Vec<(f32, f32)>,
}

impl Collector {
    /// A collector over `media`, whose actors were just started, for a run of `config`: the
    /// first weights are `parts` (published by [`Collector::publish`]), every weights message
    /// is signed by `signer`.
    pub fn new(
        config: &IntakeConfig,
        run_id: u64,
        media: Media,
        parts: WeightsParts,
        signer: WeightsSigner,
    ) -> Self {
        Self {
            sources: media.sources,
            sinks: media.sinks,
            local: media.local,
            session: media.session,
            parts,
            signer,
            admission: Admission::new(config.max_lag),
            counters: Counters::default(),
            held: Vec::new(),
            waiting: Waiting::new(waiting_per_sender(config), shares(config)),
            waiting_limit: waiting_limit(config),
            run_id,
            version: 0,
            request: 0,
            stall_timeout: Duration::from_secs_f64(config.stall_timeout_s.max(0.1)),
            start_timeout: Duration::from_secs_f64(config.start_timeout_s.max(1.0)),
            started: Instant::now(),
            any_accepted: false,
            dropped_unread: 0,
            local_slots: config.local_slots,
            retired: 0,
            accepted_since_send: 0,
            asks: LaggedAsks::new(config, Instant::now()),
            take: TakeRule::new(config),
            obs_range: config.obs_range.clone(),
        }
    }

    /// The transport's counts so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The counts as a checkpoint keeps them: the batches still waiting, which a resumed run
    /// will not have, counted as stale (so that `received = accepted + stale + rejected`).
    pub fn settled_counters(&self) -> Counters {
        let mut c = self.counters;
        self.admission.expired(self.waiting.len(), &mut c);
        c
    }

    /// Continues counting from `counters` (those of a checkpoint).
    pub fn continue_counters(&mut self, counters: Counters) {
        self.counters = counters;
    }

    /// The highest actor incarnation used so far.
    pub fn max_incarnation(&self) -> u32 {
        self.local.max_incarnation()
    }

    /// True once SIGINT or SIGTERM reached the process (learners with actor processes).
    pub fn termination_requested(&self) -> bool {
        self.local.termination_requested()
    }

    /// Hands weights version `version` to every actor; `reward_changed` says whether the
    /// reward model part must be serialised again.
    ///
    /// # Errors
    /// If the weights cannot be serialised or published.
    pub fn publish(
        &mut self,
        version: u64,
        policy: &Policy,
        reward: &RewardModel,
        reward_changed: bool,
    ) -> Result<(), IntakeError> {
        self.held.clear();
        self.take.new_round(version);
        self.asks.new_round();
        self.parts.set_policy(policy)?;
        if reward_changed {
            self.parts.set_reward(reward)?;
        }
        self.version = version;
        self.admission.set_version(version);
        self.waiting.new_round();
        let expired = self
            .waiting
            .expire_below(self.admission.oldest_admissible());
        self.admission.expired(expired, &mut self.counters);
        self.request = 0;
        self.send(WeightsKind::Weights)
    }

    /// Collects `need` accepted batches of the current version (or up to `max_lag` versions
    /// older) — with `take = "all"` every batch the fleet delivers for it, at least `need` —
    /// and returns them validated, ordered by actor, incarnation and sequence number so that
    /// a run is reproducible.
    ///
    /// # Errors
    /// [`Interrupted`] on SIGINT/SIGTERM; a timeout if no actor delivers; transport failures.
    pub fn gather(
        &mut self,
        need: usize,
        expect: &RolloutExpect,
    ) -> Result<Vec<RolloutBatch<'_>>, IntakeError> {
        let (wall, cpu) = (Instant::now(), cpu_seconds().unwrap_or(0.0));
        let filled = self.fill(need, expect);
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
            .map_err(IntakeError::Held)
    }

    /// Tells every actor to finish, waits for the local ones (killing processes that do not
    /// exit within `timeout`) and returns the final counts.
    pub fn shutdown(mut self, timeout: Duration) -> Counters {
        self.held.clear();
        // Batches still waiting when the run ends were collected for nothing: stale.
        self.admission
            .expired(self.waiting.len(), &mut self.counters);
        self.waiting.clear();
        if let Err(err) = self.send(WeightsKind::Shutdown) {
            tracing::warn!("sending the shutdown message: {err:#}");
        }
        let left = self.stop_actors(timeout);
        if left > 0 {
            tracing::warn!("{left} actor(s) did not exit within {timeout:?} and were stopped");
        }
        self.counters
    }

    /// Waits up to `timeout` for the local actors to end after a shutdown message. Meanwhile
    /// it keeps taking (and dropping) rollouts, so that an actor blocked on a full buffer can
    /// finish its send, and connects late subscribers so that a just-restarted actor also
    /// sees the shutdown.
    fn stop_actors(&mut self, timeout: Duration) -> usize {
        let (sources, sinks) = (&mut self.sources, &self.sinks);
        self.local.shutdown(timeout, &mut || {
            for source in sources.iter_mut() {
                while let Ok(Some(_)) = source.try_next() {}
            }
            for sink in sinks {
                sink.update_connections();
            }
        })
    }

    fn send(&mut self, kind: WeightsKind) -> Result<(), IntakeError> {
        let mut header = self
            .parts
            .header(self.run_id, self.version, self.request, kind);
        self.signer.sign(&mut header);
        for sink in &mut self.sinks {
            sink.publish(&header, self.parts.slices())?;
        }
        self.accepted_since_send = 0;
        self.asks.sent(Instant::now());
        Ok(())
    }

    /// Asks every actor for one more batch of the current version.
    fn request_more(&mut self, why: &str) -> Result<(), IntakeError> {
        tracing::warn!(
            "{why}: asking the actors for more batches of version {} (request {})",
            self.version,
            self.request + 1
        );
        self.ask_again()
    }

    /// [`Self::request_more`] without the warning.
    fn ask_again(&mut self) -> Result<(), IntakeError> {
        self.request += 1;
        self.counters.requests += 1;
        self.send(WeightsKind::Weights)
    }

    fn fill(&mut self, need: usize, expect: &RolloutExpect) -> Result<(), IntakeError> {
        let mut last_progress = Instant::now();
        let mut stalls = 0;
        // One medium's wait cannot wake for another's message: poll often when there are two.
        let wait = if self.sources.len() > 1 {
            Duration::from_millis(20)
        } else {
            Duration::from_millis(200)
        };
        let cap = self.take.cap(need);
        let mut full_since: Option<Instant> = None;
        let mut known_since: Option<Instant> = None;
        loop {
            let before = self.held.len();
            // Short of batches a while after a known sender's came: newcomers beyond their
            // share may fill the gap (a fleet whose actors all just joined).
            if self.waiting.took_known() {
                known_since.get_or_insert_with(Instant::now);
            }
            let grace_over = self.held.len() < need
                && known_since.is_some_and(|t| t.elapsed() >= NEWCOMER_GRACE);
            self.take_waiting(cap, grace_over, expect)?;
            if self.held.len() >= need {
                let since = *full_since.get_or_insert_with(Instant::now);
                if self.held.len() >= cap || self.take.complete(self.version, since) {
                    // Lagged: an actor that gave two batches to this iteration has none
                    // ahead for the next; ask for one more, collected during the update.
                    if self.asks.after_full(self.take.took_two_of_one()) {
                        tracing::debug!(
                            "iteration of version {} took two batches of an actor: asking the actors for one more",
                            self.version
                        );
                        self.ask_again()?;
                    }
                    return Ok(());
                }
                // Elastic: the previous iteration's other contributors are on their way.
                self.sources[0].wait(Duration::from_millis(2))?;
                continue;
            }
            if self.held.len() > before {
                last_progress = Instant::now();
                stalls = 0;
            }
            if self.termination_requested() {
                return Err(Interrupted.into());
            }
            // With slots retired, the living actors' one batch each falls short: ask them
            // again as soon as they all delivered.
            let living = self.local_slots - self.retired;
            if self.retired > 0 && self.accepted_since_send >= living {
                tracing::debug!(
                    "{} slot(s) retired: asking the living actors again",
                    self.retired
                );
                self.ask_again()?;
                continue;
            }
            // Lagged and short well after an actor's batch of this version came: that actor
            // is idle, another slow or gone (see `LaggedAsks`).
            let ask_in = self.asks.short_due_in(Instant::now());
            if ask_in.is_some_and(|d| d.is_zero()) {
                tracing::debug!(
                    "iteration of version {} short of batches: asking the actors again",
                    self.version
                );
                self.asks.asked_short();
                self.ask_again()?;
                continue;
            }
            let changes = self.local.poll().map_err(IntakeError::LocalActors)?;
            self.retired += changes.retired.len();
            self.counters.retired += changes.retired.len() as u64;
            if !changes.is_empty() {
                self.counters.restarts += changes.restarted.len() as u64;
                // The successors, and with a slot retired the living actors, make up the
                // batches the dead ones did not send.
                let why = if changes.retired.is_empty() {
                    format!("actor(s) {:?} died", changes.restarted)
                } else {
                    format!("actor slot(s) {:?} retired", changes.retired)
                };
                self.request_more(&why)?;
                last_progress = Instant::now();
            }
            if !self.any_accepted && self.started.elapsed() > self.start_timeout {
                return Err(IntakeError::NoStart {
                    timeout: self.start_timeout,
                });
            }
            if self.any_accepted && last_progress.elapsed() > self.stall_timeout {
                stalls += 1;
                if stalls > MAX_STALLS {
                    return Err(IntakeError::Stalled {
                        stalls: MAX_STALLS,
                        timeout: self.stall_timeout,
                    });
                }
                self.request_more("no rollout arrived for transport.stall_timeout_s")?;
                last_progress = Instant::now();
            }
            for sink in &self.sinks {
                sink.update_connections();
            }
            self.sources[0].wait(ask_in.map_or(wait, |d| d.min(wait)))?;
        }
    }
}

impl Drop for Collector {
    fn drop(&mut self) {
        // Also on an error path: tell the actors (local and remote) that the run is over and
        // give them a moment to finish their logs before the processes are killed.
        let _ = self.send(WeightsKind::Shutdown);
        // Release held samples first: an actor blocked on a full connection can then finish.
        self.held.clear();
        self.waiting.clear();
        self.stop_actors(Duration::from_secs(2));
        if let Some(session) = &self.session {
            tracing::debug!("closing Zenoh session {}", session.zid());
        }
    }
}
