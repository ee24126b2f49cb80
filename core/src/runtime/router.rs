//! `llpm router`: a Zenoh router for runs whose learner and actors cannot reach each other
//! directly (e.g. across subnets, or to keep the learner's port closed).

use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use llpm_transport::net::{NetSession, Role, ZenohConfig};

/// Run a Zenoh router: learners and actors then connect to it (`[transport.zenoh] mode =
/// "client"`, `llpm actor --zenoh-client --zenoh ENDPOINT`). With `--tls-dir`, every
/// endpoint is `tls/` and the router forwards by certificate: weights from the learner to
/// the actors, and actor ID's rollouts only from `llpm-actor-ID`. Stop it with Ctrl-C.
#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoint to listen on, e.g. tls/0.0.0.0:7447 (plain tcp/ only on loopback unless
    /// --insecure). Repeatable.
    #[arg(long, value_name = "ENDPOINT", required = true)]
    pub listen: Vec<String>,
    /// Other routers to connect to. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Mutual TLS (DIR/ca.pem, DIR/router.pem, DIR/router.key); the router then forwards
    /// only what the learner and actor certificates may send each other.
    #[command(flatten)]
    pub tls: crate::certs::TlsArgs,
    /// With TLS: the remote actor ids it forwards rollouts of, each only from its own
    /// certificate (llpm-actor-ID), e.g. 0-15 or 3,5,8-10.
    #[arg(long, value_name = "IDS", default_value = llpm_transport::net::DEFAULT_ACTOR_IDS)]
    pub actors: llpm_transport::net::ActorIds,
}

/// Runs `llpm router` until the process is stopped.
pub fn run(args: RouterArgs) -> Result<()> {
    let config = ZenohConfig {
        mode: "router".into(),
        listen: args.listen.clone(),
        connect: args.connect,
        tls: args.tls.config(Role::Router),
        insecure: args.tls.insecure,
        actor_ids: Some(args.actors.clone()),
        ..ZenohConfig::default()
    };
    let session = NetSession::open(&config, Role::Router, "router")
        .with_context(|| format!("starting the Zenoh router on {:?}", args.listen))?;
    println!(
        "llpm router {} listening on {:?}",
        session.zid(),
        args.listen
    );
    let mut peers = usize::MAX;
    loop {
        std::thread::sleep(Duration::from_secs(1));
        let now = session.connected_peers();
        if now != peers {
            tracing::info!("router: {now} session(s) connected");
            peers = now;
        }
    }
}
