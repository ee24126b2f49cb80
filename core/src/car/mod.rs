//! The robot car from the command line: `llpm car` runs the car runtime (llpm-deploy) from a
//! car config (`[env]` and `[car]`), `llpm push` signs a policy and sends it to a car, and
//! `llpm car-control` sends an e-stop or a resume.

mod operator;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;
use llpm_deploy::store::PolicyStore;
use llpm_deploy::vehicle::{Ros2Vehicle, SimVehicle, Vehicle, Waker, ZenohVehicle};
use llpm_deploy::{
    Backend, CarRuntime, CarRuntimeConfig, CarSetup, CarSummary, PolicyCheck, VehicleParams,
};
use llpm_sim::car::CarParams;
use llpm_sim::{EnvConfig, EnvName};
use llpm_transport::net::{NetSession, Role};
use llpm_transport::signing::Trust;
use serde::Deserialize;

pub use operator::{run_control, run_push, unix_ms, ControlArgs, Operator, PolicyUpdate, PushArgs};

use crate::certs::TlsArgs;
use crate::live_view::start_live_view;
use crate::runtime::keys::parse_trust_key;

/// The key chunk of every car's keys: `llpm/car/...`.
const CAR_RUN: &str = "car";

/// `llpm car`: drive a car with the policy it holds and take signed updates.
#[derive(Debug, Args)]
pub struct CarArgs {
    /// Car config: `[env]` (the car and its target path) and `[car]` (the runtime), e.g.
    /// configs/car-hardware.toml.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Override one config key, e.g. `--set car.sim.seed=3`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// The car's id: its keys are llpm/car/ID/...
    #[arg(long, value_name = "ID")]
    pub car: u32,
    /// Vehicle backend: `sim`, `zenoh` (llpm's records, e.g. tools/car_bridge.py) or `ros2`
    /// (a ROS 2 robot on rmw_zenoh, `[car.ros2]`) (default: `[car] backend`).
    #[arg(long, value_name = "NAME")]
    pub backend: Option<String>,
    /// Wall-clock control period in seconds (default: `[car] period_s`, else the env's Δt).
    #[arg(long, value_name = "S")]
    pub period: Option<f64>,
    /// Trust policies signed by this key (64 hex digits or a KEY.pub file); repeatable, adds to
    /// `[car] trust_keys`. A car trusts nobody without one.
    #[arg(long = "trust-key", value_name = "KEY")]
    pub trust_keys: Vec<String>,
    /// The car's state directory: its accepted policy and its history of policy versions and
    /// control counters (default: `[car] state_dir`; one of the two is required).
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    /// Where the MCAP log goes (default: `[car] log_dir`).
    #[arg(long, value_name = "DIR")]
    pub log_dir: Option<PathBuf>,
    /// Zenoh endpoint to listen on (adds to `[car.zenoh] listen`); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (adds to `[car.zenoh] connect`); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Mutual TLS with DIR/ca.pem and DIR/car-ID.pem, DIR/car-ID.key.
    #[command(flatten)]
    pub tls: TlsArgs,
    /// Exit after this many control cycles.
    #[arg(long, value_name = "N")]
    pub max_cycles: Option<u64>,
    /// Exit once the car reaches the end of its target path.
    #[arg(long)]
    pub exit_at_end: bool,
    /// Also write the end-of-run summary (JSON) to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Serve the log's channels live to Foxglove (WebSocket) on HOST:PORT, e.g.
    /// 127.0.0.1:8765 (default: `[car] foxglove`); port 0 picks a free one.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
}

/// What a car config holds; other tables (e.g. `[scores]`) are ignored.
#[derive(Debug, Deserialize)]
struct CarFile {
    env: EnvConfig,
    #[serde(default)]
    car: CarRuntimeConfig,
}

