//! The weights fan-out of `llpm bench fleet`: how long one weights message takes through an
//! `llpm router` until every one of N subscriber sessions has it (the learner's publish to a
//! fleet of N remote actors). The subscribers are N Zenoh client sessions of this process.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use llpm_transport::net::{NetSession, Role, ZenohConfig};

/// Puts timed per fleet size (after the warm-up that waits for the routes).
const ROUNDS: usize = 20;

/// How long one put may take to reach every subscriber before the bench gives up.
const ROUND_TIMEOUT: Duration = Duration::from_secs(10);

/// The fan-out times of one fleet size.
pub struct Fanout {
    /// Median over the rounds, seconds.
    pub p50_s: f64,
    /// Largest over the rounds, seconds.
    pub max_s: f64,
}

/// Kills the router when dropped.
struct Router(Child);

impl Drop for Router {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Measures the fan-out of a `bytes`-long message to `subscribers` sessions through a router
/// that `exe` starts on `port`.
///
/// # Errors
/// If the router or a session cannot start, or a put does not reach every subscriber in time.
pub fn measure(exe: &Path, port: u16, subscribers: usize, bytes: usize) -> Result<Fanout> {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = Router(
        Command::new(exe)
            .args(["router", "--listen", &endpoint])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("starting the router")?,
    );
    let config = ZenohConfig {
        mode: "client".to_owned(),
        connect: vec![endpoint.clone()],
        ..ZenohConfig::default()
    };
    let run = "00000000fa0f0000";
    let open = |role| {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            match NetSession::open(&config, role, run) {
                Ok(s) => return Ok(s),
                Err(_) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(50))
                }
                Err(e) => return Err(e).with_context(|| format!("connecting to {endpoint}")),
            }
        }
    };
    let learner = open(Role::Learner)?;
    let publisher = learner.weights_publisher()?;
    // Every subscriber counts the messages of the current round (its first 8 bytes).
    let round = Arc::new(AtomicU64::new(u64::MAX));
    let arrived = Arc::new(AtomicUsize::new(0));
    let mut sessions = Vec::with_capacity(subscribers);
    for _ in 0..subscribers {
        let session = open(Role::Actor(0))?;
        let (round, arrived) = (round.clone(), arrived.clone());
        let sub = session.subscribe_weights(move |payload| {
            let mut head = [0u8; 8];
            if let Some(first) = payload.slices().next() {
                if first.len() >= 8 {
                    head.copy_from_slice(&first[..8]);
                }
            }
            if u64::from_le_bytes(head) == round.load(Ordering::Acquire) {
                arrived.fetch_add(1, Ordering::AcqRel);
            }
        })?;
        sessions.push((session, sub));
    }
    let mut msg = vec![0u8; bytes.max(8)];
    let mut put = |k: u64| -> Result<Option<Duration>> {
        arrived.store(0, Ordering::Release);
        round.store(k, Ordering::Release);
        msg[..8].copy_from_slice(&k.to_le_bytes());
        let start = Instant::now();
        publisher.put(&msg)?;
        while arrived.load(Ordering::Acquire) < subscribers {
            if start.elapsed() > ROUND_TIMEOUT {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        Ok(Some(start.elapsed()))
    };
    // Warm-up: the routes from the router to every subscriber are declared asynchronously.
    let warm_deadline = Instant::now() + Duration::from_secs(30);
    let mut k = 0u64;
    loop {
        k += 1;
        if put(k)?.is_some() {
            break;
        }
        if Instant::now() > warm_deadline {
            bail!(
                "a weights message reached only {} of {subscribers} subscribers in 30 s",
                arrived.load(Ordering::Acquire)
            );
        }
    }
    let mut times = Vec::with_capacity(ROUNDS);
    for _ in 0..ROUNDS {
        k += 1;
        match put(k)? {
            Some(t) => times.push(t.as_secs_f64()),
            None => bail!(
                "a weights message reached {} of {subscribers} subscribers in {ROUND_TIMEOUT:?}",
                arrived.load(Ordering::Acquire)
            ),
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(Fanout {
        p50_s: times[times.len() / 2],
        max_s: times[times.len() - 1],
    })
}
