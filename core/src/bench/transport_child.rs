//! The sending end of `llpm bench transport`: this executable run again as the hidden
//! `llpm bench transport-child`, sending the bench's stamped messages over iceoryx2 or Zenoh.

use std::convert::Infallible;
use std::io::Read;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{ensure, Context, Result};
use clap::Args;
use llpm_transport::net::{NetSession, Role, ZenohConfig};
use llpm_transport::shm::{RolloutSender, ShmNode};
use llpm_transport::{encode_rollout, RolloutHeader, RolloutLayout};

use super::transport::TIMEOUT;

/// The sender of `llpm bench transport` (hidden): sends the bench's messages to the parent
/// over iceoryx2, or over Zenoh with `--zenoh`, then waits until its stdin closes.
#[derive(Debug, Clone, Args)]
pub struct TransportChildArgs {
    /// The parent's run string (service names and key expressions).
    #[arg(long)]
    run: String,
    #[command(flatten)]
    shape: Shape,
    /// Publish over Zenoh, connecting to this endpoint (e.g. tcp/127.0.0.1:7447).
    #[arg(long, value_name = "ENDPOINT")]
    zenoh: Option<String>,
    /// With a `tls/` endpoint: the actor's certificates.
    #[command(flatten)]
    tls: crate::certs::TlsArgs,
}

/// The batch shape and message counts, shared by the bench and its child.
#[derive(Debug, Clone, Args)]
pub(super) struct Shape {
    /// T: steps per env of the rollout batch.
    #[arg(long, default_value_t = 2048)]
    pub(super) steps: usize,
    /// E: envs of the rollout batch.
    #[arg(long, default_value_t = 8)]
    pub(super) envs: usize,
    /// Observation width.
    #[arg(long, default_value_t = 11)]
    pub(super) obs_dim: usize,
    /// Action width.
    #[arg(long, default_value_t = 3)]
    pub(super) act_dim: usize,
    /// Messages per measurement (latency and throughput each).
    #[arg(long, default_value_t = 200)]
    pub(super) messages: usize,
    /// Pause between two latency messages, in milliseconds.
    #[arg(long, default_value_t = 5)]
    pub(super) gap_ms: u64,
}

impl Shape {
    pub(super) fn layout(&self) -> RolloutLayout {
        RolloutLayout {
            steps: self.steps,
            envs: self.envs,
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
        }
    }

    /// The same shape as command-line arguments for the child.
    pub(super) fn to_args(&self) -> Vec<String> {
        [
            ("--steps", self.steps as u64),
            ("--envs", self.envs as u64),
            ("--obs-dim", self.obs_dim as u64),
            ("--act-dim", self.act_dim as u64),
            ("--messages", self.messages as u64),
            ("--gap-ms", self.gap_ms),
        ]
        .into_iter()
        .flat_map(|(flag, v)| [flag.to_string(), v.to_string()])
        .collect()
    }

    pub(super) fn check(&self) -> Result<()> {
        ensure!(
            self.steps > 0 && self.envs > 0 && self.obs_dim > 0 && self.act_dim > 0,
            "--steps, --envs, --obs-dim and --act-dim must be at least 1"
        );
        ensure!(self.messages >= 1, "--messages must be at least 1");
        Ok(())
    }
}

/// Runs `llpm bench transport-child`: the sending end of one measurement.
pub fn run_child(args: TransportChildArgs) -> Result<()> {
    let shape = &args.shape;
    shape.check()?;
    let layout = shape.layout();
    let sent = match &args.zenoh {
        None => {
            let node = ShmNode::create(&format!("llpm-bench-sender-{}", args.run))
                .context("creating the bench sender's iceoryx2 node")?;
            let sender = RolloutSender::open(&node, &args.run, layout)
                .context("opening the bench's rollout service (created by the parent)")?;
            send_all(shape, |seq, stream_start| {
                sender
                    .send_with(|body| {
                        fill_body(body, seq);
                        Ok::<_, Infallible>(stamped_header(layout, seq, stream_start))
                    })
                    .with_context(|| format!("sending rollout {seq} over iceoryx2"))
            })?
        }
        Some(endpoint) => {
            let config = ZenohConfig {
                connect: vec![endpoint.clone()],
                tls: args.tls.config(Role::Actor(0)),
                ..ZenohConfig::default()
            };
            let session =
                NetSession::open(&config, Role::Actor(0), &args.run).with_context(|| {
                    format!("opening the bench sender's Zenoh session to {endpoint}")
                })?;
            let publisher = session.rollout_publisher(0)?;
            ensure!(
                publisher.wait_for_subscribers(TIMEOUT),
                "no subscriber of {} appeared within {TIMEOUT:?} (is the bench listening on {endpoint}?)",
                publisher.key()
            );
            let mut body = vec![0.0; layout.body_len()];
            let mut bytes = Vec::new();
            send_all(shape, |seq, stream_start| {
                fill_body(&mut body, seq);
                encode_rollout(
                    &stamped_header(layout, seq, stream_start),
                    &body,
                    &mut bytes,
                );
                publisher
                    .put(&bytes)
                    .with_context(|| format!("putting rollout {seq} over Zenoh"))
            })?
        }
    };
    // Tell the parent, then stay connected (and idle) until it closes our stdin.
    println!("done {sent}");
    let mut rest = Vec::new();
    std::io::stdin()
        .read_to_end(&mut rest)
        .context("waiting for the bench to close the child's stdin")?;
    Ok(())
}

/// Sends `messages` latency messages `gap_ms` apart, then `messages` back to back; `send` gets
/// the sequence number and the stream's start time (0 for latency messages). Returns the count.
fn send_all(shape: &Shape, mut send: impl FnMut(u64, u64) -> Result<()>) -> Result<u64> {
    let n = shape.messages as u64;
    for seq in 0..n {
        send(seq, 0)?;
        std::thread::sleep(Duration::from_millis(shape.gap_ms));
    }
    let stream_start = now_ns();
    for seq in n..2 * n {
        send(seq, stream_start)?;
    }
    Ok(2 * n)
}

/// A header for message `seq` carrying the bench's stamps: `policy_version` is the send time,
/// `run_id` the start of the back-to-back stream (0 for latency messages), both in nanoseconds
/// since the Unix epoch.
pub(super) fn stamped_header(layout: RolloutLayout, seq: u64, stream_start: u64) -> RolloutHeader {
    let mut header = RolloutHeader::new(stream_start, 0, now_ns(), layout);
    header.batch_seq = seq;
    header
}

/// Wall-clock time in nanoseconds since the Unix epoch (the clock both processes share).
pub(super) fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The value the sender writes at `i` of message `seq`'s body.
pub(super) fn value(i: usize, seq: u64) -> f32 {
    ((i as u64 + seq) % 4096) as f32
}

/// Writes every value of a body, as an actor does.
pub(super) fn fill_body(body: &mut [f32], seq: u64) {
    for (i, v) in body.iter_mut().enumerate() {
        *v = value(i, seq);
    }
}