/// Runs `llpm car` until Ctrl-C (or `--max-cycles`, `--exit-at-end`); returns the summary.
///
/// # Errors
/// For a bad config, no trusted key, a Zenoh session that cannot open, or a vehicle failure.
pub fn run_car(args: &CarArgs) -> Result<CarSummary> {
    let file: CarFile = crate::config::load(Some(&args.config), &args.sets)?;
    let origin = args.config.display();
    if file.env.name != EnvName::Car {
        bail!(
            "{origin}: [env] name = {:?}, expected \"car\"",
            file.env.name.as_str()
        );
    }
    let mut car_cfg = file.car;
    let env = file.env.car;
    env.validate()
        .with_context(|| format!("{origin}: invalid [env.car]"))?;
    let params = CarParams::from_config(&env);
    if let Some(b) = &args.backend {
        car_cfg.backend = match b.as_str() {
            "sim" => Backend::Sim,
            "zenoh" => Backend::Zenoh,
            "ros2" => Backend::Ros2,
            other => bail!("--backend {other:?}: expected `sim`, `zenoh` or `ros2`"),
        };
    }
    let period_s = args.period.or(car_cfg.period_s).unwrap_or(params.dt_s);
    if !(period_s.is_finite() && period_s > 0.0 && period_s <= 60.0) {
        bail!("control period {period_s} s: expected a number in (0, 60]");
    }
    let period = Duration::from_secs_f64(period_s);
    let deadline = match car_cfg.deadline_s {
        Some(d) if d.is_finite() && d > 0.0 => Duration::from_secs_f64(d),
        Some(d) => bail!("{origin}: [car] deadline_s = {d}: expected a time > 0"),
        None => period / 10,
    };
    let max_lateral_m = car_cfg.max_lateral_m.unwrap_or(params.track_half_width_m);
    if !(max_lateral_m.is_finite() && max_lateral_m > 0.0) {
        bail!("{origin}: [car] max_lateral_m = {max_lateral_m}: expected a distance > 0");
    }
    let base = args.config.parent().unwrap_or(Path::new("."));
    let mut keys = Vec::new();
    for key in &car_cfg.trust_keys {
        let resolved = if key.len() == 64 || Path::new(key).is_absolute() {
            key.clone()
        } else {
            base.join(key).to_string_lossy().into_owned()
        };
        keys.push(
            parse_trust_key(&resolved).with_context(|| format!("{origin}: [car] trust_keys"))?,
        );
    }
    for key in &args.trust_keys {
        keys.push(parse_trust_key(key)?);
    }
    if keys.is_empty() {
        bail!(
            "car {}: no trusted key: give --trust-key KEY.pub (or [car] trust_keys); a car drives only policies it can verify",
            args.car
        );
    }
    let state_dir = match (&args.state_dir, &car_cfg.state_dir) {
        (Some(dir), _) => dir.clone(),
        (None, Some(dir)) if dir.is_absolute() => dir.clone(),
        (None, Some(dir)) => base.join(dir),
        (None, None) => bail!(
            "car {}: no state directory: give --state-dir DIR (or [car] state_dir); it keeps the accepted policy and the versions and control counters the car took, so that nothing old is taken again",
            args.car
        ),
    };
    let max_reading_age = match car_cfg.max_reading_age_s {
        Some(s) if s.is_finite() && s > 0.0 => Duration::from_secs_f64(s),
        Some(s) => bail!("{origin}: [car] max_reading_age_s = {s}: expected a time > 0"),
        None => period,
    };
    let log_dir = args.log_dir.clone().unwrap_or(car_cfg.log_dir.clone());
    std::fs::create_dir_all(&log_dir)
        .with_context(|| format!("creating the log directory {}", log_dir.display()))?;
    let log_path =
        llpm_transport::record::fresh_path(&log_dir.join(format!("car-{}.mcap", args.car)));
    let mut zenoh = car_cfg.zenoh.clone();
    zenoh.listen.extend(args.listen.iter().cloned());
    zenoh.connect.extend(args.connect.iter().cloned());
    if let Some(tls) = args.tls.config(Role::Car(args.car)) {
        zenoh.tls = Some(tls);
    }
    zenoh.insecure |= args.tls.insecure;
    // A car takes policies of at most ~16 MiB, and small records otherwise.
    let zenoh = zenoh.with_max_message_bytes(Some(32 << 20));
    let session = NetSession::open(&zenoh, Role::Car(args.car), CAR_RUN)
        .with_context(|| format!("car {}: opening its Zenoh session", args.car))?;
    let waker = Arc::new(Waker::default());
    let vehicle: Box<dyn Vehicle> = match car_cfg.backend {
        Backend::Sim => Box::new(SimVehicle::new(&env, car_cfg.sim.clone(), period)?),
        Backend::Zenoh => Box::new(ZenohVehicle::open(&session, args.car, Arc::clone(&waker))?),
        Backend::Ros2 => Box::new(
            Ros2Vehicle::open(&car_cfg.ros2, &params, period, Arc::clone(&waker))
                .with_context(|| format!("{origin}: the ros2 backend ([car.ros2])"))?,
        ),
    };
    let live = match args.foxglove.as_ref().or(car_cfg.foxglove.as_ref()) {
        Some(addr) => Some(Arc::new(start_live_view(
            addr,
            &format!("llpm car {}", args.car),
        )?)),
        None => None,
    };
    let setup = CarSetup {
        id: args.car,
        car: env,
        period,
        deadline,
        max_reading_age,
        max_lateral_m,
        check: PolicyCheck {
            car_id: args.car,
            trust: Trust::Keys(keys),
            params: VehicleParams::of(&params),
        },
        store: PolicyStore::open(&state_dir)?,
        log_path: log_path.clone(),
        live,
        max_cycles: args.max_cycles,
        exit_at_end: args.exit_at_end,
    };
    tracing::info!("car {}: state directory {}", args.car, state_dir.display());
    tracing::info!(
        "car {}: {:?} backend, period {period_s} s, |d_e| bound {max_lateral_m} m, log {}; keys llpm/car/{}/{{policy,status,telemetry,control{}}}",
        args.car,
        car_cfg.backend,
        log_path.display(),
        args.car,
        if car_cfg.backend == Backend::Zenoh { ",sensors,command" } else { "" },
    );
    let runtime = CarRuntime::new(setup, &session, vehicle, waker)?;
    let interrupt = interrupt_flag()?;
    let summary = runtime.run(interrupt)?;
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary)?;
        llpm_nn::files::write_atomic(path, |w| std::io::Write::write_all(w, json.as_bytes()))?;
    }
    Ok(summary)
}

/// Set by SIGINT / SIGTERM.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// The flag SIGINT and SIGTERM set (the car then stops, finishes its log and exits).
fn interrupt_flag() -> Result<&'static AtomicBool> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        let previous =
            unsafe { libc::signal(signal, on_signal as *const () as libc::sighandler_t) };
        if previous == libc::SIG_ERR {
            bail!("installing the handler of signal {signal}");
        }
    }
    Ok(&INTERRUPTED)
}
