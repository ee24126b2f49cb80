//! The binary's panic hook: a panic (a bug in llpm) prints one `error: internal error: …`
//! line naming the message, the thread and the source location, asks for a report and says
//! how to get a backtrace, instead of Rust's default `thread 'main' panicked at …`. The
//! process still exits with 101 when the main thread panics; `RUST_BACKTRACE=1` still prints
//! the backtrace (after the line).
//!
//! `println!` failing because stdout's reader went away (`llpm … | head`) is not a bug: the
//! process exits quietly with [`BROKEN_PIPE_EXIT_CODE`].
//!
//! [`FAULT_PANIC_ENV`] is fault injection for the tests only.

use std::backtrace::{Backtrace, BacktraceStatus};
use std::panic::PanicHookInfo;

/// Test-only fault injection, checked at startup: `main` panics (`1`) or a spawned thread
/// panics and the main thread passes its panic on (`thread`), so that the tests see what a
/// user sees when llpm has a bug.
pub const FAULT_PANIC_ENV: &str = "LLPM_FAULT_PANIC";

/// Installs the hook, for every thread of the process.
pub fn install() {
    std::panic::set_hook(Box::new(|info| {
        if reader_went_away(info) {
            // `llpm experiment --list | head`: not a bug; end quietly, as the shell's own
            // tools do when SIGPIPE kills them.
            std::process::exit(BROKEN_PIPE_EXIT_CODE);
        }
        let thread = std::thread::current();
        let backtrace = Backtrace::capture();
        eprintln!("{}", report(info, thread.name()));
        match backtrace.status() {
            BacktraceStatus::Captured => eprintln!("backtrace:\n{backtrace}"),
            _ => eprintln!("note: run with RUST_BACKTRACE=1 to print a backtrace"),
        }
    }));
}

/// The exit status after stdout's reader went away: 128 + SIGPIPE, a shell's status of a
/// command that SIGPIPE killed.
pub const BROKEN_PIPE_EXIT_CODE: i32 = 141;

/// True for `println!`'s panic when stdout is a pipe whose reader has closed it (Rust ignores
/// SIGPIPE, so the write fails with EPIPE instead of ending the process).
fn reader_went_away(info: &PanicHookInfo<'_>) -> bool {
    info.payload_as_str()
        .is_some_and(|m| m.starts_with("failed printing to stdout") && m.contains("Broken pipe"))
}

/// The lines printed for a panic: the `error:` line and the plea.
fn report(info: &PanicHookInfo<'_>, thread: Option<&str>) -> String {
    let message = info
        .payload_as_str()
        .unwrap_or("(a panic without a message)");
    let location = info
        .location()
        .map_or_else(|| "an unknown location".to_string(), ToString::to_string);
    let thread = match thread {
        Some("main") | None => String::new(),
        Some(name) => format!(" (thread `{name}`)"),
    };
    format!(
        "error: internal error: {message} at {location}{thread}\n\
         This is a bug in llpm, please report it with the command line and this output."
    )
}

/// Panics as [`FAULT_PANIC_ENV`] asks; does nothing when it is unset.
pub fn inject_fault() {
    if !cfg!(feature = "fault-injection") {
        return;
    }
    match std::env::var(FAULT_PANIC_ENV).as_deref() {
        Ok("1") => panic!("{FAULT_PANIC_ENV} is set (test-only fault injection)"),
        Ok("thread") => {
            let panicked = std::thread::Builder::new()
                .name("llpm-fault".into())
                .spawn(|| panic!("{FAULT_PANIC_ENV}=thread is set (test-only fault injection)"))
                .expect("spawning the fault thread")
                .join();
            if let Err(payload) = panicked {
                // Passed on without calling the hook again: the thread's line was printed.
                std::panic::resume_unwind(payload);
            }
        }
        _ => {}
    }
}
