//! The Foxglove live view of a process's MCAP log (`llpm car --foxglove`, `llpm train
//! --foxglove`): a WebSocket server started from a `HOST:PORT` argument.

use anyhow::{bail, Context, Result};

/// Starts a Foxglove WebSocket server on `addr` (`HOST:PORT`) named `name`.
///
/// # Errors
/// A malformed address or a port that cannot be bound.
pub fn start_live_view(addr: &str, name: &str) -> Result<llpm_transport::record::LiveServer> {
    let Some((host, port)) = addr.rsplit_once(':') else {
        bail!("Foxglove address {addr:?}: expected HOST:PORT, e.g. 127.0.0.1:8765");
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let port: u16 = port
        .parse()
        .with_context(|| format!("Foxglove address {addr:?}: the port is not a number 0-65535"))?;
    let live = llpm_transport::record::LiveServer::start(host, port, name)?;
    tracing::info!(
        "Foxglove live view on {} (Foxglove: Open connection → Foxglove WebSocket)",
        live.url()
    );
    Ok(live)
}
