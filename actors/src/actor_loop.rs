//! The actor's loop, written once for every medium: take the newest valid weights message from
//! a [`WeightsSource`], build the actor from the run config it carries (on the first), collect
//! as many batches as its [`Allowance`] grants into a [`RolloutWriter`], and record finished
//! episodes to `actor-ID.mcap`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use llpm_transport::record::{fresh_path, now_ns, ChannelId, Recorder};
use llpm_transport::roles::{RolloutWriter, WeightsSource};
use llpm_transport::signing::Trust;
use llpm_transport::{RolloutLayout, WeightsHeader, WeightsMsg, EPISODE_RECORD};
use serde_json::json;

use crate::allowance::Allowance;
use crate::from_weights::{build_actor, read_models};
use crate::weights_inbox::{Taken, WeightsInbox};
use crate::{Actor, ActorError, ActorLoopError};

/// How long one wait for weights lasts before the loop looks around again.
const IDLE_WAIT: Duration = Duration::from_millis(200);

/// Who an actor is and how it behaves when the learner is slow or silent.
#[derive(Debug, Clone)]
pub struct ActorSpec {
    /// Actor id.
    pub id: u32,
    /// Restart count of this slot.
    pub incarnation: u32,
    /// The run.
    pub run_id: u64,
    /// Where `actor-<id>.mcap` goes.
    pub log_dir: PathBuf,
    /// How long to wait for the first weights; with `leave_when_silent`, also how long the
    /// learner may stay silent before the actor leaves.
    pub wait: Duration,
    /// Leave when the learner is silent for `wait` (an actor nobody supervises).
    pub leave_when_silent: bool,
    /// Stop after this many batches (0: until the run ends).
    pub max_batches: u64,
    /// Whose weights to accept: the learner's key, or (a remote actor told no key) anyone.
    pub trust: Trust,
    /// A pause after each batch sent (fault injection: a slow actor; zero otherwise).
    pub pause_per_batch: Duration,
}

/// What an actor did, when it ends.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ActorReport {
    /// Batches sent.
    pub sent: u64,
    /// Weights messages dropped as invalid.
    pub rejected: u64,
}

/// Runs an actor until the learner's shutdown message, `stop` giving a reason to leave, the
/// learner's silence (see [`ActorSpec::leave_when_silent`]) or `max_batches`. `open_writer`
/// opens the rollout writer once the batch layout is known (from the first weights).
///
/// # Errors
/// No weights within `wait`, an unusable weights message, or a transport failure.
pub fn run_actor<S, W, E>(
    spec: &ActorSpec,
    source: &mut S,
    open_writer: impl FnOnce(RolloutLayout) -> Result<W, E>,
    stop: &dyn Fn() -> Option<String>,
) -> Result<ActorReport, ActorLoopError>
where
    S: WeightsSource + ?Sized,
    W: RolloutWriter,
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    let id = spec.id;
    let mut inbox = WeightsInbox::new(spec.run_id, spec.trust.clone());
    let mut state = State::new(spec);
    let mut open_writer = Some(open_writer);
    let start = Instant::now();
    let mut last_message: Option<Instant> = None;
    loop {
        if let Some(why) = stop() {
            tracing::info!("actor {id}: {why}, exiting");
            break;
        }
        if spec.leave_when_silent && last_message.is_some_and(|t| t.elapsed() > spec.wait) {
            tracing::warn!(
                "actor {id}: no weights from the learner for {:?}, leaving",
                spec.wait
            );
            break;
        }
        if last_message.is_none() && start.elapsed() > spec.wait {
            return Err(ActorLoopError::NoWeights {
                id,
                run_id: spec.run_id,
                wait: spec.wait,
                link: source.link_status(),
            });
        }
        source.drain(&mut |drained| match inbox.offer(drained) {
            Ok(()) => last_message = Some(Instant::now()),
            Err(reason) => tracing::warn!("actor {id}: dropped a weights message: {reason}"),
        })?;
        match inbox.take() {
            Some(Taken::Shutdown) => break,
            Some(Taken::Weights(header)) => state.apply(header, inbox.body(), &mut open_writer)?,
            None => {}
        }
        if state.may_collect() {
            state.collect()?;
            if !spec.pause_per_batch.is_zero() {
                std::thread::sleep(spec.pause_per_batch);
            }
        } else {
            source.wait(IDLE_WAIT)?;
        }
        if spec.max_batches > 0 && state.sent >= spec.max_batches {
            tracing::info!("actor {id}: sent {} batches, leaving", state.sent);
            break;
        }
    }
    let report = ActorReport {
        sent: state.sent,
        rejected: inbox.rejected(),
    };
    state.finish()?;
    tracing::debug!(
        "actor {id}: sent {} batches, dropped {} bad weights messages",
        report.sent,
        report.rejected
    );
    Ok(report)
}

/// The actor once built, with its writer and log.
struct Collecting<W> {
    actor: Actor,
    writer: W,
    recorder: Recorder,
    episodes: ChannelId,
    /// How many batches it may send before the learner's next message.
    allowance: Allowance,
}

