//! `llpm train`: learn a policy from expert observations with one of the methods, end to end.
#![cfg(feature = "train")]

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use llpm_core::config::{load_run_config, method_value_parser, Method};
use llpm_core::train::{checkpoint_path, train, ExpertSource, Start, TrainSummary};

/// Train a policy with PPO on a reward learned from expert state-only observations.
///
/// Without `--expert`, the env's built-in expert first generates the trajectories. The run
/// directory receives config.toml (resolved), expert/observations.npz, proxy.safetensors,
/// metrics.csv, policy.safetensors and summary.json.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Env name; its shipped config (configs/ENV.toml) is the base unless --config is given.
    #[arg(long, value_name = "ENV", required_unless_present_any = ["config", "resume"])]
    pub env: Option<String>,
    /// Reward method.
    #[arg(long, default_value = "llpm", value_parser = method_value_parser())]
    pub method: Method,
    /// Expert observations: a dataset of `llpm expert` (directory, .npz or .csv), or car logs
    /// of `llpm car` (a .mcap file or a directory of them: the drives become trajectories).
    #[arg(long, value_name = "DIR")]
    pub expert: Option<PathBuf>,
    /// Number of expert trajectories to learn from.
    #[arg(long, short = 'k')]
    pub trajectories: Option<usize>,
    /// Env steps to train for.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Run seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Actors: rollout batches per iteration, each from one `llpm actor` process (0: one per
    /// core; `--set actors.processes=false` runs them as threads instead).
    #[arg(long)]
    pub actors: Option<usize>,
    /// Let remote actors join over Zenoh: listen on this endpoint (e.g. tls/0.0.0.0:7447
    /// with `[transport.zenoh] tls`; plain tcp/ only on loopback unless --insecure).
    /// Repeatable; the same as `--set transport.zenoh.listen=[...]`.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Accept plain tcp/ endpoints beyond loopback (unauthenticated, unencrypted: anyone who
    /// reaches them joins the run); the same as `--set transport.insecure=true`.
    #[arg(long)]
    pub insecure: bool,
    /// Continue the run in this directory from its last checkpoint (its config.toml,
    /// expert data and proxy are used; `--set` may still override, e.g. train.total_steps).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["env", "config", "expert", "run_dir"])]
    pub resume: Option<PathBuf>,
    /// Where the run's files go [default: runs/ENV-METHOD-seedS].
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// TOML run config (tables [env] [scores] [train] [proxy] [gaifo] [ppo] [actors]
    /// [transport]).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Push each policy that beats, in an evaluation every `[push] every` iterations, the last
    /// one the car took, to robot car ID (`llpm car --car ID`); the same as `--set push.car=ID`.
    #[arg(long, value_name = "ID")]
    pub push_to: Option<u32>,
    /// Zenoh endpoint of the car to push to (it listens); repeatable, adds to `[push] connect`.
    #[arg(long, value_name = "ENDPOINT", requires = "push_to")]
    pub push_connect: Vec<String>,
    /// Push over mutual TLS with the operator's certificate of `llpm certs DIR`
    /// (DIR/ca.pem, DIR/operator.pem, DIR/operator.key; a car takes policies from no other);
    /// the same as `--set push.tls={...}`.
    #[arg(long, value_name = "DIR", requires = "push_to")]
    pub push_tls_dir: Option<PathBuf>,
    /// The key that signs the pushed policies (the car trusts KEY.pub); the same as
    /// `--set transport.signing_key=KEY`.
    #[arg(long, value_name = "KEY", requires = "push_to")]
    pub push_key: Option<PathBuf>,
    /// Serve the training's log channels live to Foxglove (WebSocket) on PORT (127.0.0.1, this
    /// machine only) or HOST:PORT; at most 8 clients. The same as `--set train.foxglove=...`.
    #[arg(long, value_name = "[HOST:]PORT")]
    pub foxglove: Option<String>,
    /// Override one config key, e.g. `--set ppo.lr=1e-4`; repeatable, applied last.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// The main job, `llpm` without a command: LLPM on car path tracking from 10 built-in expert
/// trajectories, seed 0, into `runs/<UTC time>-car-llpm`.
pub fn run_default() -> Result<()> {
    let stamp = utc_stamp();
    println!(
        "llpm: learning car path tracking from 10 expert trajectories (LLPM proxy + PPO); \
         `llpm --help` lists the commands"
    );
    run(TrainArgs {
        env: Some("car".into()),
        method: Method::Llpm,
        expert: None,
        trajectories: None,
        steps: None,
        seed: None,
        actors: None,
        listen: Vec::new(),
        insecure: false,
        resume: None,
        run_dir: Some(PathBuf::from(format!("runs/{stamp}-car-llpm"))),
        config: None,
        push_to: None,
        push_connect: Vec::new(),
        push_tls_dir: None,
        push_key: None,
        foxglove: None,
        sets: Vec::new(),
    })
}

