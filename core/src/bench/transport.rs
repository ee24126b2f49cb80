//! `llpm bench transport`: latency and throughput of one rollout batch (default T=2048 × E=8,
//! obs 11, act 3: about 1.6 MB) over memcpy (the physical limit), iceoryx2 shared memory between
//! two processes and Zenoh over TCP loopback between two processes, and the learner's CPU use
//! while it waits idle. The sender is this executable run again as the hidden
//! `llpm bench transport-child`; both processes stamp messages with the same wall clock.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use llpm_transport::net::{NetSession, Role, ZenohConfig};

use super::transport_child::{now_ns, value, Shape};
use llpm_learner::process_stats::cpu_seconds;
use llpm_transport::shm::{RolloutReceiver, ServiceSizes, ShmNode};
use llpm_transport::{decode_rollout, RolloutHeader, RolloutLayout};

/// Longest time without progress (a child starting, the next message arriving) before failing.
pub(super) const TIMEOUT: Duration = Duration::from_secs(60);
/// How long the learner sleeps per wait on the iceoryx2 event, as `llpm train` does.
const WAIT: Duration = Duration::from_millis(200);
/// How long to wait for late Zenoh messages after the child reports it has put them all.
const GRACE: Duration = Duration::from_secs(5);
/// How long a child may take to exit once its stdin is closed.
const EXIT_WAIT: Duration = Duration::from_secs(10);

/// Measure rollout-batch latency and throughput over memcpy, iceoryx2 and Zenoh (two
/// processes; plain TCP and mutual TLS), the learner's CPU use while it waits idle, and what
/// authenticating a weights message costs.
///
/// Paths: memcpy of the body (the limit), iceoryx2 shared memory between two processes, Zenoh
/// on TCP loopback and on mutual-TLS loopback (certificates of `llpm certs` in a temporary
/// directory) between two processes. Latency: `--messages` batches sent `--gap-ms` apart to an idle receiver, from the send
/// (after the sender wrote the body) until the receiver has read the whole body (for Zenoh:
/// copied out of zenoh and decoded, as the learner does). Throughput: `--messages` more
/// batches back to back, from the start of the first body write to the last batch read.
#[derive(Debug, Clone, Args)]
pub struct TransportBenchArgs {
    #[command(flatten)]
    shape: Shape,
    /// Seconds of idle waiting over which the learner's CPU use is measured.
    #[arg(long, default_value_t = 2.0)]
    idle_secs: f64,
}

/// Runs `llpm bench transport`: prints one table row per path, then the idle CPU use.
pub fn run(args: TransportBenchArgs) -> Result<()> {
    let shape = &args.shape;
    shape.check()?;
    ensure!(
        args.idle_secs.is_finite() && args.idle_secs >= 0.0,
        "--idle-secs must be a number of seconds, at least 0"
    );
    let layout = shape.layout();
    let idle = Duration::from_secs_f64(args.idle_secs);
    println!(
        "transport bench: rollout T={} E={} obs={} act={}, {:.2} MB per message, {} messages \
         (latency: {} ms apart; throughput: back to back)",
        shape.steps,
        shape.envs,
        shape.obs_dim,
        shape.act_dim,
        layout.message_bytes() as f64 / 1e6,
        shape.messages,
        shape.gap_ms
    );
    println!(
        "{:<24} {:>15} {:>12} {:>12} {:>10} {:>6}",
        "path", "median latency", "p90 latency", "throughput", "vs memcpy", "lost"
    );
    let memcpy = bench_memcpy(layout, shape.messages);
    memcpy.print(memcpy.median);
    let (shm, shm_idle) = bench_iceoryx2(shape, idle).context("iceoryx2 (2 processes)")?;
    shm.print(memcpy.median);
    let (net, net_idle) = bench_zenoh(shape, idle, None).context("zenoh tcp loopback")?;
    net.print(memcpy.median);
    let certs = tempfile::tempdir().context("a temporary directory for the certificates")?;
    let certs_dir = certs.path().join("certs");
    crate::certs::write(&crate::certs::CertsOptions {
        actors: "0".parse()?,
        ..crate::certs::CertsOptions::new(&certs_dir)
    })?;
    let (tls, _) =
        bench_zenoh(shape, idle, Some(&certs_dir)).context("zenoh mutual TLS loopback")?;
    tls.print(memcpy.median);
    println!("vs memcpy: median latency as a multiple of memcpy's median time per message");
    let secs = idle.as_secs_f64();
    println!("idle learner wait (iceoryx2 event, {secs:.1} s): CPU {shm_idle:.2} %");
    println!("idle learner wait (zenoh subscriber, {secs:.1} s): CPU {net_idle:.2} %");
    super::weights_auth::run();
    Ok(())
}