struct State<'a, W> {
    spec: &'a ActorSpec,
    collecting: Option<Collecting<W>>,
    /// (version, request) of the last weights collected with.
    last: Option<(u64, u64)>,
    sent: u64,
    scratch: Vec<f32>,
}

impl<'a, W: RolloutWriter> State<'a, W> {
    fn new(spec: &'a ActorSpec) -> Self {
        Self {
            spec,
            collecting: None,
            last: None,
            sent: 0,
            scratch: Vec::new(),
        }
    }

    fn may_collect(&self) -> bool {
        self.collecting
            .as_ref()
            .is_some_and(|c| c.allowance.may_send())
    }

    /// Acts on validated weights: new models for a new version (the whole actor on the
    /// first), and the allowance they grant.
    fn apply<E>(
        &mut self,
        header: WeightsHeader,
        body: &[u8],
        open_writer: &mut Option<impl FnOnce(RolloutLayout) -> Result<W, E>>,
    ) -> Result<(), ActorLoopError>
    where
        E: Into<Box<dyn std::error::Error + Send + Sync>>,
    {
        let key = (header.version, header.request);
        // A learner's keys only grow: the same or an older message is a replay.
        if self.last.is_some_and(|last| key <= last) {
            return Ok(());
        }
        let msg = WeightsMsg::parse(header, body, Some(self.spec.run_id))?;
        let new_version = self.last.is_none_or(|(v, _)| v != header.version);
        if new_version || self.collecting.is_none() {
            match &mut self.collecting {
                Some(c) => {
                    let (policy, reward) = read_models(&msg)?;
                    c.actor.set_weights(policy, reward).map_err(|source| {
                        ActorLoopError::Weights {
                            id: self.spec.id,
                            source,
                        }
                    })?
                }
                None => {
                    // Taken once: `collecting` is set right after.
                    if let Some(open) = open_writer.take() {
                        self.collecting = Some(self.build(&msg, open)?);
                    }
                }
            }
        }
        self.last = Some(key);
        if let Some(c) = &mut self.collecting {
            c.allowance.heard(header.version, header.request);
        }
        Ok(())
    }

    fn build<E>(
        &self,
        msg: &WeightsMsg<'_>,
        open_writer: impl FnOnce(RolloutLayout) -> Result<W, E>,
    ) -> Result<Collecting<W>, ActorLoopError>
    where
        E: Into<Box<dyn std::error::Error + Send + Sync>>,
    {
        let spec = self.spec;
        let id = spec.id;
        let (config, actor) = build_actor(msg, id, spec.incarnation)?;
        let layout = actor.layout();
        let writer = open_writer(layout).map_err(|e| ActorLoopError::OpenWriter {
            id,
            source: e.into(),
        })?;
        std::fs::create_dir_all(&spec.log_dir).map_err(|source| ActorLoopError::LogDir {
            path: spec.log_dir.clone(),
            source,
        })?;
        // A restarted actor keeps its predecessor's log: one file per incarnation.
        let name = match spec.incarnation {
            0 => format!("actor-{id}.mcap"),
            r => format!("actor-{id}-{r}.mcap"),
        };
        let mut recorder = Recorder::create(fresh_path(&spec.log_dir.join(name)), "llpm")?;
        let episodes = recorder.channel(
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
        )?;
        tracing::debug!(
            "actor {id} (incarnation {}) collecting {} × {} steps of {}",
            spec.incarnation,
            layout.envs,
            layout.steps,
            config.env.name.as_str()
        );
        Ok(Collecting {
            actor,
            writer,
            recorder,
            episodes,
            allowance: Allowance::new(config.actors.max_lag, config.actors.take),
        })
    }

    fn collect(&mut self) -> Result<(), ActorLoopError> {
        let (Some(c), Some((version, _))) = (self.collecting.as_mut(), self.last) else {
            return Ok(());
        };
        let (run_id, incarnation) = (self.spec.run_id, self.spec.incarnation);
        let episodes = &mut self.scratch;
        episodes.clear();
        let actor = &mut c.actor;
        c.writer
            .send_with(|body| {
                let mut header = actor.collect(run_id, version, body)?;
                header.incarnation = incarnation;
                let layout = header.layout();
                let start = layout.body_len() - layout.episode_capacity() * EPISODE_RECORD;
                let count = header.episode_count as usize * EPISODE_RECORD;
                episodes.extend_from_slice(&body[start..start + count]);
                Ok::<_, ActorError>(header)
            })
            .map_err(|source| ActorLoopError::Send {
                id: self.spec.id,
                source,
            })?;
        self.sent += 1;
        c.allowance.sent();
        let t = now_ns();
        for e in episodes.chunks_exact(EPISODE_RECORD) {
            c.recorder.write(
                c.episodes,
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
        Ok(())
    }

    fn finish(self) -> Result<(), ActorLoopError> {
        if let Some(c) = self.collecting {
            c.recorder.finish()?;
        }
        Ok(())
    }
}
