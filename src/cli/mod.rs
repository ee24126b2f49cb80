//! The subcommands of `llpm`, a file each: parse, call one library function, print.

mod actor;
mod bench;
mod certs;
mod experiment;
mod report;
mod sim;
mod train;

#[cfg(feature = "train")]
pub use train::run_default;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Learn stabilization controllers from expert state-only observations (LSO-LLPM).
///
/// llpm fits a Lyapunov-like proxy model to expert state sequences, turns it into a
/// reward, and trains a policy with PPO.
#[derive(Debug, Parser)]
#[command(name = "llpm", version, about, long_about = None)]
pub struct Cli {
    /// More log output (-v debug, -vv trace); `RUST_LOG` overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// What to do; without one, llpm runs its main job: LLPM on car path tracking from 10
    /// built-in expert trajectories, into runs/<time>-car-llpm.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// A subcommand.
#[derive(Debug, Subcommand)]
pub enum Command {
    #[cfg(feature = "train")]
    /// Run an env's built-in expert and write a state-only dataset (NPZ or CSV) and a summary.
    Expert(llpm_core::expert::ExpertArgs),
    #[cfg(feature = "train")]
    /// Evaluate a policy (random, expert or a trained file): task return and episode length.
    Eval(llpm_core::eval::EvalArgs),
    #[cfg(feature = "train")]
    /// Fit a proxy model (llpm, llpm-paper, lyap-risk, quadratic) to expert observations.
    Fit(llpm_core::fit::FitArgs),
    #[cfg(feature = "train")]
    /// An empirical stability certificate of a trained run: how often its fitted V decreases
    /// along closed-loop rollouts, and the largest sub-level set of V where it always did.
    Certify(llpm_experiment::certify::CertifyArgs),
    #[cfg(feature = "train")]
    /// Train a policy from expert observations (llpm, gaifo, quadratic, lyap-risk, ...).
    Train(train::TrainArgs),
    #[cfg(feature = "train")]
    /// Run a grid of trainings (envs × methods × trajectories × seeds) from one TOML file;
    /// skips finished cells, resumes interrupted ones; `--list` prints their commands.
    Experiment(experiment::ExperimentArgs),
    #[cfg(feature = "train")]
    /// Join a running training as an actor process (local or remote over Zenoh).
    Actor(actor::ActorArgs),
    /// Run a Zenoh router that learners and remote actors connect to.
    Router(llpm_core::runtime::router::RouterArgs),
    /// Write a weights-signing key pair: KEY (secret, for `[transport] signing_key`) and
    /// KEY.pub (for `llpm actor --trust-key`).
    Keygen(KeygenArgs),
    /// Write a CA and role certificates for authenticated Zenoh (`[transport.zenoh] tls`).
    Certs(certs::CertsArgs),
    /// Drive a robot car (simulated, or a vehicle bridge over Zenoh) with the signed policy
    /// it holds, taking live policy updates; a watchdog stops it.
    Car(llpm_core::car::CarArgs),
    /// Sign a policy and send it to a car; waits for the car's acknowledgement.
    Push(llpm_core::car::PushArgs),
    /// Send `estop` or `resume` to a car; waits for its answer.
    CarControl(llpm_core::car::ControlArgs),
    #[cfg(feature = "train")]
    /// Reports: `llpm report DIR` aggregates the runs under DIR (tables, Fig. 1(b), 2, 3
    /// into DIR/report); `car-paths` (the paper's hardware figure: policies driven along the
    /// target paths by the car runtime, and a table per method).
    Report(report::ReportArgs),
    #[cfg(feature = "train")]
    /// Simulator tools: `replay` an action CSV, `bench` the step rate.
    Sim(sim::SimArgs),
    #[cfg(feature = "train")]
    /// Benchmarks: `ppo` (PPO updates), `scale` (training vs actor processes), `transport`
    /// (rollout latency and throughput over iceoryx2 and Zenoh against memcpy).
    Bench(bench::BenchArgs),
}

/// `llpm keygen KEY [--force]`.
#[derive(Debug, clap::Args)]
pub struct KeygenArgs {
    /// Where to write the secret key; the public key goes to KEY.pub.
    pub key: std::path::PathBuf,
    /// Replace an existing key (every actor and car that trusts the old one must be told the
    /// new one).
    #[arg(long)]
    pub force: bool,
}

/// Runs one subcommand.
pub fn run(command: Command) -> Result<()> {
    match command {
        #[cfg(feature = "train")]
        Command::Expert(args) => println!("{}", llpm_core::expert::run(&args)?),
        #[cfg(feature = "train")]
        Command::Eval(args) => {
            let report = llpm_core::eval::run(&args)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.table());
            }
        }
        #[cfg(feature = "train")]
        Command::Fit(args) => println!("{}", llpm_core::fit::run(&args)?),
        #[cfg(feature = "train")]
        Command::Certify(args) => println!("{}", llpm_experiment::certify::run(&args)?),
        #[cfg(feature = "train")]
        Command::Train(args) => train::run(args)?,
        #[cfg(feature = "train")]
        Command::Experiment(args) => experiment::run(args)?,
        #[cfg(feature = "train")]
        Command::Actor(args) => actor::run(args)?,
        Command::Router(args) => llpm_core::runtime::router::run(args)?,
        Command::Keygen(args) => {
            let public = llpm_core::runtime::keys::write_new_key_pair(&args.key, args.force)?;
            println!(
                "wrote the secret key {} (mode 600) and the public key {}\npublic key: {public}\nlearner: [transport] signing_key = {:?}\nactors:  llpm actor ... --trust-key {}",
                args.key.display(),
                llpm_core::runtime::keys::public_key_path(&args.key).display(),
                args.key.display(),
                llpm_core::runtime::keys::public_key_path(&args.key).display(),
            );
        }
        Command::Certs(args) => certs::run(args)?,
        Command::Car(args) => {
            let summary = llpm_core::car::run_car(&args)?;
            println!("{}", serde_json::to_string_pretty(&summary)?);
        }
        Command::Push(args) => {
            let ack = llpm_core::car::run_push(&args)?;
            println!("{ack}");
        }
        Command::CarControl(args) => {
            let answer = llpm_core::car::run_control(&args)?;
            println!("{answer}");
        }
        #[cfg(feature = "train")]
        Command::Report(args) => report::run(args)?,
        #[cfg(feature = "train")]
        Command::Sim(args) => sim::run(args)?,
        #[cfg(feature = "train")]
        Command::Bench(args) => bench::run(args)?,
    }
    Ok(())
}
