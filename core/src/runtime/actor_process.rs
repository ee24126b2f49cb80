//! `llpm actor`: one actor process. It chooses its medium once — iceoryx2 services of the run
//! on this host, or a Zenoh session to a learner elsewhere — and runs the actor loop over it
//! ([`run_actor`]) until the run ends, the learner dies, or a signal.
#![cfg(feature = "train")]

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use llpm_transport::net::{
    InboxCapacity, NetRolloutWriter, NetSession, NetWeightsSource, Role, ZenohConfig,
};
use llpm_transport::shm::{RolloutSender, ShmNode, WeightsReceiver};
use llpm_transport::signing::Trust;

use super::parse_run_key;
use llpm_actors::{run_actor, ActorSpec};

/// A remote actor's queue of weights messages: the 4 newest (only the newest is used), each
/// at most 64 MiB (a policy of llpm's sizes is well under 1 MiB).
const WEIGHTS_INBOX: InboxCapacity = InboxCapacity::Bounded {
    messages: 4,
    message_bytes: 64 << 20,
};

/// An actor whose id this variable holds exits at once with an error (fault injection for
/// tests of the supervisor: a slot that cannot work).
pub const FAULT_EXIT_ENV: &str = "LLPM_FAULT_ACTOR_EXIT";

/// `ID:MS`: actor ID pauses MS milliseconds after each batch (fault injection for tests of a
/// fleet with a slow actor).
pub const FAULT_SLOW_ENV: &str = "LLPM_FAULT_SLOW_ACTOR";

/// The pause [`FAULT_SLOW_ENV`] asks of actor `id`.
fn fault_pause(id: u32) -> Duration {
    let Ok(value) = std::env::var(FAULT_SLOW_ENV) else {
        return Duration::ZERO;
    };
    match value
        .split_once(':')
        .map(|(a, ms)| (a.parse::<u32>(), ms.parse::<u64>()))
    {
        Some((Ok(actor), Ok(ms))) if actor == id => Duration::from_millis(ms),
        _ => Duration::ZERO,
    }
}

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
    /// Whose weights to accept (`--trust-key`).
    pub trust: Trust,
}

/// Runs an actor until the learner shuts the run down, the learner dies, or a signal.
///
/// # Errors
/// If the learner's services cannot be reached or a message cannot be used.
pub fn run(opts: ActorOptions) -> Result<()> {
    let run_id = parse_run_key(&opts.run)?;
    let id = opts.id;
    // Fault injection for the supervisor's tests: an actor that cannot work, deterministically.
    if std::env::var(FAULT_EXIT_ENV).is_ok_and(|v| v.parse() == Ok(id)) {
        anyhow::bail!("actor {id}: {FAULT_EXIT_ENV}={id} (fault injection), exiting");
    }
    let spec = ActorSpec {
        id,
        incarnation: opts.incarnation,
        run_id,
        log_dir: opts.log_dir.clone(),
        wait: opts.wait,
        leave_when_silent: opts.parent_pid.is_none(),
        max_batches: opts.max_batches,
        trust: opts.trust.clone(),
        pause_per_batch: fault_pause(id),
    };
    if opts.trust == Trust::Anyone {
        tracing::warn!(
            "actor {id}: no --trust-key: weights are unauthenticated, so anyone who reaches this actor can make it run their policy or leave (pass the learner's key, e.g. --trust-key RUN_DIR/weights.pub)"
        );
    }
    // The node also installs the SIGINT/SIGTERM handling that `termination_requested` reads.
    let node = ShmNode::create(&format!("llpm-actor-{id}-{}", opts.run))?;
    let stop = || {
        if node.termination_requested() {
            return Some("termination signal".to_string());
        }
        let parent = opts.parent_pid?;
        (std::os::unix::process::parent_id() != parent)
            .then(|| format!("the learner (pid {parent}) is gone"))
    };
    match &opts.link {
        Link::Shm => {
            let mut source = match WeightsReceiver::open(&node, &opts.run, opts.wait) {
                Ok(rx) => rx,
                // Ctrl-C while waiting for the learner is a normal way to leave.
                Err(_) if node.termination_requested() => return Ok(()),
                Err(err) => {
                    return Err(err)
                        .with_context(|| format!("actor {id}: joining run {}", opts.run))
                }
            };
            let open = |layout| RolloutSender::open(&node, &opts.run, layout);
            run_actor(&spec, &mut source, open, &stop)?;
        }
        Link::Zenoh(zc) => {
            let zc = &zc
                .clone()
                .with_max_message_bytes(WEIGHTS_INBOX.message_bytes());
            let session = NetSession::open(zc, Role::Actor(id), &opts.run)
                .with_context(|| format!("actor {id}: opening the Zenoh session {zc:?}"))?;
            let mut source = NetWeightsSource::open(&session, WEIGHTS_INBOX)?;
            let open = |layout| NetRolloutWriter::open(&session, id, layout, opts.wait);
            run_actor(&spec, &mut source, open, &stop)?;
        }
    }
    Ok(())
}
