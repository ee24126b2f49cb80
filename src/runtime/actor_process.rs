//! `llpm actor`: one actor process. It gets the run config and the weights from the learner
//! (iceoryx2 on this host, or Zenoh from another machine), steps its envs, computes the
//! reward locally and sends one rollout batch per weights version (or continuously when the
//! run accepts lagged batches), recording its finished episodes to MCAP.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use llpm_actors::Actor;
use llpm_transport::net::{NetSession, ZenohConfig};
use llpm_transport::record::{now_ns, ChannelId, Recorder};
use llpm_transport::shm::{RolloutSender, ShmNode, WeightsReceiver};
use llpm_transport::{encode_rollout, WeightsHeader, WeightsKind, WeightsMsg, EPISODE_RECORD};
use serde_json::json;

use super::weights_codec::{read_config, read_models};
use super::{actor_seed, parse_run_key};

/// Where an actor process gets its weights from and sends its batches to.
#[derive(Debug, Clone)]
pub enum Link {
    /// iceoryx2 services of the run on this host.
    Shm,
    /// A Zenoh session connecting to the learner (or a router).
    Zenoh(ZenohConfig),
}

/// The options of one actor process.
#[derive(Debug, Clone)]
pub struct ActorOptions {
    /// Run key (hex run id).
    pub run: String,
    /// Actor id.
    pub id: u32,
    /// Restart count of this slot.
    pub incarnation: u32,
    /// Exit when this process is no longer the parent (the learner died).
    pub parent_pid: Option<u32>,
    /// Where `actor-<id>.mcap` goes.
    pub log_dir: PathBuf,
    /// How to reach the learner.
    pub link: Link,
    /// How long to wait for the learner's first weights.
    pub wait: Duration,
    /// Stop after this many batches (0: until the run ends).
    pub max_batches: u64,
}

enum Source {
    Shm(Box<WeightsReceiver>),
    Zenoh {
        inbox: mpsc::Receiver<Vec<u8>>,
        _sub: llpm_transport::net::Subscription,
    },
}

enum Sink {
    Shm(Box<RolloutSender>),
    Zenoh(llpm_transport::net::BytesPublisher, Vec<f32>, Vec<u8>),
}

