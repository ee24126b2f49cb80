//! The run: a supervisor process forks a worker that runs inputs `next..inputs` under a
//! memory limit, each under `catch_unwind`; when the worker dies (an abort after a failed
//! allocation, a stack overflow) or stops making progress, the supervisor makes the input
//! again from `(seed, index)`, saves it and forks a new worker from the next input.
//!
//! Counters live in a shared anonymous mapping, so they survive a worker's death. The
//! supervisor is single-threaded when it forks (nothing here starts a thread), as `fork`
//! requires.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering::SeqCst};
use std::time::{Duration, Instant};

use crate::crash::{self, Finding};
use crate::mutate::Mutator;
use crate::target::Target;

/// How to run one target.
#[derive(Debug, Clone)]
pub struct Options {
    /// Inputs to run.
    pub inputs: u64,
    /// Seed of the inputs' mutations.
    pub seed: u64,
    /// Address-space limit of the worker process, in MiB.
    pub mem_mib: u64,
    /// A worker that finishes no input for this long is killed and its input saved as a hang.
    pub timeout_s: u64,
    /// Where findings are written.
    pub crashes: PathBuf,
    /// Print how often each rejection reason came up (numbers elided), when a worker ends.
    pub reasons: bool,
}

impl Options {
    /// Saves the input `index` (of this run's seed) that gave `finding` on `target` under
    /// `crashes`, as [`crash::save`] does; returns the input's path.
    fn save(
        &self,
        target: &str,
        index: u64,
        input: &[u8],
        finding: &Finding,
    ) -> std::io::Result<PathBuf> {
        crash::save(&self.crashes, target, index, self.seed, input, finding)
    }
}

/// What a run found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// The target.
    pub target: String,
    /// Inputs run (including those that panicked, died or hung).
    pub inputs: u64,
    /// Inputs the target accepted.
    pub accepted: u64,
    /// Inputs the target rejected with an error.
    pub rejected: u64,
    /// Inputs that panicked.
    pub panics: u64,
    /// Inputs that killed the worker process.
    pub died: u64,
    /// Inputs that hung the worker.
    pub hangs: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

impl Summary {
    /// Panics, deaths and hangs.
    pub fn findings(&self) -> u64 {
        self.panics + self.died + self.hangs
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let build = if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        };
        write!(
            f,
            "{} [{build}]: inputs={} inputs/s={:.0} rejected={} accepted={} panics={} died={} hangs={} ({:.1} s)",
            self.target,
            self.inputs,
            self.inputs as f64 / self.seconds.max(1e-9),
            self.rejected,
            self.accepted,
            self.panics,
            self.died,
            self.hangs,
            self.seconds
        )
    }
}

/// Counters shared by the supervisor and its workers.
#[derive(Default)]
struct Counters {
    /// The input a worker is running.
    current: AtomicU64,
    /// Inputs finished (all workers).
    done: AtomicU64,
    accepted: AtomicU64,
    rejected: AtomicU64,
    panics: AtomicU64,
}

impl Counters {
    /// A zeroed shared anonymous mapping, inherited by forked workers; never unmapped.
    fn shared() -> &'static Counters {
        let len = std::mem::size_of::<Counters>();
        // SAFETY: a fresh anonymous mapping of `len` bytes; zero bytes are valid
        // `AtomicU64`s, and the mapping is never unmapped, so `'static` holds.
        unsafe {
            let p = libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED | libc::MAP_ANONYMOUS,
                -1,
                0,
            );
            assert!(p != libc::MAP_FAILED, "mmap of the fuzz counters failed");
            &*(p as *const Counters)
        }
    }
}

