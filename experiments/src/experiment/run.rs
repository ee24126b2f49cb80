//! Running a grid: each cell as an `llpm train` child process (a crash of one does not stop
//! the others), `jobs` at once; finished cells skipped, interrupted ones resumed, failed ones
//! recorded; SIGINT/SIGTERM forwarded to the running cells, which checkpoint and exit.

use std::fs::OpenOptions;
use std::io::Write;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use super::cell::{shell_line, Cell, CellState, FAILED_FILE, STDERR_FILE, STDOUT_FILE};
use super::grid::{Grid, GridError};
use super::progress::GridProgress;
use llpm_core::files::write_atomic;

/// How often running cells are polled.
const POLL: Duration = Duration::from_millis(100);
/// How long an interrupted cell may take to checkpoint before it is killed.
const STOP_TIMEOUT: Duration = Duration::from_secs(120);

/// A grid that could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The grid file.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// A file or directory of a cell.
    #[error("{path:?}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A cell's process could not be started.
    #[error("starting {program:?} for cell {cell}: {source}")]
    Spawn {
        /// The program.
        program: PathBuf,
        /// The cell.
        cell: String,
        /// Why.
        source: std::io::Error,
    },
    /// A file written atomically (`failed.txt`).
    #[error(transparent)]
    Write(#[from] llpm_nn::files::AtomicWriteError),
    /// The signal handlers could not be installed.
    #[error("installing the handler of signal {0}")]
    Signal(i32),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExperimentError + '_ {
    move |source| ExperimentError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What a grid run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridOutcome {
    /// Cells in the grid.
    pub total: usize,
    /// Cells finished before this run (skipped).
    pub skipped: usize,
    /// Cells this run finished.
    pub finished: usize,
    /// Cells that failed (this run, or earlier and not retried), and directories holding
    /// another config.
    pub failed: Vec<(String, String)>,
    /// True when SIGINT/SIGTERM stopped the grid (the next run resumes).
    pub interrupted: bool,
    /// Cells another process was running (their run directory's lock was held): left to it.
    pub busy: usize,
    /// Wall-clock seconds of this run of the grid, from reading the cells to the last exit.
    pub wall_seconds: f64,
}

/// How to run a grid.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Cells at once (at least 1).
    pub jobs: usize,
    /// Run the cells that failed before again.
    pub retry_failed: bool,
    /// The `llpm` executable the cells run.
    pub program: PathBuf,
}

/// The `llpm train` command line of every unfinished cell of `grid` under `out` (a resume
/// where the cell has a checkpoint), for a scheduler to run; cells whose directory holds
/// another config are left out with a warning.
///
/// # Errors
/// The grid's errors.
pub fn list(grid: &Grid, out: &Path, program: &Path) -> Result<Vec<String>, ExperimentError> {
    let mut lines = Vec::new();
    for cell in grid.cells(out)? {
        match cell.state() {
            CellState::Finished => {}
            CellState::Conflict(why) => tracing::warn!("{}: left out: {why}", cell.label()),
            CellState::Resumable => lines.push(shell_line(program, &cell.resume_args())),
            CellState::Fresh | CellState::Failed(_) => {
                lines.push(shell_line(program, &cell.train_args()))
            }
        }
    }
    Ok(lines)
}

/// Set by SIGINT and SIGTERM: how many arrived.
static SIGNALS: AtomicUsize = AtomicUsize::new(0);

extern "C" fn on_signal(_: libc::c_int) {
    SIGNALS.fetch_add(1, Ordering::Relaxed);
}

fn install_signal_handlers() -> Result<(), ExperimentError> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only adds to an atomic, which is async-signal-safe.
        let previous =
            unsafe { libc::signal(signal, on_signal as *const () as libc::sighandler_t) };
        if previous == libc::SIG_ERR {
            return Err(ExperimentError::Signal(signal));
        }
    }
    Ok(())
}

/// A cell's process.
struct Running {
    cell: Cell,
    child: Child,
    started: Instant,
}

