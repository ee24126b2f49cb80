//! Helpers of the transport's integration tests: free loopback ports, unique run keys, bounded
//! waits that say what they waited for.
#![allow(dead_code)] // each test binary uses its own part

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use llpm_transport::net::{NetSession, Role, ZenohConfig};

/// Generous bound on every wait; tests are fast when things work.
pub const TIMEOUT: Duration = Duration::from_secs(20);

// Ports below the kernel's ephemeral range (zenoh cannot report the port it picked for `:0`).
#[path = "../../../tests/util/ports.rs"]
mod ports;
pub use ports::free_port;

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A key-safe run string unique to this test and process.
pub fn run_id(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    format!("{tag}-{:x}-{:x}", std::process::id(), nanos as u64)
}

pub fn config(mode: &str, listen: &[String], connect: &[String]) -> ZenohConfig {
    ZenohConfig {
        mode: mode.to_owned(),
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        multicast_scouting: false,
        tls: None,
        max_message_bytes: None,
        insecure: false,
        actor_ids: None,
    }
}

pub fn open(mode: &str, listen: &[String], connect: &[String], run: &str) -> NetSession {
    let c = config(mode, listen, connect);
    NetSession::open(&c, Role::Learner, run).unwrap_or_else(|e| panic!("open {c:?}: {e}"))
}

/// A learner session listening on a free loopback port and an actor session connected to it.
pub fn learner_and_actor(run: &str) -> (NetSession, NetSession) {
    let port = free_port();
    let learner = open("peer", &[endpoint(port)], &[], run);
    let actor = open("peer", &[], &[endpoint(port)], run);
    (learner, actor)
}

pub fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < TIMEOUT,
            "timed out after {TIMEOUT:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

pub fn recv<T>(rx: &Receiver<T>, what: &str) -> T {
    rx.recv_timeout(TIMEOUT)
        .unwrap_or_else(|e| panic!("timed out after {TIMEOUT:?} waiting for {what}: {e}"))
}
