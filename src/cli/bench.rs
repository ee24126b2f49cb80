//! `llpm bench`: the benchmarks of the library's `bench` module.
#![cfg(feature = "train")]

use anyhow::Result;
use clap::{Args, Subcommand};

/// Benchmarks of the training code.
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    command: BenchCommand,
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// PPO update samples/s and whole-iteration env steps/s per env.
    Ppo(llpm_core::bench::ppo::PpoBenchArgs),
    /// Whole training runs with 1 and 2 actor processes: env steps/s and learner wait CPU.
    Scale(llpm_core::bench::scale::ScaleBenchArgs),
    /// A fleet of N actor processes (1 local, N − 1 remote behind a Zenoh router) whose env
    /// steps wait without the CPU: env steps/s and the share of batches used, per scheme.
    Fleet(llpm_core::bench::fleet::FleetBenchArgs),
    /// Rollout latency and throughput over iceoryx2 and Zenoh between processes, vs memcpy.
    Transport(llpm_core::bench::transport::TransportBenchArgs),
    /// The sending process of `bench transport` (started by it).
    #[command(hide = true)]
    TransportChild(llpm_core::bench::transport_child::TransportChildArgs),
}

/// Runs `llpm bench ...`.
pub fn run(args: BenchArgs) -> Result<()> {
    match args.command {
        BenchCommand::Ppo(a) => llpm_core::bench::ppo::run(a),
        BenchCommand::Scale(a) => llpm_core::bench::scale::run(a),
        BenchCommand::Fleet(a) => llpm_core::bench::fleet::run(a),
        BenchCommand::Transport(a) => llpm_core::bench::transport::run(a),
        BenchCommand::TransportChild(a) => llpm_core::bench::transport_child::run_child(a),
    }
}
