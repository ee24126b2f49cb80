//! `llpm sim`: simulator tools of the library's `sim_tools` module.
#![cfg(feature = "train")]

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
    Replay(llpm_core::sim_tools::ReplayArgs),
    Bench(llpm_core::sim_tools::BenchArgs),
}

/// Runs `llpm sim ...`.
pub fn run(args: SimArgs) -> Result<()> {
    match args.command {
        SimCommand::Replay(a) => llpm_core::sim_tools::replay(a),
        SimCommand::Bench(a) => llpm_core::sim_tools::bench(a),
    }
}
