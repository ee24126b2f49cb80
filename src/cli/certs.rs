//! `llpm certs`: write a CA and the certificates for `[transport.zenoh] tls`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use llpm_core::certs::{CertsOptions, DEFAULT_ACTORS, DEFAULT_DAYS};
use llpm_transport::net::ActorIds;

/// Write a CA and, signed by it, a certificate and key per identity into DIR: `learner`
/// (CN llpm-learner), `actor-ID` (llpm-actor-ID) for each of `--actors`, `router`
/// (llpm-router), `operator` (llpm-operator: the only one that may push policies to a car or
/// e-stop it) and `car-ID` (llpm-car-ID) per `--car`, each `.pem` and `.key` (mode 0600);
/// `ca.pem` too. The CA key goes into its own directory (`--ca-dir`, default DIR-ca beside
/// DIR): it signs new identities and no host needs it.
#[derive(Debug, Args)]
pub struct CertsArgs {
    /// Directory to write into (created if missing).
    pub dir: PathBuf,
    /// Remote actor ids to issue certificates for, e.g. 0-15 or 3,5,8-10: actor N holds
    /// actor-N.pem/.key and may send rollouts as actor N only.
    #[arg(long, value_name = "IDS", default_value = DEFAULT_ACTORS)]
    pub actors: ActorIds,
    /// Also write a certificate for car ID (common name llpm-car-ID). Repeatable.
    #[arg(long = "car", value_name = "ID")]
    pub cars: Vec<u32>,
    /// Another host name or IP address the certificates are valid for, besides localhost and
    /// 127.0.0.1 (the names peers connect to). Repeatable.
    #[arg(long = "san", value_name = "NAME")]
    pub sans: Vec<String>,
    /// Days the certificates are valid after today (until the midnight, UTC, that ends the
    /// last); they are valid from yesterday on, for clocks a little behind.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_DAYS)]
    pub days: u32,
    /// Where the CA key goes [default: DIR-ca beside DIR]; not DIR nor below it.
    #[arg(long, value_name = "DIR")]
    pub ca_dir: Option<PathBuf>,
    /// Replace an existing CA in DIR.
    #[arg(long)]
    pub force: bool,
}

/// Runs `llpm certs`.
pub fn run(args: CertsArgs) -> Result<()> {
    let report = llpm_core::certs::write(&CertsOptions {
        ca_dir: args.ca_dir,
        actors: args.actors,
        cars: args.cars,
        sans: args.sans,
        days: args.days,
        force: args.force,
        ..CertsOptions::new(args.dir)
    })?;
    println!("{report}");
    Ok(())
}
