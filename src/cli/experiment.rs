//! `llpm experiment GRID.toml --out DIR`: run (or `--list`) a grid of training runs.
#![cfg(feature = "train")]

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use llpm_experiment::experiment::{list, run as run_grid, Grid, RunOptions};

/// Run a grid of trainings from one TOML file: envs × methods (and `[variants.NAME]`) ×
/// trajectories × seeds, each cell into DIR/ENV/METHOD[+VARIANT]/kK/seedS.
///
/// Finished cells are skipped, interrupted ones resumed, failed ones recorded in their
/// failed.txt (`--retry-failed` runs them again). Ctrl-C stops the running cells at a
/// checkpoint; the same command resumes. `llpm report DIR` aggregates the runs.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// The grid file (top-level envs, methods, trajectories, seeds; optional [steps], set,
    /// [variants.NAME]; see experiments/*.toml).
    #[arg(value_name = "GRID.toml")]
    pub grid: PathBuf,
    /// Where the cells' run directories go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Cells run at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run the cells whose failed.txt says they failed again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Print one `llpm train` command per unfinished cell instead (for a SLURM array or GNU
    /// parallel), one per line, runnable from the current directory.
    #[arg(long)]
    pub list: bool,
}

/// Runs `llpm experiment`.
pub fn run(args: ExperimentArgs) -> Result<()> {
    let grid = Grid::read(&args.grid)?;
    let program = std::env::current_exe().context("finding the llpm executable")?;
    if args.list {
        for line in list(&grid, &args.out, &program)? {
            println!("{line}");
        }
        return Ok(());
    }
    let options = RunOptions {
        jobs: args.jobs,
        retry_failed: args.retry_failed,
        program,
    };
    let outcome = run_grid(&grid, &args.out, &options)?;
    println!(
        "{} of {} cells finished ({} before this run, {} now), {} failed{}{}; this run took {}",
        outcome.skipped + outcome.finished,
        outcome.total,
        outcome.skipped,
        outcome.finished,
        outcome.failed.len(),
        if outcome.failed.is_empty() {
            String::new()
        } else {
            " (their failed.txt say why; --retry-failed runs them again)".into()
        },
        if outcome.busy == 0 {
            String::new()
        } else {
            format!(
                ", {} left to another process running them (their run directory is locked)",
                outcome.busy
            )
        },
        llpm_experiment::experiment::progress::format_duration(outcome.wall_seconds)
    );
    for (cell, why) in &outcome.failed {
        println!("  failed: {cell}: {why}");
    }
    if outcome.interrupted {
        return Err(anyhow::Error::new(llpm_core::Interrupted)).context(format!(
            "grid {:?} stopped; `llpm experiment {} --out {}` resumes it",
            args.grid,
            args.grid.display(),
            args.out.display()
        ));
    }
    println!("next: llpm report {}", args.out.display());
    Ok(())
}
