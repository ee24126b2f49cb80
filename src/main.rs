//! llpm: learn stabilization controllers from expert state-only observations.
//! The command-line front end: parses arguments, then calls one library function per
//! subcommand and prints errors with their full context.

mod cli;
mod faults;
mod panic_hook;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    panic_hook::install();
    let args = cli::Cli::parse();
    init_logging(args.verbose);
    faults::warn_if_set();
    panic_hook::inject_fault();
    // A bare `llpm` runs the main job on the built-in default.
    let result = match args.command {
        Some(command) => cli::run(command),
        #[cfg(feature = "train")]
        None => cli::run_default(),
        #[cfg(not(feature = "train"))]
        None => Err(anyhow::anyhow!(
            "this llpm is a car build (without the `train` feature): run `llpm car --help`"
        )),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        #[cfg(feature = "train")]
        Err(err) if err.chain().any(|e| e.is::<llpm_core::Interrupted>()) => {
            eprintln!("llpm: interrupted; the run's checkpoint was written ({err:#})");
            ExitCode::from(130)
        }
        #[cfg(feature = "train")]
        Err(err)
            if err.chain().any(|e| {
                e.is::<llpm_core::train::RunDirBusy>() || e.is::<llpm_core::train::RunDirFinished>()
            }) =>
        {
            eprintln!("error: {err:#}");
            ExitCode::from(llpm_core::train::BUSY_EXIT_CODE)
        }
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// Logs to stderr; `RUST_LOG` overrides the level that `-v` picks. Zenoh's failed links are
/// printed whatever the level, in llpm's words (`llpm_transport::net::refusals`).
fn init_logging(verbose: u8) {
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    use tracing_subscriber::Layer as _;
    // Zenoh logs through tracing too: only its errors, unless -v asks for more.
    let default = match verbose {
        0 => "info,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error,zenoh_link_tls=error,zenoh_runtime=error,zenoh_config=error",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let log = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .with_filter(filter);
    tracing_subscriber::registry()
        .with(log)
        .with(llpm_transport::net::refusals::RefusalLayer::new(true).filtered())
        .init();
}
