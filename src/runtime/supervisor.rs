//! [`Supervisor`]: the learner's local `llpm actor` child processes — spawned, watched,
//! restarted when one dies, and killed when the supervisor is dropped.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use llpm_transport::signing::PublicKey;

/// One actor slot and its current process.
#[derive(Debug)]
struct Slot {
    id: u32,
    incarnation: u32,
    child: Option<Child>,
    /// When this slot's recent restarts happened.
    restarts: Vec<Instant>,
}

/// A slot that dies this many times within [`RESTART_WINDOW`] fails the run: the actor
/// cannot start (a bad config, a missing library), and restarting it forever would hide that.
const MAX_RESTARTS: usize = 5;
const RESTART_WINDOW: Duration = Duration::from_secs(60);

/// The local actor processes of a run.
#[derive(Debug)]
pub struct Supervisor {
    exe: PathBuf,
    run: String,
    log_dir: PathBuf,
    /// The learner's public key, which the actors trust (hex).
    trust_key: String,
    slots: Vec<Slot>,
}

impl Supervisor {
    /// Spawns actors `0..n` of run `run`, logging MCAP into `log_dir`; `first_incarnation`
    /// is 0 for a new run (a resumed run starts above the incarnations it used before). The
    /// actors accept weights signed by `trust_key` only.
    ///
    /// # Errors
    /// If the llpm executable cannot be found or a process cannot be spawned.
    pub fn spawn(
        n: usize,
        run: &str,
        log_dir: PathBuf,
        first_incarnation: u32,
        trust_key: PublicKey,
    ) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the llpm executable to spawn actors")?;
        let mut sup = Self {
            exe,
            run: run.to_string(),
            log_dir,
            trust_key: trust_key.to_string(),
            slots: Vec::new(),
        };
        for id in 0..n as u32 {
            let child = sup.start(id, first_incarnation)?;
            sup.slots.push(Slot {
                id,
                incarnation: first_incarnation,
                child: Some(child),
                restarts: Vec::new(),
            });
        }
        Ok(sup)
    }

    fn start(&self, id: u32, incarnation: u32) -> Result<Child> {
        Command::new(&self.exe)
            .arg("actor")
            .args(["--run", &self.run])
            .args(["--id", &id.to_string()])
            .args(["--incarnation", &incarnation.to_string()])
            .args(["--parent-pid", &std::process::id().to_string()])
            .args(["--trust-key", &self.trust_key])
            .arg("--log-dir")
            .arg(&self.log_dir)
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("spawning actor {id} ({:?} actor)", self.exe))
    }

    /// Restarts every actor that exited since the last call; returns their ids.
    ///
    /// # Errors
    /// If a replacement cannot be spawned, or a slot died [`MAX_RESTARTS`] times within
    /// [`RESTART_WINDOW`].
    pub fn poll(&mut self) -> Result<Vec<u32>> {
        let mut restarted = Vec::new();
        for i in 0..self.slots.len() {
            let status = match self.slots[i].child.as_mut().map(Child::try_wait) {
                Some(Ok(Some(status))) => describe(status),
                Some(Ok(None)) => continue,
                Some(Err(err)) => format!("unknown ({err})"),
                None => "not running".into(),
            };
            let (id, incarnation) = (self.slots[i].id, self.slots[i].incarnation + 1);
            let now = Instant::now();
            let recent = &mut self.slots[i].restarts;
            recent.retain(|t| now.duration_since(*t) < RESTART_WINDOW);
            if recent.len() >= MAX_RESTARTS {
                anyhow::bail!(
                    "actor {id} died {} times within {RESTART_WINDOW:?} (last: {status}); giving up — its log lines above say why",
                    recent.len() + 1
                );
            }
            recent.push(now);
            tracing::warn!("actor {id} died ({status}); restarting it (incarnation {incarnation})");
            let child = self.start(id, incarnation)?;
            self.slots[i].child = Some(child);
            self.slots[i].incarnation = incarnation;
            restarted.push(id);
        }
        Ok(restarted)
    }

    /// The highest incarnation in use.
    pub fn max_incarnation(&self) -> u32 {
        self.slots.iter().map(|s| s.incarnation).max().unwrap_or(0)
    }

    /// Waits up to `timeout` for the actors to exit (after a shutdown message), calling
    /// `meanwhile` between checks, then kills the rest. Returns how many had to be killed.
    pub fn shutdown(&mut self, timeout: Duration, mut meanwhile: impl FnMut()) -> usize {
        let start = Instant::now();
        loop {
            meanwhile();
            let mut running = 0;
            for slot in &mut self.slots {
                match slot.child.as_mut().map(Child::try_wait) {
                    Some(Ok(None)) => running += 1,
                    _ => slot.child = None,
                }
            }
            if running == 0 {
                return 0;
            }
            if start.elapsed() >= timeout {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.kill_all()
    }

    fn kill_all(&mut self) -> usize {
        let mut killed = 0;
        for slot in &mut self.slots {
            if let Some(mut child) = slot.child.take() {
                if matches!(child.try_wait(), Ok(None)) {
                    let _ = child.kill();
                    killed += 1;
                }
                let _ = child.wait();
            }
        }
        killed
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.kill_all();
    }
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => status.to_string(),
    }
}
