//! `llpm actor`: join a training run as an actor process, on the learner's host (iceoryx2)
//! or from another machine (`--zenoh`).
#![cfg(feature = "train")]

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use llpm_transport::net::ZenohConfig;

use llpm_core::runtime::actor_process::{self, ActorOptions, Link};
use llpm_core::runtime::keys;

/// Join a running `llpm train` as an actor: fetch the current weights, step the envs,
/// send rollout batches; leave at any time (Ctrl-C).
///
/// `llpm train` spawns its local actors itself; run this by hand to add an actor from another
/// machine: `llpm actor --run RUN --zenoh tls/LEARNER:7447 --tls-dir DIR --id 10` (with the
/// files of `llpm certs`; plain `tcp/` only on loopback, or with `--insecure`).
#[derive(Debug, Args)]
pub struct ActorArgs {
    /// The run id that `llpm train` printed (16 hex digits), or @FILE to read it from a file
    /// (the learner writes RUN_DIR/run.key).
    #[arg(long)]
    pub run: String,
    /// Actor id; remote actors should pick ids that no other actor of the run uses.
    #[arg(long, default_value_t = 0)]
    pub id: u32,
    /// Reach the learner over Zenoh at this endpoint (e.g. tls/10.0.0.5:7447) instead of
    /// iceoryx2 on this host. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh: Vec<String>,
    /// With --zenoh: connect as a client of a Zenoh router rather than as a peer.
    #[arg(long)]
    pub zenoh_client: bool,
    /// How many times this actor slot was restarted (set by the supervisor).
    #[arg(long, default_value_t = 0)]
    pub incarnation: u32,
    /// Exit when this is no longer the parent process (set by the supervisor).
    #[arg(long)]
    pub parent_pid: Option<u32>,
    /// Directory for actor-ID.mcap.
    #[arg(long, default_value = ".")]
    pub log_dir: PathBuf,
    /// Seconds to wait for the learner's first weights; an actor started by hand also
    /// leaves when the learner sends nothing for this long.
    #[arg(long, default_value_t = 60.0)]
    pub wait_s: f64,
    /// Leave after sending this many batches (0: stay until the run ends).
    #[arg(long, default_value_t = 0)]
    pub max_batches: u64,
    /// Accept only weights signed by this key: 64 hex digits, or a file holding them (the
    /// learner writes `weights.pub` into its run directory; `llpm keygen` writes KEY.pub).
    /// Repeatable. Without it, weights are unauthenticated (logged as a warning).
    #[arg(long, value_name = "KEY")]
    pub trust_key: Vec<String>,
    #[command(flatten)]
    pub tls: llpm_core::certs::TlsArgs,
}

/// Runs `llpm actor`.
pub fn run(args: ActorArgs) -> Result<()> {
    let link = if args.zenoh.is_empty() {
        Link::Shm
    } else {
        Link::Zenoh(ZenohConfig {
            mode: if args.zenoh_client { "client" } else { "peer" }.into(),
            connect: args.zenoh.clone(),
            tls: args.tls.config(llpm_transport::net::Role::Actor(args.id)),
            insecure: args.tls.insecure,
            ..ZenohConfig::default()
        })
    };
    let run = match args.run.strip_prefix('@') {
        Some(file) => std::fs::read_to_string(file)
            .with_context(|| format!("--run @{file}: reading the run key (RUN_DIR/run.key)"))?
            .trim()
            .to_owned(),
        None => args.run,
    };
    actor_process::run(ActorOptions {
        run,
        id: args.id,
        incarnation: args.incarnation,
        parent_pid: args.parent_pid,
        log_dir: args.log_dir,
        link,
        wait: Duration::from_secs_f64(args.wait_s.max(0.0)),
        max_batches: args.max_batches,
        trust: keys::trust_of(&args.trust_key)?,
    })
}
