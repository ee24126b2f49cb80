//! Findings on disk: an input that panicked, aborted or hung a target is written to
//! `<dir>/<target>-<hash>.bin`, with what happened in `<target>-<hash>.txt`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What went wrong with an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Finding {
    /// The target panicked (caught): the panic's location and message.
    Panic(String),
    /// The process died: a signal (an abort after a failed allocation, a stack overflow)
    /// or an exit status.
    Died(String),
    /// No progress within the timeout: the process was killed.
    Hang(u64),
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Finding::Panic(what) => write!(f, "panic at {what}"),
            Finding::Died(how) => write!(f, "process died: {how}"),
            Finding::Hang(s) => write!(f, "hang: no progress within {s} s"),
        }
    }
}

/// The last panic's location and message, as the panic hook saw it.
static LAST_PANIC: Mutex<String> = Mutex::new(String::new());

/// Replaces the panic hook by one that keeps the panic's location and message for
/// [`last_panic`] instead of printing it (a run may panic a million times).
pub fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        let place = info
            .location()
            .map_or_else(|| "?".into(), |l| format!("{}:{}", l.file(), l.line()));
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = format!("{place}: {message}");
        }
    }));
}

/// The location and message of the last panic [`quiet_panics`] saw.
pub fn last_panic() -> String {
    LAST_PANIC
        .lock()
        .map(|s| s.clone())
        .unwrap_or_else(|_| "?".into())
}

/// FNV-1a, 64 bits: a stable name for an input.
pub fn hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Writes `input` and a note on `finding` into `dir`; returns the input's path.
///
/// # Errors
/// If `dir` cannot be created or written.
pub fn save(
    dir: &Path,
    target: &str,
    index: u64,
    seed: u64,
    input: &[u8],
    finding: &Finding,
) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let stem = format!("{target}-{:016x}", hash(input));
    let bin = dir.join(format!("{stem}.bin"));
    std::fs::write(&bin, input)?;
    let note = format!(
        "target: {target}\ninput: {index} of seed {seed} ({} bytes)\n{finding}\nreplay: cargo run --release -p llpm-fuzz -- --target {target} --replay {}\n",
        input.len(),
        bin.display()
    );
    std::fs::write(dir.join(format!("{stem}.txt")), note)?;
    Ok(bin)
}
