//! The subcommands of `llpm`, a file each: parse, call one library function, print.

mod actor;
mod bench;
mod certs;
mod sim;
mod train;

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
    /// Run an env's built-in expert and write a state-only dataset (NPZ or CSV) and a summary.
    Expert(llpm::expert::ExpertArgs),
    /// Evaluate a policy (random, expert or a trained file): task return and episode length.
    Eval(llpm::eval::EvalArgs),
    /// Fit a proxy model (llpm, llpm-paper, lyap-risk, quadratic) to expert observations.
    Fit(llpm::fit::FitArgs),
    /// Train a policy from expert observations (llpm, gaifo, quadratic, lyap-risk, ...).
    Train(train::TrainArgs),
    /// Join a running training as an actor process (local or remote over Zenoh).
    Actor(actor::ActorArgs),
    /// Run a Zenoh router that learners and remote actors connect to.
    Router(llpm::runtime::router::RouterArgs),
    /// Write a weights-signing key pair: KEY (secret, for `[transport] signing_key`) and
    /// KEY.pub (for `llpm actor --trust-key`).
    Keygen(KeygenArgs),
    /// Write a CA and role certificates for authenticated Zenoh (`[transport.zenoh] tls`).
    Certs(certs::CertsArgs),
    /// Simulator tools: `replay` an action CSV, `bench` the step rate.
    Sim(sim::SimArgs),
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
        Command::Expert(args) => println!("{}", llpm::expert::run(&args)?),
        Command::Eval(args) => {
            let report = llpm::eval::run(&args)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.table());
            }
        }
        Command::Fit(args) => println!("{}", llpm::fit::run(&args)?),
        Command::Train(args) => train::run(args)?,
        Command::Actor(args) => actor::run(args)?,
        Command::Router(args) => llpm::runtime::router::run(args)?,
        Command::Keygen(args) => {
            let public = llpm::runtime::keys::write_new_key_pair(&args.key, args.force)?;
            println!(
                "wrote the secret key {} (mode 600) and the public key {}\npublic key: {public}\nlearner: [transport] signing_key = {:?}\nactors:  llpm actor ... --trust-key {}",
                args.key.display(),
                llpm::runtime::keys::public_key_path(&args.key).display(),
                args.key.display(),
                llpm::runtime::keys::public_key_path(&args.key).display(),
            );
        }
        Command::Certs(args) => certs::run(args)?,
        Command::Sim(args) => sim::run(args)?,
        Command::Bench(args) => bench::run(args)?,
    }
    Ok(())
}