/// Runs an actor until the learner shuts the run down, the learner dies, or a signal.
///
/// # Errors
/// If the learner's services cannot be reached or a message cannot be used.
pub fn run(opts: ActorOptions) -> Result<()> {
    let run_id = parse_run_key(&opts.run)?;
    let id = opts.id;
    // The node also installs the SIGINT/SIGTERM handling that `termination_requested` reads.
    let node = ShmNode::create(&format!("llpm-actor-{id}-{}", opts.run))?;
    let mut session = None;
    let source = match &opts.link {
        Link::Shm => match WeightsReceiver::open(&node, &opts.run, opts.wait) {
            Ok(rx) => Source::Shm(Box::new(rx)),
            // Ctrl-C while waiting for the learner is a normal way to leave.
            Err(_) if node.termination_requested() => return Ok(()),
            Err(err) => {
                return Err(err).with_context(|| format!("actor {id}: joining run {}", opts.run))
            }
        },
        Link::Zenoh(zc) => {
            let s = NetSession::open(zc, &opts.run)
                .with_context(|| format!("actor {id}: opening the Zenoh session {zc:?}"))?;
            let (tx, inbox) = mpsc::channel();
            let sub = s.subscribe_weights(move |payload| {
                let mut bytes = Vec::new();
                payload.copy_into(&mut bytes);
                let _ = tx.send(bytes);
            })?;
            session = Some(s);
            Source::Zenoh { inbox, _sub: sub }
        }
    };
    let mut state = State {
        node,
        session,
        max_lag: 0,
        with_version: 0,
        last_message: Instant::now(),
        last_fetch: Instant::now(),
        opts: opts.clone(),
        run_id,
        actor: None,
        sink: None,
        recorder: None,
        episodes: None,
        last: None,
        policy_version: None,
        sent: 0,
        rejected: 0,
        bytes: Vec::new(),
    };
    let start = Instant::now();
    if let Some(session) = &state.session {
        // A late joiner asks for the current weights instead of waiting for the next version.
        let deadline = start + opts.wait;
        while Instant::now() < deadline && state.last.is_none() {
            if let Some(bytes) = session.fetch_weights(Duration::from_secs(2))? {
                if state.take_encoded(bytes)? {
                    return state.finish();
                }
                break;
            }
        }
    }
    loop {
        if state.node.termination_requested() {
            tracing::info!("actor {id}: termination signal, exiting");
            break;
        }
        if let Some(parent) = opts.parent_pid {
            if std::os::unix::process::parent_id() != parent {
                tracing::warn!("actor {id}: the learner (pid {parent}) is gone, exiting");
                break;
            }
        }
        // An actor nobody supervises leaves when its learner falls silent.
        if opts.parent_pid.is_none()
            && state.last.is_some()
            && state.last_message.elapsed() > opts.wait
        {
            tracing::warn!(
                "actor {id}: no weights from the learner for {:?}, leaving",
                opts.wait
            );
            break;
        }
        if state.last.is_none() && start.elapsed() > opts.wait {
            bail!(
                "actor {id}: no weights from the learner of run {} within {:?}",
                opts.run,
                opts.wait
            );
        }
        // The newest message, if any.
        let step = match &source {
            Source::Shm(rx) => {
                // Keep the newest valid message; a bad one is counted and skipped.
                let mut newest: Option<WeightsHeader> = None;
                let mut body = std::mem::take(&mut state.bytes);
                let (run_id, id) = (state.run_id, opts.id);
                let mut rejected = 0;
                let mut last_message = state.last_message;
                rx.drain(|header, payload| {
                    match WeightsMsg::parse(*header, payload, Some(run_id)) {
                        Ok(_) if newest.is_none_or(|n| n.kind != WeightsKind::Shutdown as u32) => {
                            last_message = Instant::now();
                            newest = Some(*header);
                            body.clear();
                            body.extend_from_slice(payload);
                        }
                        Ok(_) => {}
                        Err(err) => {
                            rejected += 1;
                            tracing::warn!("actor {id}: dropped a weights message: {err}");
                        }
                    }
                })?;
                state.rejected += rejected;
                state.last_message = last_message;
                state.bytes = body;
                match newest {
                    Some(h) => state.handle(h)?,
                    None => Step::Idle,
                }
            }
            Source::Zenoh { inbox, .. } => {
                let mut newest = None;
                while let Ok(bytes) = inbox.try_recv() {
                    newest = Some(bytes);
                    state.last_message = Instant::now();
                }
                match newest {
                    Some(bytes) => {
                        state.bytes = bytes;
                        state.handle_encoded()?
                    }
                    None => Step::Idle,
                }
            }
        };
        match step {
            Step::Stop => break,
            Step::Collect => state.collect()?,
            // Lagged mode: keep collecting with the weights at hand, at most `max_lag + 1`
            // batches per version (older ones would be dropped by the learner anyway).
            Step::Idle if state.may_collect_again() => state.collect()?,
            Step::Idle => {
                let timeout = Duration::from_millis(200);
                match &source {
                    Source::Shm(rx) => {
                        rx.wait(timeout)?;
                    }
                    Source::Zenoh { inbox, .. } => {
                        // A put that races the subscriber's announcement is lost: when idle
                        // for a while, ask the learner's queryable for the latest weights.
                        if state.last_message.elapsed() > Duration::from_secs(1)
                            && state.last_fetch.elapsed() > Duration::from_secs(1)
                        {
                            state.last_fetch = Instant::now();
                            if let Some(session) = &state.session {
                                if let Some(bytes) =
                                    session.fetch_weights(Duration::from_millis(500))?
                                {
                                    // The learner answered: it is alive.
                                    state.last_message = Instant::now();
                                    if state.take_encoded(bytes)? {
                                        break;
                                    }
                                }
                            }
                        }
                        if let Ok(bytes) = inbox.recv_timeout(timeout) {
                            state.last_message = Instant::now();
                            if state.take_encoded(bytes)? {
                                break;
                            }
                        }
                    }
                }
            }
        }
        if opts.max_batches > 0 && state.sent >= opts.max_batches {
            tracing::info!("actor {id}: sent {} batches, leaving", state.sent);
            break;
        }
    }
    state.finish()
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Collect,
    Idle,
    Stop,
}

