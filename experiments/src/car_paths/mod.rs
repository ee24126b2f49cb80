//! `llpm report car-paths`: the paper's hardware figure (Fig. 4) and its table, in simulation.
//! Each policy drives each target path from rest in the car runtime (`llpm car`, the `sim`
//! backend with the hardware parameters and a sim-to-real gap: sensor noise, actuation delay,
//! actuator biases); the car logs are then read back to draw the driven paths against the
//! targets and to tabulate per method the time to the end (and over the expert's), mean `|d_e|`
//! per metre driven, mean `|θ_e|`, throttle sign changes per second and the shares of periods
//! with a command at its limit ([`DrivingQuality`]). Car logs driven elsewhere (the real car)
//! join with `--log`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use llpm_deploy::read_log::read_car_log;
use llpm_deploy::store::PolicyStore;
use llpm_deploy::{encode_policy_update, CarDescriptor, VehicleParams};
use llpm_nn::TensorFile;
use llpm_sim::car::CarParams;
use llpm_sim::derive_seed;
use llpm_transport::signing::WeightsSigner;
use serde::Serialize;

use crate::report::{car_paths, PathPanel};

mod drive;
mod table;

use drive::{check_trained_for, drive_of, env_of, expert_time_to_end, split_pair, target_points};
use llpm_core::car::{run_car, CarArgs};
use llpm_core::certs::TlsArgs;
use llpm_core::files::write_atomic;
pub use table::markdown_table;
use table::{path_title, table_of};

/// The car id the report's drives use.
const CAR_ID: u32 = 1;
/// The RNG stream of the drives' sensor noise.
const DRIVE_STREAM: u64 = 0x6361_7270;
/// Every drive starts from rest, as a car on the floor does (`--set` may override it).
pub const FROM_REST: &str = "env.car.start_speed_mps=0";
/// The sim-to-real gap every drive has unless `--no-gap`: `--set` overrides, applied first.
pub const GAP: [&str; 4] = [
    "env.car.delay_s=0.1",
    "env.car.accel_bias_mps2=0.02",
    "env.car.steer_bias_rad=0.02",
    "car.sim.pose_noise_std=[0.005, 0.005, 0.01, 0.01]",
];

/// `llpm report car-paths`: drive policies along the target paths and draw Fig. 4.
#[derive(Debug, Args)]
pub struct CarPathsArgs {
    /// A policy to drive, as METHOD=FILE (e.g. llpm=runs/car-hardware-llpm-seed100/policy.safetensors);
    /// repeatable, several files per method allowed. Methods are drawn in the order given.
    #[arg(long = "policy", value_name = "METHOD=FILE")]
    pub policies: Vec<String>,
    /// A car log driven elsewhere (e.g. on the real car), as METHOD:PATH=FILE.mcap with PATH
    /// one of --paths (e.g. llpm:path-i=car-logs/car-3.mcap); repeatable.
    #[arg(long = "log", value_name = "METHOD:PATH=FILE")]
    pub logs: Vec<String>,
    /// The car config: `[env]` (hardware parameters) and `[car]`.
    #[arg(long, value_name = "FILE", default_value = "configs/car-hardware.toml")]
    pub config: PathBuf,
    /// The target paths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "path-i,path-ii")]
    pub paths: Vec<String>,
    /// Drives of each policy on each path, each with its own sensor noise.
    #[arg(long, default_value_t = 3)]
    pub drives: usize,
    /// Seed of the drives' sensor noise.
    #[arg(long, default_value_t = 100)]
    pub seed: u64,
    /// Wall-clock control period of the simulated drives, seconds (each period is one Δt of
    /// the car model, so a short one only runs faster than real time).
    #[arg(long, value_name = "S", default_value_t = 0.002)]
    pub period: f64,
    /// Control periods after which a drive that has not reached the end is ended.
    #[arg(long, value_name = "N", default_value_t = 400)]
    pub max_periods: u64,
    /// Drive without the sim-to-real gap (no delay, bias or sensor noise).
    #[arg(long)]
    pub no_gap: bool,
    /// Override a key of the car config for every drive; repeatable, after the gap.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Output directory: car_paths.png, car_paths.md, car_paths.json, drives/*/car-1.mcap.
    #[arg(long, value_name = "DIR", default_value = "car-paths")]
    pub out: PathBuf,
}