/// `YYYYMMDD-HHMMSS` of the current UTC time.
fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Runs `llpm train`.
pub fn run(args: TrainArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        let ck = checkpoint_path(dir);
        if !ck.exists() {
            anyhow::bail!("--resume {dir:?}: no checkpoint at {ck:?}");
        }
        let config = dir.join("config.toml");
        let config = llpm_core::config::load(Some(&config), &args.sets)
            .context("reading the run's config")?;
        let summary = train(&config, &Start::Resume, dir)
            .with_context(|| format!("resuming training run {dir:?}"))?;
        return report(&summary, dir);
    }
    let mut sets = vec![format!("train.method={}", args.method.as_str())];
    if let Some(k) = args.trajectories {
        sets.push(format!("train.trajectories={k}"));
    }
    if let Some(n) = args.steps {
        sets.push(format!("train.total_steps={n}"));
    }
    if let Some(s) = args.seed {
        sets.push(format!("seed={s}"));
    }
    if let Some(a) = args.actors {
        sets.push(format!("actors.actors={a}"));
    }
    if !args.listen.is_empty() {
        let quoted: Vec<String> = args.listen.iter().map(|e| format!("{e:?}")).collect();
        sets.push(format!("transport.zenoh.listen=[{}]", quoted.join(",")));
    }
    if args.insecure {
        sets.push("transport.insecure=true".to_owned());
    }
    if let Some(car) = args.push_to {
        sets.push(format!("push.car={car}"));
        if !args.push_connect.is_empty() {
            let quoted: Vec<String> = args.push_connect.iter().map(|e| format!("{e:?}")).collect();
            sets.push(format!("push.connect=[{}]", quoted.join(",")));
        }
        if let Some(dir) = &args.push_tls_dir {
            let tls =
                llpm_core::certs::tls_in_dir(dir, llpm_transport::net::Role::CarOperator(car));
            sets.push(format!(
                "push.tls={{root_ca={:?}, certificate={:?}, key={:?}}}",
                tls.root_ca.display().to_string(),
                tls.certificate.display().to_string(),
                tls.key.display().to_string()
            ));
        }
    }
    if let Some(addr) = &args.foxglove {
        sets.push(format!("train.foxglove={addr:?}"));
    }
    if let Some(key) = &args.push_key {
        sets.push(format!(
            "transport.signing_key={:?}",
            key.display().to_string()
        ));
    }
    sets.extend(args.sets.iter().cloned());
    let config = load_run_config(args.env.as_deref(), args.config.as_deref(), &sets)?;
    let run_dir = args.run_dir.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{}-{}-seed{}",
            config.env.name.as_str(),
            config.train.method.as_str(),
            config.seed
        ))
    });
    let expert = match &args.expert {
        Some(p) => ExpertSource::Path(p.clone()),
        None => ExpertSource::BuiltIn,
    };
    let summary = train(&config, &Start::New(expert), &run_dir)
        .with_context(|| format!("training run {run_dir:?}"))?;
    report(&summary, &run_dir)
}

/// Prints the one-line result of a run.
fn report(summary: &TrainSummary, run_dir: &std::path::Path) -> Result<()> {
    let e = &summary.eval;
    println!(
        "{} {} seed {}: normalized score {:.3} (task return {:.3} ± {:.3}, episode length {:.1}, {} of {} episodes successful) after {} env steps in {:.1} s -> {}",
        summary.env,
        summary.method,
        summary.seed,
        summary.normalized_score,
        e.task_return.mean,
        e.task_return.std,
        e.length.mean,
        e.successes,
        e.episodes,
        summary.env_steps,
        summary.train_seconds,
        run_dir.display()
    );
    let t = &summary.transport;
    if t.received > 0 {
        println!(
            "trained on {:.1}% of the batches the actors collected ({} of {} received, {} stale, {} lost)",
            100.0 * t.used_fraction(),
            t.accepted,
            t.received,
            t.stale,
            t.lost
        );
    }
    if !summary.pushes.is_empty() {
        let taken: Vec<String> = summary
            .pushes
            .iter()
            .filter(|p| p.accepted)
            .map(|p| {
                format!(
                    "iteration {} (score {:.3})",
                    p.iteration, p.normalized_score
                )
            })
            .collect();
        println!(
            "pushed {} policies to the car, which took {}: {}",
            summary.pushes.len(),
            taken.len(),
            taken.join(", ")
        );
    }
    Ok(())
}
