//! [`LiveServer`]: the channels of a [`Recorder`](super::Recorder), live in Foxglove over its
//! WebSocket protocol (subprotocol `foxglove.sdk.v1` or `.v1.1`), served by the `foxglove` SDK.
//!
//! Each server has its own `foxglove::Context`, so two servers in one process share nothing.
//! Logging never waits on the network: the SDK keeps a bounded queue per client (1024 messages)
//! and drops the oldest message when a slow client lets it fill; a client whose control queue
//! fills is disconnected. With no client subscribed to a channel, logging on it is one atomic
//! load.
//!
//! The SDK listens on a loopback port of its own; clients reach it through a [`LiveGate`]
//! where the server was asked to listen, which lets at most [`LiveLimits::max_clients`] in at
//! once and drops a connection that has not completed its handshake within
//! [`LiveLimits::handshake_timeout`] (the SDK itself has neither bound).

use std::sync::{Arc, Weak};
use std::time::Duration;

use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};

use super::live_gate::{LiveGate, LiveLimits};
use super::RecordError;

/// How long [`LiveServer::stop`] lets clients receive their close frame before it aborts them.
const STOP_GRACE: Duration = Duration::from_secs(1);

/// A Foxglove WebSocket server; [`Recorder::serve_live`](super::Recorder::serve_live) puts a
/// recorder's channels on it. Stops on [`LiveServer::stop`] or on drop.
pub struct LiveServer {
    /// The only strong reference: dropping the server drops the context, which closes the
    /// channels made on it (recorders then stop logging to them).
    context: Arc<Context>,
    /// `None` once stopped.
    handle: Option<WebSocketServerHandle>,
    /// Where clients connect.
    gate: LiveGate,
    host: String,
    port: u16,
}

impl LiveServer {
    /// Listens on `host:port` (port 0: any free port, see [`LiveServer::port`]) and advertises
    /// itself to clients as `name`. Runs on the SDK's own tokio runtime (made on first use, one
    /// per process), whether or not the caller is inside another runtime.
    pub fn start(host: &str, port: u16, name: &str) -> Result<Self, RecordError> {
        Self::start_with(host, port, name, LiveLimits::default())
    }

    /// [`LiveServer::start`] with other `limits` than the default (8 clients at once, 5 s to
    /// complete a handshake).
    pub fn start_with(
        host: &str,
        port: u16,
        name: &str,
        limits: LiveLimits,
    ) -> Result<Self, RecordError> {
        let addr = format!("{host}:{port}");
        let context = Context::new();
        let server = context.websocket_server().name(name).bind("127.0.0.1", 0);
        // `start_blocking` panics inside a tokio runtime: start it from a thread that is not.
        let started = off_runtime(move || server.start_blocking());
        let handle = started.map_err(|source| RecordError::LiveListen {
            addr: addr.clone(),
            source: Box::new(source),
        })?;
        let backend = std::net::SocketAddr::from(([127, 0, 0, 1], handle.port()));
        let gate = match LiveGate::start(host, port, backend, limits) {
            Ok(gate) => gate,
            Err(source) => {
                let _ = handle.stop();
                return Err(RecordError::LiveListen {
                    addr,
                    source: Box::new(source),
                });
            }
        };
        let port = gate.port();
        tracing::info!(
            "Foxglove live view on ws://{host}:{port} (at most {} clients at once)",
            limits.max_clients
        );
        Ok(Self {
            context,
            handle: Some(handle),
            gate,
            host: host.to_owned(),
            port,
        })
    }

    /// Connections open now through the gate (handshakes under way included).
    pub fn open_connections(&self) -> usize {
        self.gate.open_connections()
    }