struct State {
    node: ShmNode,
    session: Option<NetSession>,
    opts: ActorOptions,
    run_id: u64,
    actor: Option<Actor>,
    sink: Option<Sink>,
    recorder: Option<Recorder>,
    episodes: Option<ChannelId>,
    /// (version, request) of the last weights collected with.
    last: Option<(u64, u64)>,
    policy_version: Option<u64>,
    sent: u64,
    rejected: u64,
    bytes: Vec<u8>,
    /// `[actors] max_lag` of the run.
    max_lag: u64,
    /// Batches sent with the current policy version.
    with_version: u64,
    last_message: Instant,
    /// When the learner's queryable was last asked.
    last_fetch: Instant,
}

impl State {
    fn may_collect_again(&self) -> bool {
        self.actor.is_some() && self.max_lag > 0 && self.with_version <= self.max_lag
    }

    /// Validates and applies the Zenoh-encoded message `bytes` and collects if it asks for
    /// a batch; true if it is the shutdown.
    fn take_encoded(&mut self, bytes: Vec<u8>) -> Result<bool> {
        self.bytes = bytes;
        match self.handle_encoded()? {
            Step::Stop => return Ok(true),
            Step::Collect => self.collect()?,
            Step::Idle => {}
        }
        Ok(false)
    }

    /// Validates and applies the Zenoh-encoded message in `self.bytes`.
    fn handle_encoded(&mut self) -> Result<Step> {
        self.handle_with(|bytes, run_id| WeightsMsg::decode(bytes, Some(run_id)))
    }

    /// Validates and applies the message of `header` whose body is in `self.bytes`.
    fn handle(&mut self, header: WeightsHeader) -> Result<Step> {
        self.handle_with(|bytes, run_id| WeightsMsg::parse(header, bytes, Some(run_id)))
    }

