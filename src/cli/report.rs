//! `llpm report`: reports drawn from runs and car logs.
#![cfg(feature = "train")]

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};

/// `llpm report DIR` or `llpm report <kind>`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ReportArgs {
    /// A directory of runs (an `llpm experiment --out DIR`, or any tree of run directories
    /// with summary.json): results.csv, report.md and the figures go to DIR/report.
    #[arg(value_name = "DIR")]
    dir: Option<PathBuf>,
    /// First run `llpm certify` (20 start states, seed 1000) on every finished run with a
    /// fitted V that has no certificate yet, so that the report includes them.
    #[arg(long)]
    certify: bool,
    #[command(subcommand)]
    kind: Option<ReportKind>,
}

/// A report.
#[derive(Debug, Subcommand)]
enum ReportKind {
    /// The paper's Fig. 4: each policy drives target paths I and II in the car runtime (sim
    /// backend, hardware parameters, delay, biases and sensor noise); the driven paths against
    /// the targets and a table of mean |d_e|, mean |θ_e| and time to the end per method.
    CarPaths(llpm_experiment::car_paths::CarPathsArgs),
}

/// Runs `llpm report`.
pub fn run(args: ReportArgs) -> Result<()> {
    match (args.kind, args.dir) {
        (Some(ReportKind::CarPaths(args)), _) => {
            let report = llpm_experiment::car_paths::run(&args)?;
            print!("{}", llpm_experiment::car_paths::markdown_table(&report.table));
            println!(
                "figure {}, table {}, drives {}",
                report.figure.display(),
                args.out.join("car_paths.md").display(),
                args.out.join("car_paths.json").display()
            );
        }
        (None, Some(dir)) => {
            if args.certify {
                for run in llpm_experiment::report::aggregate::find_runs(&dir)? {
                    let with_v = !matches!(run.method.as_str(), "gaifo" | "true-reward");
                    let done = llpm_experiment::certify::read_certificate(&run.dir).is_some();
                    if run.status() != "finished" || !with_v || done {
                        continue;
                    }
                    let outcome = llpm_experiment::certify::run(&llpm_experiment::certify::CertifyArgs {
                        run: run.dir.clone(),
                        episodes: 20,
                        seed: 1000,
                        goal_fraction: 0.01,
                        out: None,
                    })?;
                    tracing::info!("certified {:?}", outcome.files.0);
                }
            }
            let written = llpm_experiment::report::experiment::report(&dir)?;
            println!(
                "{} runs ({} finished, {} with the fit rejected, {} failed otherwise) -> {}",
                written.runs,
                written.finished,
                written.fit_rejected,
                written.runs - written.finished - written.fit_rejected,
                written.dir.display()
            );
            for file in &written.files {
                println!("  {}", file.display());
            }
        }
        (None, None) => bail!("give a directory of runs (`llpm report DIR`) or a report kind (`llpm report car-paths --help`)"),
    }
    Ok(())
}
