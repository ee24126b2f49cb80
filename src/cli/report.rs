//! `llpm report`: reports drawn from runs and car logs.

use anyhow::Result;
use clap::{Args, Subcommand};

/// `llpm report <kind>`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    #[command(subcommand)]
    kind: ReportKind,
}

/// A report.
#[derive(Debug, Subcommand)]
enum ReportKind {
    /// The paper's Fig. 4: each policy drives target paths I and II in the car runtime (sim
    /// backend, hardware parameters, delay, biases and sensor noise); the driven paths against
    /// the targets and a table of mean |d_e|, mean |θ_e| and time to the end per method.
    CarPaths(llpm::car_paths::CarPathsArgs),
}

/// Runs `llpm report`.
pub fn run(args: ReportArgs) -> Result<()> {
    match args.kind {
        ReportKind::CarPaths(args) => {
            let report = llpm::car_paths::run(&args)?;
            print!("{}", llpm::car_paths::markdown_table(&report.table));
            println!(
                "figure {}, table {}, drives {}",
                report.figure.display(),
                args.out.join("car_paths.md").display(),
                args.out.join("car_paths.json").display()
            );
        }
    }
    Ok(())
}