/// Limits this process's address space to `mib` MiB, so that an allocation bomb fails
/// (and aborts the worker) instead of exhausting the machine.
pub fn limit_memory(mib: u64) -> std::io::Result<()> {
    let bytes = mib.saturating_mul(1 << 20) as libc::rlim_t;
    let limit = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: `setrlimit` reads the struct we pass.
    if unsafe { libc::setrlimit(libc::RLIMIT_AS, &limit) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Runs `options.inputs` inputs of `target`, saving findings to `options.crashes`.
///
/// # Errors
/// If a worker cannot be forked or waited for.
pub fn run(target: &mut dyn Target, options: &Options) -> std::io::Result<Summary> {
    let mutator = Mutator::new(target.seeds(), target.shape(), options.seed);
    let counters = Counters::shared();
    let start = Instant::now();
    let (mut died, mut hangs, mut next) = (0, 0, 0);
    while next < options.inputs {
        counters.current.store(next, SeqCst);
        // SAFETY: this process is single-threaded here (see the module docs).
        let pid = unsafe { libc::fork() };
        if pid < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if pid == 0 {
            worker(target, &mutator, counters, next, options);
        }
        let (status, hung) = supervise(pid, counters, options.timeout_s)?;
        if !hung && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0 {
            break;
        }
        let index = counters.current.load(SeqCst);
        let finding = if hung {
            hangs += 1;
            Finding::Hang(options.timeout_s)
        } else {
            died += 1;
            Finding::Died(describe(status))
        };
        let mut input = Vec::new();
        mutator.input(index, &mut input);
        let path = options.save(target.name(), index, &input, &finding)?;
        eprintln!("input {index}: {finding} -> {}", path.display());
        next = index + 1;
    }
    Ok(Summary {
        target: target.name().to_string(),
        inputs: counters.done.load(SeqCst) + died + hangs,
        accepted: counters.accepted.load(SeqCst),
        rejected: counters.rejected.load(SeqCst),
        panics: counters.panics.load(SeqCst),
        died,
        hangs,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The worker: inputs `first..`, then `_exit(0)`. Never returns.
fn worker(
    target: &mut dyn Target,
    mutator: &Mutator,
    counters: &Counters,
    first: u64,
    options: &Options,
) -> ! {
    let code = match limit_memory(options.mem_mib) {
        Ok(()) => {
            crash::quiet_panics();
            let mut seen = HashSet::new();
            let mut reasons = BTreeMap::new();
            let mut input = Vec::new();
            for index in first..options.inputs {
                counters.current.store(index, SeqCst);
                mutator.input(index, &mut input);
                let outcome = catch_unwind(AssertUnwindSafe(|| {
                    target.run(&input).map_err(|e| e.to_string())
                }));
                match outcome {
                    Ok(Ok(())) => counters.accepted.fetch_add(1, SeqCst),
                    Ok(Err(reason)) => {
                        if options.reasons {
                            *reasons.entry(elide_numbers(&reason)).or_insert(0u64) += 1;
                        }
                        counters.rejected.fetch_add(1, SeqCst)
                    }
                    Err(_) => {
                        let finding = Finding::Panic(crash::last_panic());
                        let saved = options.save(target.name(), index, &input, &finding);
                        if let Finding::Panic(what) = &finding {
                            if seen.insert(what.clone()) {
                                match saved {
                                    Ok(path) => {
                                        eprintln!("input {index}: {finding} -> {}", path.display())
                                    }
                                    Err(e) => {
                                        eprintln!("input {index}: {finding} (not saved: {e})")
                                    }
                                }
                            }
                        }
                        counters.panics.fetch_add(1, SeqCst)
                    }
                };
                counters.done.fetch_add(1, SeqCst);
            }
            print_reasons(&reasons);
            0
        }
        Err(e) => {
            eprintln!("cannot limit the worker's memory: {e}");
            2
        }
    };
    let _ = std::io::stderr().flush();
    // SAFETY: ends the forked worker without running the supervisor's destructors.
    unsafe { libc::_exit(code) }
}

/// `reason` with every run of digits replaced by `#`, so that reasons group by kind.
fn elide_numbers(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    for c in reason.chars() {
        if !c.is_ascii_digit() {
            out.push(c);
        } else if !out.ends_with('#') {
            out.push('#');
        }
    }
    out
}

/// The rejection reasons of one worker, most frequent first.
fn print_reasons(reasons: &BTreeMap<String, u64>) {
    let mut sorted: Vec<_> = reasons.iter().collect();
    sorted.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    for (reason, n) in sorted {
        eprintln!("{n:>9}  {reason}");
    }
}

/// Waits for `pid`; kills it if no input finishes for `timeout_s`. Returns the wait status
/// and whether it was killed for hanging.
fn supervise(
    pid: libc::pid_t,
    counters: &Counters,
    timeout_s: u64,
) -> std::io::Result<(i32, bool)> {
    let timeout = Duration::from_secs(timeout_s);
    let (mut last, mut since) = (counters.done.load(SeqCst), Instant::now());
    loop {
        let mut status = 0;
        // SAFETY: waits for our own child.
        let r = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
        if r == pid {
            return Ok((status, false));
        }
        if r < 0 {
            return Err(std::io::Error::last_os_error());
        }
        std::thread::sleep(Duration::from_millis(20));
        let done = counters.done.load(SeqCst);
        if done != last {
            (last, since) = (done, Instant::now());
        } else if since.elapsed() > timeout {
            // SAFETY: kills and reaps our own child.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
                libc::waitpid(pid, &mut status, 0);
            }
            return Ok((status, true));
        }
    }
}

/// How a worker ended, from its wait status.
fn describe(status: i32) -> String {
    if libc::WIFSIGNALED(status) {
        let sig = libc::WTERMSIG(status);
        let name = match sig {
            libc::SIGABRT => "SIGABRT: an abort, e.g. a failed allocation",
            libc::SIGSEGV => "SIGSEGV: e.g. a stack overflow",
            libc::SIGKILL => "SIGKILL",
            libc::SIGBUS => "SIGBUS",
            libc::SIGFPE => "SIGFPE",
            libc::SIGILL => "SIGILL",
            _ => "",
        };
        format!("signal {sig} {name}")
    } else {
        format!("exit status {}", libc::WEXITSTATUS(status))
    }
}

/// Runs one saved input in this process under the memory limit, with the default panic
/// hook (a panic prints its message and location and ends the process with status 101).
///
/// # Errors
/// If the file cannot be read or the memory limit set.
pub fn replay(target: &mut dyn Target, file: &Path, mem_mib: u64) -> std::io::Result<String> {
    let input = std::fs::read(file)?;
    limit_memory(mem_mib)?;
    Ok(match target.run(&input) {
        Ok(()) => format!("{}: {} bytes accepted", target.name(), input.len()),
        Err(e) => format!("{}: {} bytes rejected: {e}", target.name(), input.len()),
    })
}
