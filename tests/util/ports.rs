//! Ports for the tests' servers. A port found by binding port 0 and closing again can be handed
//! to someone else before the server binds it: the kernel gives out its ephemeral ports (Linux:
//! `/proc/sys/net/ipv4/ip_local_port_range`, 32768–60999 here) to every socket bound to port 0 and
//! to every outgoing connection, Zenoh's included. So the tests take their ports below that
//! range, where nobody is given one by chance: each process a block of 256 chosen by its pid,
//! handed out in turn by an atomic counter (threads of one test binary never share one), and a
//! port someone still holds is skipped.

use std::net::TcpListener;
use std::sync::atomic::{AtomicU32, Ordering};

/// Lowest port handed out.
const LOW: u32 = 20_000;
/// Ports per process.
const BLOCK: u32 = 256;

/// A TCP port on 127.0.0.1 that is free now and that no other test of this process gets.
pub fn free_port() -> u16 {
    free_ports(1)
}

/// The first of `n` consecutive TCP ports on 127.0.0.1 that are free now and that no other
/// test of this process gets (for a command that counts up from a `--port`).
pub fn free_ports(n: u32) -> u16 {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    assert!(
        (1..=BLOCK / 4).contains(&n),
        "1 to {} ports at once",
        BLOCK / 4
    );
    let high = ephemeral_low().unwrap_or(32_768).max(LOW + BLOCK);
    let blocks = (high - LOW) / BLOCK;
    let base = LOW + (std::process::id() % blocks) * BLOCK;
    for _ in 0..BLOCK {
        let start = NEXT.fetch_add(n, Ordering::Relaxed) % BLOCK;
        if start + n > BLOCK {
            continue;
        }
        let free =
            (0..n).all(|k| TcpListener::bind(("127.0.0.1", port_of(base + start + k))).is_ok());
        if free {
            return port_of(base + start);
        }
    }
    panic!("no {n} free ports in {base}..{}", base + BLOCK);
}

fn port_of(port: u32) -> u16 {
    u16::try_from(port).expect("ports stay below 65536")
}

/// The low end of the kernel's ephemeral port range, when it can be read.
fn ephemeral_low() -> Option<u32> {
    let text = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range").ok()?;
    text.split_whitespace().next()?.parse().ok()
}