/// Reads every value of a received body (a wrapping sum of the bits, which the compiler
/// vectorises) and checks its first and last values against what the sender wrote.
fn touch(body: &[f32], seq: u64) -> Result<u32> {
    let sum = body.iter().fold(0u32, |a, v| a.wrapping_add(v.to_bits()));
    let last = body.len().saturating_sub(1);
    ensure!(
        body.first() == Some(&value(0, seq)) && body.last() == Some(&value(last, seq)),
        "rollout {seq}: the body differs from what the sender wrote"
    );
    Ok(std::hint::black_box(sum))
}

/// What the receiver notes of one message: the sender's stamps and its own time of receipt.
struct Receipt {
    seq: u64,
    sent_ns: u64,
    stream_start_ns: u64,
    received_ns: u64,
}

/// Checks and reads a received message, then stamps its receipt.
fn receipt(header: &RolloutHeader, body: &[f32], layout: RolloutLayout) -> Result<Receipt> {
    ensure!(
        header.layout() == layout && body.len() == layout.body_len(),
        "rollout {}: shape {:?} with {} values, expected {layout:?} with {}",
        header.batch_seq,
        header.layout(),
        body.len(),
        layout.body_len()
    );
    touch(body, header.batch_seq)?;
    Ok(Receipt {
        seq: header.batch_seq,
        sent_ns: header.policy_version,
        stream_start_ns: header.run_id,
        received_ns: now_ns(),
    })
}

/// One line of the table.
struct Row {
    path: &'static str,
    /// Seconds.
    median: f64,
    /// Seconds.
    p90: f64,
    /// Bytes per second.
    throughput: f64,
    lost: usize,
}

impl Row {
    /// Latency and throughput from the receipts of `2 × messages` messages of `bytes` each.
    fn from_receipts(path: &'static str, got: &[Receipt], messages: usize, bytes: usize) -> Self {
        let n = messages as u64;
        let mut latencies: Vec<f64> = got
            .iter()
            .filter(|r| r.seq < n)
            .map(|r| r.received_ns.saturating_sub(r.sent_ns) as f64 * 1e-9)
            .collect();
        let stream: Vec<&Receipt> = got.iter().filter(|r| r.seq >= n).collect();
        let throughput = match (stream.first(), stream.iter().map(|r| r.received_ns).max()) {
            (Some(first), Some(last)) => {
                let secs = last.saturating_sub(first.stream_start_ns) as f64 * 1e-9;
                (stream.len() * bytes) as f64 / secs
            }
            _ => f64::NAN,
        };
        let (median, p90) = percentiles(&mut latencies);
        Self {
            path,
            median,
            p90,
            throughput,
            lost: (2 * messages).saturating_sub(got.len()),
        }
    }

    fn print(&self, memcpy_median: f64) {
        println!(
            "{:<24} {:>15} {:>12} {:>7.2} GB/s {:>9.1}x {:>6}",
            self.path,
            fmt_secs(self.median),
            fmt_secs(self.p90),
            self.throughput / 1e9,
            self.median / memcpy_median,
            self.lost
        );
    }
}

