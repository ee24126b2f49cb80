//! `llpm certs`: write a CA and the role certificates for `[transport.zenoh] tls`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// Write a CA (`ca.pem`, `ca.key`) and, signed by it, a certificate and key per role:
/// `learner.pem/.key` (CN llpm-learner), `actor.pem/.key` (llpm-actor), `router.pem/.key`
/// (llpm-router) and `car-ID.pem/.key` (llpm-car-ID) per `--car`. Keys get mode 0600.
#[derive(Debug, Args)]
pub struct CertsArgs {
    /// Directory to write into (created if missing).
    pub dir: PathBuf,
    /// Also write a certificate for car ID (common name llpm-car-ID). Repeatable.
    #[arg(long = "car", value_name = "ID")]
    pub cars: Vec<u32>,
    /// Another host name or IP address the certificates are valid for, besides localhost and
    /// 127.0.0.1 (the names peers connect to). Repeatable.
    #[arg(long = "san", value_name = "NAME")]
    pub sans: Vec<String>,
    /// Replace an existing CA in DIR.
    #[arg(long)]
    pub force: bool,
}

/// Runs `llpm certs`.
pub fn run(args: CertsArgs) -> Result<()> {
    let report = llpm_core::certs::write(&llpm_core::certs::CertsOptions {
        dir: args.dir,
        cars: args.cars,
        sans: args.sans,
        force: args.force,
    })?;
    println!("{report}");
    Ok(())
}