/// Runs every unfinished cell of `grid` under `out`.
///
/// # Errors
/// The grid's errors, a cell directory that cannot be created, a process that cannot be
/// started. A cell that fails is not an error: it is recorded in its `failed.txt` and in the
/// outcome.
pub fn run(grid: &Grid, out: &Path, options: &RunOptions) -> Result<GridOutcome, ExperimentError> {
    let began = Instant::now();
    let cells = grid.cells(out)?;
    let mut outcome = GridOutcome {
        total: cells.len(),
        ..GridOutcome::default()
    };
    let mut queue = Vec::new();
    for cell in cells {
        match cell.state() {
            CellState::Finished => outcome.skipped += 1,
            CellState::Conflict(why) => {
                tracing::error!("{}: not run: {why}", cell.label());
                outcome.failed.push((cell.label(), why));
            }
            CellState::Failed(why) if !options.retry_failed => {
                outcome.failed.push((cell.label(), why));
            }
            CellState::Failed(_) => {
                let failed = cell.dir.join(FAILED_FILE);
                std::fs::remove_file(&failed).map_err(io(&failed))?;
                let resumable = llpm_core::train::checkpoint_path(&cell.dir).exists();
                queue.push((cell, resumable));
            }
            CellState::Resumable => queue.push((cell, true)),
            CellState::Fresh => queue.push((cell, false)),
        }
    }
    let jobs = options.jobs.max(1);
    let earlier_failures = outcome.failed.len();
    tracing::info!(
        "grid {:?}: {} cells, {} finished before, {} failed before{}, {} to run, {jobs} at once",
        grid.path,
        outcome.total,
        outcome.skipped,
        earlier_failures,
        if options.retry_failed {
            ""
        } else {
            " (--retry-failed reruns them)"
        },
        queue.len()
    );
    install_signal_handlers()?;
    let signals_before = SIGNALS.load(Ordering::Relaxed);
    let mut progress = GridProgress::new(outcome.total, outcome.skipped, earlier_failures, jobs);
    let mut queue = queue.into_iter();
    let mut running: Vec<Running> = Vec::new();
    let mut forwarded = 0;
    let mut stop_deadline: Option<Instant> = None;
    loop {
        let signals = SIGNALS.load(Ordering::Relaxed) - signals_before;
        if signals > forwarded {
            if forwarded == 0 {
                tracing::warn!(
                    "interrupted: stopping {} running cell(s) (they checkpoint); run the same command again to resume",
                    running.len()
                );
                for r in &running {
                    // SAFETY: kill(2) with a pid of our own child.
                    unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGINT) };
                }
                stop_deadline = Some(Instant::now() + STOP_TIMEOUT);
            } else {
                kill_all(&running, "a second signal");
            }
            forwarded = signals;
            outcome.interrupted = true;
        }
        if stop_deadline.is_some_and(|d| Instant::now() > d) {
            kill_all(&running, "no exit within the stop timeout");
            stop_deadline = Some(Instant::now() + STOP_TIMEOUT);
        }
        while !outcome.interrupted && running.len() < jobs {
            let Some((cell, resume)) = queue.next() else {
                break;
            };
            // Another grid over the same --out may have finished the cell since the queue was
            // built; running it again would redo its work (a held lock only stops a cell that
            // is running now).
            if matches!(cell.state(), CellState::Finished) {
                outcome.skipped += 1;
                progress.finished_elsewhere(&cell.label(), false);
                continue;
            }
            let r = start(&cell, resume, &options.program)?;
            progress.started(&cell.label());
            running.push(Running {
                cell,
                child: r,
                started: Instant::now(),
            });
        }
        if running.is_empty() {
            break;
        }
        let mut i = 0;
        while i < running.len() {
            let status = running[i]
                .child
                .try_wait()
                .map_err(io(&running[i].cell.dir))?;
            let Some(status) = status else {
                i += 1;
                continue;
            };
            let r = running.swap_remove(i);
            let wall = r.started.elapsed().as_secs_f64();
            let label = r.cell.label();
            match judge(&r.cell, status, outcome.interrupted) {
                Judged::Finished => {
                    let failed = r.cell.dir.join(FAILED_FILE);
                    if failed.exists() {
                        std::fs::remove_file(&failed).map_err(io(&failed))?;
                    }
                    outcome.finished += 1;
                    progress.stopped(&label, Some(true), wall, "");
                }
                Judged::Interrupted => progress.stopped(&label, None, wall, " (resumes next run)"),
                Judged::FinishedElsewhere => {
                    outcome.skipped += 1;
                    progress.finished_elsewhere(&label, true);
                }
                Judged::Busy => {
                    outcome.busy += 1;
                    progress.stopped(
                        &label,
                        None,
                        wall,
                        " (another process is running it; skipped)",
                    );
                }
                Judged::Failed(reason) => {
                    let failed = r.cell.dir.join(FAILED_FILE);
                    write_atomic(&failed, |w| writeln!(w, "{reason}"))?;
                    progress.stopped(&label, Some(false), wall, &format!(": {reason}"));
                    outcome.failed.push((label, reason));
                }
            }
        }
        progress.tick();
        std::thread::sleep(POLL);
    }
    progress.finish();
    outcome.wall_seconds = began.elapsed().as_secs_f64();
    Ok(outcome)
}