    /// The port the server listens on (the one picked when started with port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The address to open in Foxglove: `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        format!("ws://{}:{}", self.host, self.port)
    }

    /// Clients connected now.
    pub fn client_count(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    /// Stops listening and closes every connection: clients get a close frame, those that do not
    /// take it within a second are cut off. Same as dropping the server.
    pub fn stop(mut self) {
        self.shutdown();
    }

    /// A channel on this server's context: topic, JSON Schema named `schema_name`, JSON
    /// messages; the server advertises it to every client at once.
    pub(super) fn channel(
        &self,
        topic: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Result<LiveChannel, foxglove::FoxgloveError> {
        json_channel(&self.context, topic, schema_name, schema)
    }

    /// Whether `link` is this server's context.
    pub(super) fn is(&self, link: &LiveLink) -> bool {
        link.context.as_ptr() == Arc::as_ptr(&self.context)
    }

    /// What a recorder keeps of this server.
    pub(super) fn link(&self) -> LiveLink {
        LiveLink {
            context: Arc::downgrade(&self.context),
            url: self.url(),
        }
    }

    fn shutdown(&mut self) {
        let Some(handle) = self.handle.take() else {
            return;
        };
        let shutdown = handle.stop();
        off_runtime(move || {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_time()
                .build();
            match runtime {
                // On timeout the handle is dropped, which aborts the client tasks left.
                Ok(rt) => {
                    // The timer must be made inside the runtime.
                    let graceful =
                        async { tokio::time::timeout(STOP_GRACE, shutdown.wait()).await };
                    let waited = rt.block_on(graceful);
                    if waited.is_err() {
                        tracing::warn!("Foxglove live view: cut off clients slow to close");
                    }
                }
                Err(err) => tracing::warn!("Foxglove live view: closing clients at once: {err}"),
            }
        });
        self.gate.stop();
        tracing::info!(
            "Foxglove live view on ws://{}:{} stopped",
            self.host,
            self.port
        );
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("url", &self.url())
            .field("running", &self.handle.is_some())
            .finish()
    }
}

/// A recorder's reference to a [`LiveServer`], alive while the server is.
pub(super) struct LiveLink {
    context: Weak<Context>,
    url: String,
}

impl LiveLink {
    /// Whether the server still runs.
    pub(super) fn alive(&self) -> bool {
        self.context.strong_count() > 0
    }

    /// Same as [`LiveServer::channel`]; `None` when the server is gone or the channel cannot be
    /// made (warned: the recording goes on without it).
    pub(super) fn channel(
        &self,
        topic: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Option<LiveChannel> {
        let context = self.context.upgrade()?;
        match json_channel(&context, topic, schema_name, schema) {
            Ok(channel) => Some(channel),
            Err(err) => {
                tracing::warn!("Foxglove live view {}: channel {topic}: {err}", self.url);
                None
            }
        }
    }
}

fn json_channel(
    context: &Arc<Context>,
    topic: &str,
    schema_name: &str,
    schema: &[u8],
) -> Result<LiveChannel, foxglove::FoxgloveError> {
    let raw = context
        .channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(schema_name, "jsonschema", schema.to_vec()))
        .build_raw()?;
    Ok(LiveChannel {
        context: Arc::downgrade(context),
        raw,
    })
}

/// One recorder channel on one live server.
pub(super) struct LiveChannel {
    context: Weak<Context>,
    raw: Arc<RawChannel>,
}

impl LiveChannel {
    /// Whether its server still runs.
    pub(super) fn alive(&self) -> bool {
        self.context.strong_count() > 0
    }

    /// Queues `json` for the clients subscribed to it (none: nothing happens); never blocks.
    pub(super) fn log(&self, time_ns: u64, json: &[u8]) {
        self.raw
            .log_with_meta(json, PartialMetadata::with_log_time(time_ns));
    }

    /// Unadvertises it (the recorder ended).
    pub(super) fn close(&self) {
        self.raw.close();
    }
}

/// Runs `f` on a fresh thread, outside any tokio runtime the caller may be in.
fn off_runtime<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| match s.spawn(f).join() {
        Ok(value) => value,
        Err(panic) => std::panic::resume_unwind(panic),
    })
}
