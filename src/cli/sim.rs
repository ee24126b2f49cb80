//! `llpm sim`: simulator tools of the library's `sim_tools` module.

use anyhow::Result;
use clap::{Args, Subcommand};

/// Simulator tools: replay an action sequence, measure step rates.
#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Debug, Subcommand)]
enum SimCommand {
    Replay(llpm::sim_tools::ReplayArgs),
    Bench(llpm::sim_tools::BenchArgs),
}

/// Runs `llpm sim ...`.
pub fn run(args: SimArgs) -> Result<()> {
    match args.command {
        SimCommand::Replay(a) => llpm::sim_tools::replay(a),
        SimCommand::Bench(a) => llpm::sim_tools::bench(a),
    }
}