fn kill_all(running: &[Running], why: &str) {
    tracing::warn!("killing {} running cell(s): {why}", running.len());
    for r in running {
        // SAFETY: kill(2) of our child's process group (it leads one of its own).
        unsafe { libc::kill(-(r.child.id() as libc::pid_t), libc::SIGKILL) };
    }
}

/// Starts the cell's `llpm train` (a resume when `resume`), in a process group of its own so
/// that a terminal's Ctrl-C reaches it only through the grid, with stdout and stderr appended
/// to files in the cell's directory.
fn start(cell: &Cell, resume: bool, program: &Path) -> Result<Child, ExperimentError> {
    std::fs::create_dir_all(&cell.dir).map_err(io(&cell.dir))?;
    let args = if resume {
        cell.resume_args()
    } else {
        cell.train_args()
    };
    let append = |name: &str| {
        let path = cell.dir.join(name);
        OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(io(&path))
    };
    let stdout = append(STDOUT_FILE)?;
    let mut stderr = append(STDERR_FILE)?;
    let line = shell_line(program, &args);
    writeln!(stderr, "# llpm experiment: {line}").map_err(io(&cell.dir.join(STDERR_FILE)))?;
    tracing::debug!("{}: {line}", cell.label());
    Command::new(program)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .process_group(0)
        .spawn()
        .map_err(|source| ExperimentError::Spawn {
            program: program.to_path_buf(),
            cell: cell.label(),
            source,
        })
}

enum Judged {
    Finished,
    Interrupted,
    /// Another process holds the cell's run directory (`llpm train` exited with
    /// [`llpm_core::train::BUSY_EXIT_CODE`]): neither finished nor failed here.
    Busy,
    /// Another process finished the cell after this grid looked (`llpm train` refused to
    /// overwrite it, with [`llpm_core::train::BUSY_EXIT_CODE`]).
    FinishedElsewhere,
    Failed(String),
}

/// What a cell's exit means; `stopping` when the grid forwarded a signal to it.
fn judge(cell: &Cell, status: ExitStatus, stopping: bool) -> Judged {
    let summary = cell.dir.join("summary.json");
    if status.success() && summary.exists() {
        return Judged::Finished;
    }
    let by_signal = status
        .signal()
        .is_some_and(|s| [libc::SIGINT, libc::SIGTERM, libc::SIGKILL].contains(&s));
    if status.code() == Some(130) || (stopping && by_signal) {
        return Judged::Interrupted;
    }
    if status.code() == Some(i32::from(llpm_core::train::BUSY_EXIT_CODE)) {
        return if summary.exists() {
            Judged::FinishedElsewhere
        } else {
            Judged::Busy
        };
    }
    let how = match (status.code(), status.signal()) {
        (Some(0), _) => "exit status 0 without summary.json".to_string(),
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        (None, None) => "ended".to_string(),
    };
    let stderr = std::fs::read_to_string(cell.dir.join(STDERR_FILE)).unwrap_or_default();
    let last = stderr
        .lines()
        .rev()
        .find(|l| l.starts_with("error:"))
        .or_else(|| stderr.lines().rev().find(|l| !l.trim().is_empty()))
        .unwrap_or("(nothing on stderr)");
    Judged::Failed(format!("{how}: {}", last.trim()))
}
