//! [`LiveGate`]: the live view's front door. The Foxglove SDK serves on a loopback port of its
//! own and accepts every connection for as long as it stays open; the gate listens where the
//! live view was asked to, lets at most [`LiveLimits::max_clients`] connections through at once
//! (one more is answered `503` and closed), and closes a connection the server has not
//! answered within [`LiveLimits::handshake_timeout`] (a client that never completes its
//! WebSocket handshake). Bytes pass unchanged both ways, two threads per connection.

use std::collections::HashMap;
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the accepting thread looks at its stop flag.
const POLL: Duration = Duration::from_millis(20);

/// What the live view's door lets through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveLimits {
    /// Connections at once; one more is refused with `503 Service Unavailable`.
    pub max_clients: usize,
    /// How long a connection may take to complete its handshake (the server's first answer).
    pub handshake_timeout: Duration,
}

impl Default for LiveLimits {
    /// 8 clients, 5 s to complete a handshake.
    fn default() -> Self {
        Self {
            max_clients: 8,
            handshake_timeout: Duration::from_secs(5),
        }
    }
}

/// The gate's listener and its connections; stopped on drop.
pub(super) struct LiveGate {
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
    port: u16,
    open: Arc<AtomicUsize>,
    /// Both sockets of every open connection, by connection number, to close them at the
    /// stop.
    streams: Streams,
}

/// The sockets of the open connections.
type Streams = Arc<Mutex<HashMap<u64, [TcpStream; 2]>>>;

impl LiveGate {
    /// Listens on `host:port` and passes connections to the server at `backend`.
    pub(super) fn start(
        host: &str,
        port: u16,
        backend: SocketAddr,
        limits: LiveLimits,
    ) -> std::io::Result<Self> {
        let listener = TcpListener::bind((host, port))?;
        listener.set_nonblocking(true)?;
        let port = listener.local_addr()?.port();
        let stop = Arc::new(AtomicBool::new(false));
        let open = Arc::new(AtomicUsize::new(0));
        let streams: Streams = Arc::default();
        let accept = {
            let (stop, open, streams) = (stop.clone(), open.clone(), streams.clone());
            std::thread::Builder::new()
                .name("live-gate".into())
                .spawn(move || accept_loop(&listener, backend, limits, &stop, &open, &streams))?
        };
        Ok(Self {
            stop,
            accept: Some(accept),
            port,
            open,
            streams,
        })
    }

    /// The port the gate listens on.
    pub(super) fn port(&self) -> u16 {
        self.port
    }

    /// Connections open now (handshakes under way included).
    pub(super) fn open_connections(&self) -> usize {
        self.open.load(Ordering::SeqCst)
    }

    /// Stops accepting and closes every connection.
    pub(super) fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(accept) = self.accept.take() {
            let _ = accept.join();
        }
        let mut streams = self.streams.lock().unwrap_or_else(PoisonError::into_inner);
        for s in streams.drain().flat_map(|(_, pair)| pair) {
            let _ = s.shutdown(Shutdown::Both);
        }
    }
}

impl Drop for LiveGate {
    fn drop(&mut self) {
        self.stop();
    }
}

fn accept_loop(
    listener: &TcpListener,
    backend: SocketAddr,
    limits: LiveLimits,
    stop: &AtomicBool,
    open: &Arc<AtomicUsize>,
    streams: &Streams,
) {
    let mut number = 0u64;
    while !stop.load(Ordering::SeqCst) {
        let (client, addr) = match listener.accept() {
            Ok(accepted) => accepted,
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(POLL);
                continue;
            }
            Err(e) => {
                tracing::warn!("Foxglove live view: accepting a connection: {e}");
                std::thread::sleep(POLL);
                continue;
            }
        };
        let _ = client.set_nonblocking(false);
        if open.load(Ordering::SeqCst) >= limits.max_clients {
            tracing::warn!(
                "Foxglove live view: refused {addr}: {} clients already (the most at once)",
                limits.max_clients
            );
            refuse(client);
            continue;
        }
        let server = match TcpStream::connect(backend) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!("Foxglove live view: {addr}: the server is gone: {e}");
                continue;
            }
        };
        let clones = (
            client.try_clone(),
            server.try_clone(),
            client.try_clone(),
            server.try_clone(),
        );
        let (Ok(client2), Ok(server2), Ok(client3), Ok(server3)) = clones else {
            continue;
        };
        number += 1;
        let id = number;
        streams
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(id, [client3, server3]);
        open.fetch_add(1, Ordering::SeqCst);
        let closed = Arc::new(AtomicUsize::new(0));
        let done = {
            let (open, closed, streams) = (open.clone(), closed.clone(), streams.clone());
            // The second of the two directions to end closes the connection.
            move || {
                if closed.fetch_add(1, Ordering::SeqCst) == 1 {
                    streams
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .remove(&id);
                    open.fetch_sub(1, Ordering::SeqCst);
                }
            }
        };
        let done2 = done.clone();
        let timeout = limits.handshake_timeout;
        let spawned = std::thread::Builder::new()
            .name("live-gate-up".into())
            .spawn(move || {
                pipe(client, server, None);
                done();
            })
            .and_then(|_| {
                std::thread::Builder::new()
                    .name("live-gate-down".into())
                    .spawn(move || {
                        if !pipe(server2, client2, Some((timeout, addr))) {
                            tracing::warn!(
                                "Foxglove live view: dropped {addr}: no handshake within {timeout:?}"
                            );
                        }
                        done2();
                    })
            });
        if let Err(e) = spawned {
            tracing::warn!("Foxglove live view: {addr}: {e}");
        }
    }
}

/// Copies `from` to `to` until either ends, then shuts both down. With `first`, the first
/// bytes must come within its timeout; returns false when they did not.
fn pipe(mut from: TcpStream, mut to: TcpStream, first: Option<(Duration, SocketAddr)>) -> bool {
    let mut buf = vec![0u8; 16 << 10];
    let mut answered = true;
    if let Some((timeout, _)) = first {
        let _ = from.set_read_timeout(Some(timeout));
        answered = false;
    }
    loop {
        match from.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                if !answered {
                    answered = true;
                    let _ = from.set_read_timeout(None);
                }
                if to.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => break,
        }
    }
    let _ = from.shutdown(Shutdown::Both);
    let _ = to.shutdown(Shutdown::Both);
    answered
}

/// Answers a connection beyond the cap with `503` and closes it.
fn refuse(mut client: TcpStream) {
    let _ = client.set_write_timeout(Some(Duration::from_millis(200)));
    let _ = client.write_all(
        b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    );
    let _ = client.shutdown(Shutdown::Both);
}