/// One drive, as read from its log.
#[derive(Debug, Clone, Serialize)]
pub struct Drive {
    /// The method.
    pub method: String,
    /// The policy file, or the log's for `--log`.
    pub source: String,
    /// The target path.
    pub path: String,
    /// The car log.
    pub log: PathBuf,
    /// Whether the car reached the end of the path.
    pub reached_end: bool,
    /// Seconds of car time from the first driven period to the end (`None` if not reached).
    pub time_to_end_s: Option<f64>,
    /// `time_to_end_s` over the expert's on the same path and starts (`None` if not reached).
    pub time_to_end_ratio: Option<f64>,
    /// Mean `|d_e|` (m) per metre driven over the periods a policy drove
    /// ([`DrivingFigures`]).
    pub mean_abs_lateral_m: f64,
    /// Mean `|θ_e|` (rad) over the same periods.
    pub mean_abs_heading_rad: f64,
    /// Throttle sign changes per second of those periods (`None` for a log without commands).
    pub throttle_sign_changes_per_s: Option<f64>,
    /// Share of those periods with the acceleration command at its limit.
    pub accel_at_limit: Option<f64>,
    /// Share of those periods with the steering command at its limit.
    pub steer_at_limit: Option<f64>,
    /// Periods a policy drove.
    pub periods_driven: usize,
    /// Why the car stopped, other than at the end of the path (e.g. `lateral_bound`).
    pub stops: Vec<String>,
    #[serde(skip)]
    trace: Vec<[f64; 2]>,
}

/// One line of the table: a method on a path.
#[derive(Debug, Clone, Serialize)]
pub struct TableRow {
    /// The method.
    pub method: String,
    /// The target path.
    pub path: String,
    /// Drives.
    pub drives: usize,
    /// Drives that reached the end.
    pub reached_end: usize,
    /// Mean over drives of the mean `|d_e|` per metre driven (m).
    pub mean_abs_lateral_m: f64,
    /// Mean over drives of the mean `|θ_e|` (rad).
    pub mean_abs_heading_rad: f64,
    /// Mean time to the end (s) over the drives that reached it.
    pub time_to_end_s: Option<f64>,
    /// `time_to_end_s` over the expert's mean on the same path and starts.
    pub time_to_end_ratio: Option<f64>,
    /// Mean over drives of the throttle sign changes per second (drives with commands).
    pub throttle_sign_changes_per_s: Option<f64>,
    /// Mean over drives of the share of periods with the acceleration at its limit.
    pub accel_at_limit: Option<f64>,
    /// Mean over drives of the share of periods with the steering at its limit.
    pub steer_at_limit: Option<f64>,
}

/// What `car_paths.json` holds.
#[derive(Debug, Serialize)]
pub struct CarPathsReport {
    /// The car config.
    pub config: PathBuf,
    /// The gap the drives had (`--set`s applied before the user's).
    pub gap: Vec<String>,
    /// The user's `--set`s.
    pub sets: Vec<String>,
    /// The noise seed.
    pub seed: u64,
    /// The expert's mean time to the end of each path (s), from the drives' starts on the
    /// simulated car with the drives' `[env]` (the reference of `time_to_end_ratio`).
    pub expert_time_to_end_s: Vec<(String, Option<f64>)>,
    /// The table.
    pub table: Vec<TableRow>,
    /// Every drive.
    pub drives: Vec<Drive>,
    /// The figure.
    pub figure: PathBuf,
}

