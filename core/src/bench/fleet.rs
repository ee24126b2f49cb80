//! `llpm bench fleet`: a fleet without the machines. For each fleet size N it starts a Zenoh
//! router, a learner (`llpm train`, one local actor, connected to the router) and N − 1 remote
//! `llpm actor` processes, every env step waiting `--step-wall-ms` without the CPU (a slow
//! simulator or a real-time robot), so that collection is bound by waiting as on N machines,
//! not by this machine's cores. It prints env steps per second of the training loop, the share of
//! the collected batches trained on, the rollouts the learner ingested per second and its CPU
//! while waiting, for `take = "fixed"` (one batch an iteration) and `"all"`.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use anyhow::{bail, ensure, Context, Result};
use clap::Args;

/// Measure training throughput against the size of a fleet of actor processes.
#[derive(Debug, Args)]
pub struct FleetBenchArgs {
    /// Fleet sizes: actor processes, the learner's own included (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8,16")]
    actors: Vec<usize>,
    /// Env to train.
    #[arg(long, default_value = "car")]
    env: String,
    /// Wall milliseconds each vectorised env step waits without the CPU.
    #[arg(long, default_value_t = 1.0)]
    step_wall_ms: f64,
    /// PPO iterations per run.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// `[actors] take` schemes to compare (comma-separated: fixed, all).
    #[arg(long, value_delimiter = ',', default_value = "fixed,all")]
    take: Vec<String>,
    /// `[actors] max_lag` values to compare (comma-separated); each scheme runs with each.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    max_lag: Vec<u64>,
    /// Skip the weights fan-out measurement.
    #[arg(long)]
    no_fanout: bool,
    /// First port of the routers (one per run, counting up).
    #[arg(long, default_value_t = 17600)]
    port: u16,
    /// Override a config key of every run; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// Kills its processes when dropped (a failed run leaves nothing behind).
struct Fleet(Vec<Child>);

impl Drop for Fleet {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Runs `llpm bench fleet`.
///
/// # Errors
/// A process that cannot start, a learner that fails or prints no run key in time.
pub fn run(args: FleetBenchArgs) -> Result<()> {
    ensure!(args.iterations > 0, "--iterations must be at least 1");
    ensure!(
        args.actors.iter().all(|&n| (1..=256).contains(&n)),
        "--actors sizes must be 1 to 256"
    );
    for take in &args.take {
        ensure!(
            take == "fixed" || take == "all",
            "--take {take:?}: expected fixed or all"
        );
    }
    let exe = std::env::current_exe().context("finding the llpm executable")?;
    let dir = tempfile::tempdir().context("creating a temporary directory")?;
    ensure!(
        !args.max_lag.is_empty(),
        "--max-lag needs at least one value"
    );
    println!(
        "fleet bench: {} on {} cores, {} ms per env step waited, {} iterations of 1 batch (take = fixed) or of every batch (take = all)",
        args.env,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        args.step_wall_ms,
        args.iterations,
    );
    println!(
        "{:>6} {:>6} {:>4} {:>13} {:>8} {:>9} {:>7} {:>12} {:>13}",
        "actors", "take", "lag", "env steps/s", "vs 1", "used", "stale", "batches/s", "learner CPU"
    );
    let mut port = args.port;
    let mut last_run = None;
    for take in &args.take {
        for &lag in &args.max_lag {
            let mut base = None;
            for &n in &args.actors {
                let run_dir = dir.path().join(format!("{take}-{lag}-{n}"));
                let figures = one_run(&exe, &args, take, lag, n, port, &run_dir)?;
                port = port.wrapping_add(1);
                let rate = figures.env_steps / figures.seconds;
                let base_rate = *base.get_or_insert(rate);
                println!(
                    "{:>6} {:>6} {:>4} {:>13.0} {:>7.2}× {:>8.1}% {:>7} {:>12.1} {:>12.1}%",
                    n,
                    take,
                    lag,
                    rate,
                    rate / base_rate,
                    100.0 * figures.used,
                    figures.stale,
                    figures.accepted / figures.seconds,
                    100.0 * figures.wait_cpu
                );
                last_run = Some(run_dir);
            }
        }
    }
    if let (false, Some(run_dir)) = (args.no_fanout, last_run) {
        let bytes = weights_bytes(&args, &run_dir)?;
        println!(
            "weights fan-out through an llpm router, a message of {bytes} bytes (the run's policy, reward model and config) to N subscriber sessions:"
        );
        println!("{:>6} {:>10} {:>10}", "N", "p50 ms", "max ms");
        for &n in &args.actors {
            let f = super::fanout::measure(&exe, port, n, bytes)?;
            port = port.wrapping_add(1);
            println!("{:>6} {:>10.2} {:>10.2}", n, 1e3 * f.p50_s, 1e3 * f.max_s);
        }
    }
    Ok(())
}

/// The length of the weights message of the run in `run_dir`: its header, resolved config,
/// policy and reward model, as the learner publishes them.
fn weights_bytes(args: &FleetBenchArgs, run_dir: &Path) -> Result<usize> {
    let config = crate::config::load_run_config(Some(&args.env), None, &args.sets)?;
    let (policy, _) = llpm_nn::Policy::load(run_dir.join("policy.safetensors"))
        .context("reading the run's policy")?;
    let proxy = run_dir.join("proxy.safetensors");
    let reward = if proxy.exists() {
        let file = llpm_nn::TensorFile::open(&proxy).context("reading the run's proxy")?;
        llpm_proxy::RewardModel::read_from(&file).context("reading the run's reward model")?
    } else {
        llpm_proxy::RewardModel::Task
    };
    let parts = llpm_learner::intake::WeightsParts::new(
        crate::runtime::actor_config_toml(&config)?,
        &policy,
        &reward,
    )?;
    Ok(llpm_transport::weights::WEIGHTS_HEADER_BYTES
        + parts.slices().iter().map(|s| s.len()).sum::<usize>())
}

/// What one run measured.
struct Figures {
    env_steps: f64,
    seconds: f64,
    used: f64,
    stale: u64,
    accepted: f64,
    wait_cpu: f64,
}

fn one_run(
    exe: &Path,
    args: &FleetBenchArgs,
    take: &str,
    max_lag: u64,
    n: usize,
    port: u16,
    run_dir: &Path,
) -> Result<Figures> {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut fleet = Fleet(Vec::new());
    let quiet = |c: &mut Command| {
        c.stdin(Stdio::null()).stdout(Stdio::null());
    };
    let mut router = Command::new(exe);
    router.args(["router", "--listen", &endpoint]);
    quiet(&mut router);
    router.stderr(Stdio::null());
    fleet.0.push(router.spawn().context("starting the router")?);

    let probe = crate::config::load_run_config(Some(&args.env), None, &args.sets)?;
    let per_batch = probe.actors.envs_per_actor * probe.actors.steps_per_env;
    let mut learner = Command::new(exe);
    learner.args(["train", "--env", &args.env, "--run-dir"]);
    learner.arg(run_dir);
    let steps = (args.iterations * per_batch).to_string();
    learner.args(["--steps", &steps]);
    let sets = [
        "actors.actors=1".to_owned(),
        "actors.local=1".to_owned(),
        format!("actors.take=\"{take}\""),
        format!("actors.max_lag={max_lag}"),
        format!("env.step_wall_s={}", args.step_wall_ms / 1000.0),
        format!("transport.zenoh.connect=[\"{endpoint}\"]"),
        "transport.zenoh.mode=\"client\"".to_owned(),
        "train.eval_episodes=1".to_owned(),
    ];
    for set in sets.iter().chain(&args.sets) {
        learner.args(["--set", set]);
    }
    quiet(&mut learner);
    learner.stderr(Stdio::piped());
    let mut child = learner.spawn().context("starting the learner")?;
    let stderr = child.stderr.take().context("the learner's stderr")?;
    fleet.0.push(child);
    // The run key is in the learner's log; the rest of the log is kept for an error.
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut log = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(at) = line.find("(run ") {
                let key = line.get(at + 5..at + 21).unwrap_or("").to_owned();
                let _ = tx.send(key);
            }
            log.push_str(&line);
            log.push('\n');
        }
        log
    });
    let key = match rx.recv_timeout(Duration::from_secs(120)) {
        Ok(key) => key,
        Err(_) => {
            drop(fleet);
            bail!(
                "the learner printed no run key:\n{}",
                reader.join().unwrap_or_default()
            );
        }
    };
    let trust = run_dir.join("weights.pub");
    for id in 1..n {
        let mut actor = Command::new(exe);
        actor.args([
            "actor",
            "--run",
            &key,
            "--zenoh",
            &endpoint,
            "--zenoh-client",
        ]);
        actor.args([
            "--id",
            &(100 + id).to_string(),
            "--wait-s",
            "10",
            "--trust-key",
        ]);
        actor
            .arg(&trust)
            .arg("--log-dir")
            .arg(run_dir.join("remote"));
        quiet(&mut actor);
        actor.stderr(Stdio::null());
        fleet
            .0
            .push(actor.spawn().context("starting a remote actor")?);
    }
    let status = fleet.0[1].wait().context("waiting for the learner")?;
    let log = reader.join().unwrap_or_default();
    if !status.success() {
        bail!("the learner of {n} actors ({take}) failed:\n{log}");
    }
    drop(fleet);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("summary.json")).context("reading summary.json")?,
    )?;
    let t = &summary["transport"];
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let (received, lost, accepted) = (num(&t["received"]), num(&t["lost"]), num(&t["accepted"]));
    Ok(Figures {
        env_steps: num(&summary["env_steps"]),
        seconds: num(&summary["train_seconds"]),
        used: accepted / (received + lost),
        stale: t["stale"].as_u64().unwrap_or(0),
        accepted,
        wait_cpu: num(&t["wait_cpu_s"]) / num(&t["wait_s"]).max(1e-9),
    })
}