/// Median and 90th percentile (NaN when empty).
pub(super) fn percentiles(values: &mut [f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    (values[n / 2], values[(n * 9 / 10).min(n - 1)])
}

pub(super) fn fmt_secs(s: f64) -> String {
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

/// memcpy of a body-sized buffer into another (both warm in cache after the first copy).
fn bench_memcpy(layout: RolloutLayout, messages: usize) -> Row {
    let src: Vec<f32> = (0..layout.body_len()).map(|i| value(i, 0)).collect();
    let mut dst = vec![0.0f32; src.len()];
    dst.copy_from_slice(&src);
    let mut secs: Vec<f64> = (0..messages)
        .map(|_| {
            let start = Instant::now();
            dst.copy_from_slice(std::hint::black_box(&src));
            std::hint::black_box(&mut dst);
            start.elapsed().as_secs_f64()
        })
        .collect();
    let total: f64 = secs.iter().sum();
    let (median, p90) = percentiles(&mut secs);
    Row {
        path: "memcpy",
        median,
        p90,
        throughput: (messages * src.len() * 4) as f64 / total,
        lost: 0,
    }
}

/// The learner's end over iceoryx2; returns the row and the idle CPU use in percent.
fn bench_iceoryx2(shape: &Shape, idle: Duration) -> Result<(Row, f64)> {
    let run = unique_run();
    let layout = shape.layout();
    let node = ShmNode::create(&format!("llpm-bench-{run}"))
        .context("creating the bench's iceoryx2 node")?;
    let receiver = RolloutReceiver::create(&node, &run, ServiceSizes::for_actors(1))
        .context("creating the bench's rollout service")?;
    let mut child = ChildGuard::spawn("iceoryx2 sender", &run, shape, None, None)?;
    let total = 2 * shape.messages;
    let mut got = Vec::with_capacity(total);
    let mut progress = Instant::now();
    while got.len() < total {
        while let Some(sample) = receiver.receive()? {
            got.push(receipt(sample.user_header(), sample.payload(), layout)?);
            progress = Instant::now();
        }
        if got.len() == total {
            break;
        }
        child.check_running()?;
        ensure!(
            progress.elapsed() < TIMEOUT,
            "no rollout arrived over iceoryx2 for {TIMEOUT:?} ({} of {total} received)",
            got.len()
        );
        receiver.wait(WAIT)?;
    }
    let cpu = idle_cpu_percent(idle, || {
        receiver.wait(WAIT)?;
        let mut unexpected = 0;
        while receiver.receive()?.is_some() {
            unexpected += 1;
        }
        Ok(unexpected)
    })?;
    child.finish()?;
    let row = Row::from_receipts(
        "iceoryx2 (2 processes)",
        &got,
        shape.messages,
        layout.message_bytes(),
    );
    Ok((row, cpu))
}

/// The learner's end over Zenoh (listening on a free loopback port, with mutual TLS when
/// `tls_dir` holds `llpm certs` files); returns the row and the idle CPU use in percent.
fn bench_zenoh(shape: &Shape, idle: Duration, tls_dir: Option<&Path>) -> Result<(Row, f64)> {
    let run = unique_run();
    let layout = shape.layout();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free TCP port on 127.0.0.1")?
        .port();
    let protocol = if tls_dir.is_some() { "tls" } else { "tcp" };
    let endpoint = format!("{protocol}/127.0.0.1:{port}");
    let config = ZenohConfig {
        listen: vec![endpoint.clone()],
        tls: tls_dir.map(|dir| crate::certs::tls_in_dir(dir, Role::Learner)),
        ..ZenohConfig::default()
    };
    let session = NetSession::open(&config, Role::Learner, &run)
        .with_context(|| format!("opening the bench's Zenoh session on {endpoint}"))?;
    // As the learner does: copy out of zenoh in its callback, decode on the receiving thread.
    let (tx, inbox) = mpsc::channel::<Vec<u8>>();
    let _subscription = session.subscribe_rollouts(move |_actor, payload| {
        let mut bytes = Vec::new();
        payload.copy_into(&mut bytes);
        let _ = tx.send(bytes);
    })?;
    let mut child = ChildGuard::spawn("Zenoh publisher", &run, shape, Some(&endpoint), tls_dir)?;
    let total = 2 * shape.messages;
    let mut got = Vec::with_capacity(total);
    let mut body = Vec::new();
    let mut progress = Instant::now();
    let mut all_put: Option<Instant> = None;
    while got.len() < total {
        match inbox.recv_timeout(WAIT) {
            Ok(bytes) => {
                let header = decode_rollout(&bytes, &mut body).context("decoding a rollout")?;
                got.push(receipt(&header, &body, layout)?);
                progress = Instant::now();
                continue;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the Zenoh subscription closed"),
        }
        child.check_running()?;
        if all_put.is_none() && child.reported_done() {
            all_put = Some(Instant::now());
        }
        if all_put.is_some_and(|t| t.elapsed() > GRACE) {
            break; // the rest is lost: reported in the row
        }
        ensure!(
            progress.elapsed() < TIMEOUT,
            "no rollout arrived over Zenoh for {TIMEOUT:?} ({} of {total} received)",
            got.len()
        );
    }
    let cpu = idle_cpu_percent(idle, || match inbox.recv_timeout(WAIT) {
        Ok(_) => Ok(1),
        Err(_) => Ok(0),
    })?;
    child.finish()?;
    let row = Row::from_receipts(
        if tls_dir.is_some() {
            "zenoh mTLS loopback"
        } else {
            "zenoh tcp loopback"
        },
        &got,
        shape.messages,
        layout.message_bytes(),
    );
    Ok((row, cpu))
}

/// Repeats `wait_once` (one learner wait; returns the messages that arrived, none expected)
/// for `idle` and returns this process's CPU time over that time, in percent of one core.
fn idle_cpu_percent(idle: Duration, mut wait_once: impl FnMut() -> Result<usize>) -> Result<f64> {
    let cpu_now = || cpu_seconds().context("reading this process's CPU time from /proc/self");
    let cpu = cpu_now()?;
    let start = Instant::now();
    let mut unexpected = 0;
    while start.elapsed() < idle {
        unexpected += wait_once()?;
    }
    let wall = start.elapsed().as_secs_f64();
    let used = cpu_now()? - cpu;
    ensure!(
        unexpected == 0,
        "{unexpected} message(s) arrived during the idle wait"
    );
    Ok(if wall > 0.0 { 100.0 * used / wall } else { 0.0 })
}

/// A run string no other bench shares: process id and time, in hex.
fn unique_run() -> String {
    format!("bench-{:x}-{:x}", std::process::id(), now_ns())
}

/// A running `llpm bench transport-child`; dropping it kills the process if it still runs.
struct ChildGuard {
    what: &'static str,
    child: Child,
    stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<String>,
    done: bool,
}

impl ChildGuard {
    /// Spawns this executable as the child of run `run` (over Zenoh to `zenoh` if given).
    fn spawn(
        what: &'static str,
        run: &str,
        shape: &Shape,
        zenoh: Option<&str>,
        tls_dir: Option<&Path>,
    ) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the llpm executable")?;
        let mut command = Command::new(&exe);
        command
            .args(["bench", "transport-child", "--run", run])
            .args(shape.to_args())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        if let Some(endpoint) = zenoh {
            command.args(["--zenoh", endpoint]);
        }
        if let Some(dir) = tls_dir {
            command.arg("--tls-dir").arg(dir);
        }
        let mut child = command
            .spawn()
            .with_context(|| format!("spawning the {what} ({exe:?} bench transport-child)"))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().context("the child's stdout")?;
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Self {
            what,
            child,
            stdin,
            lines,
            done: false,
        })
    }

    /// Fails if the child has exited (it only exits once its stdin is closed).
    fn check_running(&mut self) -> Result<()> {
        let status = self
            .child
            .try_wait()
            .context("checking the child process")?;
        if let Some(status) = status {
            bail!(
                "the {} (child process) exited early with {status}; see its error above",
                self.what
            );
        }
        Ok(())
    }

    /// Whether the child has printed `done` (every message sent or put).
    fn reported_done(&mut self) -> bool {
        while let Ok(line) = self.lines.try_recv() {
            self.done |= line.starts_with("done");
        }
        self.done
    }

    /// Closes the child's stdin (it then exits) and waits for a successful exit.
    fn finish(mut self) -> Result<()> {
        drop(self.stdin.take());
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().context("waiting for the child")? {
                ensure!(status.success(), "the {} exited with {status}", self.what);
                return Ok(());
            }
            ensure!(
                start.elapsed() < EXIT_WAIT,
                "the {} did not exit within {EXIT_WAIT:?} of the end",
                self.what
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::super::transport_child::{fill_body, stamped_header};
    use super::*;

    #[test]
    fn bench_transport_helpers() {
        let layout = RolloutLayout {
            steps: 4,
            envs: 2,
            obs_dim: 3,
            act_dim: 1,
        };
        let mut body = vec![0.0; layout.body_len()];
        fill_body(&mut body, 7);
        let header = stamped_header(layout, 7, 0);
        let got = receipt(&header, &body, layout).unwrap();
        assert_eq!((got.seq, got.stream_start_ns), (7, 0));
        assert!(got.received_ns >= got.sent_ns);
        assert!(touch(&body, 8).is_err());
        let mut v = vec![3.0, 1.0, 2.0];
        assert_eq!(percentiles(&mut v), (2.0, 3.0));
        assert!(cpu_seconds().unwrap() > 0.0);
        let shape = Shape {
            steps: 1,
            envs: 2,
            obs_dim: 3,
            act_dim: 4,
            messages: 5,
            gap_ms: 6,
        };
        assert_eq!(shape.to_args().len(), 12);
    }
}
