//! The Foxglove live view of a process's MCAP log (`llpm car --foxglove`, `llpm train
//! --foxglove`): a WebSocket server started from a `PORT` or `HOST:PORT` argument.

use anyhow::{bail, Context, Result};

/// Where the live view listens when given a port alone: this machine only.
pub const DEFAULT_LIVE_HOST: &str = "127.0.0.1";

/// Starts a Foxglove WebSocket server on `addr` named `name`: `PORT` (on 127.0.0.1, this
/// machine only: reach it through an SSH tunnel) or `HOST:PORT` (e.g. `0.0.0.0:8765` for a
/// car watched from a laptop). At most 8 clients at once; a client that does not complete its
/// handshake within 5 s is dropped. There is no TLS nor authentication: a host beyond
/// loopback is logged as a warning.
///
/// # Errors
/// A malformed address or a port that cannot be bound.
pub fn start_live_view(addr: &str, name: &str) -> Result<llpm_transport::record::LiveServer> {
    let (host, port) = split_addr(addr)?;
    let live = llpm_transport::record::LiveServer::start(host, port, name)?;
    let loopback = host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback());
    if loopback {
        tracing::info!(
            "Foxglove live view on {} (Foxglove: Open connection → Foxglove WebSocket)",
            live.url()
        );
    } else {
        tracing::warn!(
            "Foxglove live view on {}: beyond loopback, with no TLS nor authentication, anyone \
             who reaches it can watch (at most 8 at once); give a port alone to serve this \
             machine only",
            live.url()
        );
    }
    Ok(live)
}

/// `PORT` (on [`DEFAULT_LIVE_HOST`]) or `HOST:PORT` (IPv6 in brackets).
fn split_addr(addr: &str) -> Result<(&str, u16)> {
    let (host, port) = match addr.rsplit_once(':') {
        Some((host, port)) => (host.trim_start_matches('[').trim_end_matches(']'), port),
        None => (DEFAULT_LIVE_HOST, addr),
    };
    if host.is_empty() {
        bail!("Foxglove address {addr:?}: expected PORT or HOST:PORT, e.g. 8765 or 0.0.0.0:8765");
    }
    let port: u16 = port
        .parse()
        .with_context(|| format!("Foxglove address {addr:?}: the port is not a number 0-65535"))?;
    Ok((host, port))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_alone_serves_this_machine_only() {
        assert_eq!(split_addr("8765").unwrap(), ("127.0.0.1", 8765));
        assert_eq!(split_addr("0.0.0.0:9").unwrap(), ("0.0.0.0", 9));
        assert_eq!(split_addr("[::1]:9").unwrap(), ("::1", 9));
        assert!(split_addr(":9").is_err());
        assert!(split_addr("host:port").is_err());
        assert!(split_addr("99999").is_err());
    }
}
