//! [`Supervisor`]: the learner's local `llpm actor` child processes — spawned, watched,
//! restarted with a back-off when one dies, retired when one keeps dying, and killed when the
//! supervisor is dropped.
#![cfg(feature = "train")]

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use llpm_actors::OnActorFailure;
use llpm_learner::intake::SlotChanges;
use llpm_transport::signing::PublicKey;

/// What an actor slot is doing.
#[derive(Debug)]
enum SlotState {
    /// Its process runs.
    Running(Child),
    /// Its process died; a successor starts at `at` (the back-off).
    Waiting {
        /// When to start the successor.
        at: Instant,
    },
    /// It died too often and is not restarted any more.
    Retired,
}

/// One actor slot and its current process.
#[derive(Debug)]
struct Slot {
    id: u32,
    incarnation: u32,
    state: SlotState,
    /// Whether the current incarnation delivered an admissible batch.
    delivered: bool,
    /// Deaths in a row of incarnations that delivered nothing.
    idle_deaths: usize,
}

/// A slot whose incarnations die this many times in a row without delivering a batch is given
/// up on (retired or failing the run, as `[actors] on_failure` says): the actor cannot work
/// (a bad config, a missing library, a crash on start), and restarting it forever would hide
/// that. An actor killed after it delivered — by an operator, the OOM killer, a flaky host —
/// starts the count again, however often that happens.
const MAX_IDLE_DEATHS: usize = 6;
/// The wait before restarting a slot after its `n`-th death in a row without a batch: none
/// after the first (a killed actor comes back at once), then 0.25 s doubling (0.25, 0.5, 1,
/// 2 s).
fn backoff(idle_deaths: usize) -> Duration {
    match idle_deaths {
        0 | 1 => Duration::ZERO,
        n => Duration::from_millis(250 << (n - 2).min(4)),
    }
}

/// The local actor processes of a run.
#[derive(Debug)]
pub struct Supervisor {
    exe: PathBuf,
    run: String,
    log_dir: PathBuf,
    /// The learner's public key, which the actors trust (hex).
    trust_key: String,
    on_failure: OnActorFailure,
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
        on_failure: OnActorFailure,
    ) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the llpm executable to spawn actors")?;
        let mut sup = Self {
            exe,
            run: run.to_string(),
            log_dir,
            trust_key: trust_key.to_string(),
            on_failure,
            slots: Vec::new(),
        };
        for id in 0..n as u32 {
            let child = sup.start(id, first_incarnation)?;
            sup.slots.push(Slot {
                id,
                incarnation: first_incarnation,
                state: SlotState::Running(child),
                delivered: false,
                idle_deaths: 0,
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

    /// Notes that actor `id`'s incarnation `incarnation` delivered a batch.
    pub fn delivered(&mut self, id: u32, incarnation: u32) {
        if let Some(slot) = self
            .slots
            .iter_mut()
            .find(|s| s.id == id && s.incarnation == incarnation)
        {
            slot.delivered = true;
        }
    }

    /// Notes every actor that exited since the last call, restarts those whose back-off is
    /// over, and gives up on slots whose incarnations died [`MAX_IDLE_DEATHS`] times in a row
    /// without delivering a batch.
    ///
    /// # Errors
    /// If a replacement cannot be spawned; if a slot is given up on with `on_failure =
    /// "fail"`, or the last living slot is.
    pub fn poll(&mut self) -> Result<SlotChanges> {
        let mut changes = SlotChanges::default();
        let now = Instant::now();
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            let status = match &mut slot.state {
                SlotState::Retired => continue,
                SlotState::Waiting { at } if *at > now => continue,
                SlotState::Waiting { .. } => None,
                SlotState::Running(child) => match child.try_wait() {
                    Ok(None) => continue,
                    Ok(Some(status)) => Some(describe(status)),
                    Err(err) => Some(format!("unknown ({err})")),
                },
            };
            let id = slot.id;
            if let Some(status) = status {
                slot.idle_deaths = if slot.delivered {
                    1
                } else {
                    slot.idle_deaths + 1
                };
                slot.delivered = false;
                let deaths = slot.idle_deaths;
                if deaths >= MAX_IDLE_DEATHS {
                    slot.state = SlotState::Retired;
                    self.give_up(id, deaths, &status)?;
                    changes.retired.push(id);
                    continue;
                }
                let wait = backoff(deaths);
                tracing::warn!(
                    "actor {id} died ({status}); restarting it {}(incarnation {})",
                    if wait.is_zero() {
                        String::new()
                    } else {
                        format!("in {wait:?} ")
                    },
                    slot.incarnation + 1
                );
                if !wait.is_zero() {
                    slot.state = SlotState::Waiting { at: now + wait };
                    continue;
                }
            }
            let incarnation = self.slots[i].incarnation + 1;
            let child = self.start(id, incarnation)?;
            self.slots[i].state = SlotState::Running(child);
            self.slots[i].incarnation = incarnation;
            changes.restarted.push(id);
        }
        Ok(changes)
    }

    /// Retires slot `id` after `deaths` recent deaths, or fails as the policy says.
    fn give_up(&self, id: u32, deaths: usize, status: &str) -> Result<()> {
        let why = format!(
            "actor {id} died {deaths} times in a row without delivering a batch (last: {status})"
        );
        if self.on_failure == OnActorFailure::Fail {
            anyhow::bail!(
                "{why}; giving up ([actors] on_failure = \"fail\") — its log lines above say why"
            );
        }
        let living = self
            .slots
            .iter()
            .filter(|s| !matches!(s.state, SlotState::Retired))
            .count();
        if living == 0 {
            anyhow::bail!(
                "{why}, and every other actor slot was retired before: giving up — their log lines above say why"
            );
        }
        tracing::error!(
            "{why}; retiring it: the {living} living actor slot(s) make up its batches ([actors] on_failure = \"fail\" would end the run)"
        );
        Ok(())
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
                let alive = match &mut slot.state {
                    SlotState::Running(child) => matches!(child.try_wait(), Ok(None)),
                    SlotState::Waiting { .. } | SlotState::Retired => false,
                };
                if alive {
                    running += 1;
                } else {
                    slot.state = SlotState::Retired;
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
            if let SlotState::Running(mut child) =
                std::mem::replace(&mut slot.state, SlotState::Retired)
            {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slot_comes_back_at_once_then_after_a_doubling_wait_capped_at_four_seconds() {
        let waits: Vec<u64> = (0..9).map(|n| backoff(n).as_millis() as u64).collect();
        assert_eq!(waits, [0, 0, 250, 500, 1000, 2000, 4000, 4000, 4000]);
    }

    #[test]
    fn exit_codes_and_signals_are_described() {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(describe(ExitStatus::from_raw(3 << 8)), "exit code 3");
        assert_eq!(describe(ExitStatus::from_raw(9)), "killed by signal 9");
    }
}