/// Runs the report.
///
/// # Errors
/// A bad `--policy`/`--log`, a policy the car refuses (trained for other vehicle parameters),
/// a drive or log that fails, or output that cannot be written.
pub fn run(args: &CarPathsArgs) -> Result<CarPathsReport> {
    ensure!(
        !args.policies.is_empty() || !args.logs.is_empty(),
        "nothing to draw: give --policy METHOD=FILE (or --log METHOD:PATH=FILE)"
    );
    ensure!(args.drives >= 1, "--drives must be at least 1");
    ensure!(!args.paths.is_empty(), "--paths is empty");
    let policies = args
        .policies
        .iter()
        .map(|p| split_pair(p, "--policy", "METHOD=FILE"))
        .collect::<Result<Vec<_>>>()?;
    let mut methods: Vec<String> = Vec::new();
    for (method, _) in &policies {
        if !methods.contains(method) {
            methods.push(method.clone());
        }
    }
    let gap: Vec<String> = if args.no_gap {
        Vec::new()
    } else {
        GAP.iter().map(|s| s.to_string()).collect()
    };
    let drive_seed = |d: usize| derive_seed(args.seed, DRIVE_STREAM, d as u64) >> 1;
    let mut references: Vec<(String, Option<f64>)> = Vec::new();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let signer = WeightsSigner::generate().context("making the report's signing key")?;
    let mut drives = Vec::new();
    let mut targets = Vec::new();
    for path in &args.paths {
        let mut sets = vec![FROM_REST.to_string()];
        sets.extend(gap.iter().cloned());
        sets.push(format!("env.car.path={path:?}"));
        sets.extend(args.sets.iter().cloned());
        let env = env_of(&args.config, &sets)
            .with_context(|| format!("the car config for target path {path}"))?;
        targets.push(target_points(&env)?);
        let reference = expert_time_to_end(&env.car, (0..args.drives).map(drive_seed))?;
        references.push((path.clone(), reference));
        let params = VehicleParams::of(&CarParams::from_config(&env.car));
        for (k, (method, file)) in policies.iter().enumerate() {
            let bytes =
                std::fs::read(file).with_context(|| format!("reading the policy {file}"))?;
            check_trained_for(&TensorFile::from_bytes(&bytes, file)?, file, &params)?;
            let descriptor = CarDescriptor::new(params, file.clone());
            let message = encode_policy_update(&signer, CAR_ID, 1, None, &descriptor, &bytes);
            for d in 0..args.drives {
                let label = format!("{method}-{k}-{path}-{d}");
                let dir = args.out.join("drives").join(&label);
                if dir.exists() {
                    std::fs::remove_dir_all(&dir)
                        .with_context(|| format!("clearing {}", dir.display()))?;
                }
                PolicyStore::open(&dir.join("state"))?.save(&message)?;
                // TOML integers are i64: the seed keeps 63 bits.
                let seed = drive_seed(d);
                let mut drive_sets = sets.clone();
                drive_sets.push(format!("car.sim.seed={seed}"));
                // The deadline is not what is measured here: late cycles only make noise.
                drive_sets.push(format!("car.deadline_s={}", args.period.max(0.05)));
                let summary = run_car(&CarArgs {
                    config: args.config.clone(),
                    sets: drive_sets,
                    car: CAR_ID,
                    backend: Some("sim".into()),
                    period: Some(args.period),
                    trust_keys: vec![signer.public().to_string()],
                    state_dir: Some(dir.join("state")),
                    log_dir: Some(dir.clone()),
                    listen: Vec::new(),
                    connect: Vec::new(),
                    tls: TlsArgs::default(),
                    max_cycles: Some(args.max_periods),
                    exit_at_end: true,
                    summary: None,
                    foxglove: None,
                })
                .with_context(|| format!("driving {file} along {path}"))?;
                if summary.policy_version.is_none() {
                    bail!(
                        "the car refused {file} for target path {path} (was it trained for other vehicle parameters than {}?)",
                        args.config.display()
                    );
                }
                let log = read_car_log(&dir.join(format!("car-{CAR_ID}.mcap")))?;
                drives.push(drive_of(method, file, path, &log, &env.car, reference));
            }
        }
    }
    for entry in &args.logs {
        let (label, file) = split_pair(entry, "--log", "METHOD:PATH=FILE")?;
        let Some((method, path)) = label.split_once(':') else {
            bail!("--log {entry:?}: expected METHOD:PATH=FILE");
        };
        ensure!(
            args.paths.iter().any(|p| p == path),
            "--log {entry:?}: path {path:?} is not one of --paths {:?}",
            args.paths
        );
        let mut sets = vec![format!("env.car.path={path:?}")];
        sets.extend(args.sets.iter().cloned());
        let env = env_of(&args.config, &sets)?;
        let log = read_car_log(Path::new(&file))?;
        if !methods.iter().any(|m| m == method) {
            methods.push(method.to_owned());
        }
        let reference = references.iter().find(|(p, _)| p == path).and_then(|r| r.1);
        drives.push(drive_of(method, &file, path, &log, &env.car, reference));
    }
    let table = table_of(&methods, &args.paths, &drives, &references);
    let panels: Vec<PathPanel> = args
        .paths
        .iter()
        .zip(targets)
        .map(|(path, target)| PathPanel {
            title: format!("target {}", path_title(path)),
            target,
            traces: drives
                .iter()
                .filter(|d| &d.path == path)
                .map(|d| {
                    let color = methods.iter().position(|m| *m == d.method).unwrap_or(0);
                    (d.method.clone(), color, d.trace.clone())
                })
                .collect(),
        })
        .collect();
    let figure = args.out.join("car_paths.png");
    let gap_title = if gap.is_empty() {
        "no sim-to-real gap"
    } else {
        "delay, bias, sensor noise"
    };
    // Said plainly: the policies' drives are simulated (`llpm car`'s sim backend).
    let what = if args.logs.is_empty() {
        "in simulation"
    } else if args.policies.is_empty() {
        "from car logs"
    } else {
        "in simulation and from car logs"
    };
    car_paths(
        &panels,
        &format!("car path tracking {what}, hardware parameters ({gap_title}), from rest"),
        &figure,
    )?;
    let report = CarPathsReport {
        config: args.config.clone(),
        gap,
        sets: args.sets.clone(),
        seed: args.seed,
        expert_time_to_end_s: references,
        table,
        drives,
        figure,
    };
    let json = serde_json::to_string_pretty(&report)?;
    write_atomic(args.out.join("car_paths.json"), |w| {
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })?;
    let markdown = markdown_table(&report.table);
    write_atomic(args.out.join("car_paths.md"), |w| {
        w.write_all(markdown.as_bytes())
    })?;
    Ok(report)
}