    fn handle_with(
        &mut self,
        parse: impl for<'a> FnOnce(&'a [u8], u64) -> Result<WeightsMsg<'a>, llpm_transport::WireError>,
    ) -> Result<Step> {
        let bytes = std::mem::take(&mut self.bytes);
        let step = match parse(&bytes, self.run_id) {
            Ok(msg) => self.apply(&msg),
            Err(err) => {
                self.rejected += 1;
                tracing::warn!("actor {}: dropped a weights message: {err}", self.opts.id);
                Ok(Step::Idle)
            }
        };
        self.bytes = bytes;
        step
    }

    fn apply(&mut self, msg: &WeightsMsg<'_>) -> Result<Step> {
        if msg.kind == WeightsKind::Shutdown {
            return Ok(Step::Stop);
        }
        let key = (msg.header.version, msg.header.request);
        if self.last == Some(key) {
            return Ok(Step::Idle);
        }
        if self.policy_version != Some(msg.header.version) || self.actor.is_none() {
            let (policy, reward) = read_models(msg)?;
            match &mut self.actor {
                Some(actor) => actor.set_weights(policy, reward)?,
                None => self.build(msg, policy, reward)?,
            }
            self.policy_version = Some(msg.header.version);
            self.with_version = 0;
        }
        self.last = Some(key);
        Ok(Step::Collect)
    }

    fn build(
        &mut self,
        msg: &WeightsMsg<'_>,
        policy: llpm_nn::Policy,
        reward: llpm_proxy::RewardModel,
    ) -> Result<()> {
        let config = read_config(msg)?;
        let id = self.opts.id;
        let seed = actor_seed(config.seed, self.opts.incarnation);
        let actor = Actor::new(
            id,
            &config.env,
            config.actors.envs_per_actor,
            config.actors.steps_per_env,
            seed,
            policy,
            reward,
        )
        .with_context(|| format!("actor {id}: building from the run config"))?;
        let layout = actor.layout();
        self.sink = Some(match &self.opts.link {
            Link::Shm => Sink::Shm(Box::new(RolloutSender::open(
                &self.node,
                &self.opts.run,
                layout,
            )?)),
            Link::Zenoh(_) => {
                let session = self.session.as_ref().context("no Zenoh session")?;
                let publisher = session.rollout_publisher(id)?;
                // A put before the learner's subscriber is known would be lost.
                if !publisher.wait_for_subscribers(self.opts.wait) {
                    bail!(
                        "actor {id}: no learner subscribed to {} within {:?}",
                        publisher.key(),
                        self.opts.wait
                    );
                }
                Sink::Zenoh(publisher, vec![0.0; layout.body_len()], Vec::new())
            }
        });
        self.max_lag = config.actors.max_lag;
        std::fs::create_dir_all(&self.opts.log_dir)
            .with_context(|| format!("creating the log directory {:?}", self.opts.log_dir))?;
        // A restarted actor keeps its predecessor's log: one file per incarnation.
        let name = match self.opts.incarnation {
            0 => format!("actor-{id}.mcap"),
            r => format!("actor-{id}-{r}.mcap"),
        };
        let path = crate::files::fresh_path(&self.opts.log_dir.join(name));
        let mut recorder = Recorder::create(&path, "llpm")?;
        self.episodes = Some(recorder.channel(
            &format!("/actor/{id}/episodes"),
            "llpm.Episode",
            &json!({
                "type": "object",
                "properties": {
                    "policy_version": {"type": "integer"},
                    "incarnation": {"type": "integer"},
                    "task_return": {"type": "number"},
                    "length": {"type": "number"},
                    "reward_return": {"type": "number"}
                }
            }),
        )?);
        self.recorder = Some(recorder);
        tracing::debug!(
            "actor {id} (incarnation {}) collecting {} × {} steps of {}",
            self.opts.incarnation,
            layout.envs,
            layout.steps,
            config.env.name.as_str()
        );
        self.actor = Some(actor);
        Ok(())
    }

    fn collect(&mut self) -> Result<()> {
        let (Some(actor), Some(sink), Some((version, _))) =
            (self.actor.as_mut(), self.sink.as_mut(), self.last)
        else {
            return Ok(());
        };
        let version = self.policy_version.unwrap_or(version);
        let (run_id, incarnation) = (self.run_id, self.opts.incarnation);
        let mut episodes = Vec::new();
        let mut write = |body: &mut [f32]| {
            let mut header = actor.collect(run_id, version, body)?;
            header.incarnation = incarnation;
            let layout = header.layout();
            let start = layout.body_len() - layout.episode_capacity() * EPISODE_RECORD;
            episodes.extend_from_slice(
                &body[start..start + header.episode_count as usize * EPISODE_RECORD],
            );
            Ok::<_, llpm_actors::ActorError>(header)
        };
        match sink {
            Sink::Shm(tx) => tx
                .send_with(&mut write)
                .map_err(|e| anyhow::anyhow!("{e}"))?,
            Sink::Zenoh(publisher, body, bytes) => {
                let header = write(body)?;
                encode_rollout(&header, body, bytes);
                publisher.put(bytes)?;
            }
        }
        self.sent += 1;
        self.with_version += 1;
        if let (Some(rec), Some(ch)) = (self.recorder.as_mut(), self.episodes) {
            let t = now_ns();
            for e in episodes.chunks_exact(EPISODE_RECORD) {
                rec.write(
                    ch,
                    t,
                    &json!({
                        "policy_version": version,
                        "incarnation": incarnation,
                        "task_return": e[0],
                        "length": e[1],
                        "reward_return": e[2],
                    }),
                )?;
            }
        }
        Ok(())
    }

    fn finish(mut self) -> Result<()> {
        if let Some(rec) = self.recorder.take() {
            rec.finish()?;
        }
        tracing::debug!(
            "actor {}: sent {} batches, dropped {} bad weights messages",
            self.opts.id,
            self.sent,
            self.rejected
        );
        Ok(())
    }
}
