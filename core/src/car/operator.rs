//! A car's operator: `llpm push` (sign a policy, send it, wait for the car's acknowledgement),
//! `llpm car-control` (e-stop, resume), and the [`Operator`] session that a training's
//! `--push-to` uses too.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use llpm_deploy::{encode_policy_update, CarDescriptor, Control, ControlMsg, VehicleParams};
use llpm_nn::TensorFile;
use llpm_sim::car::CarParams;
use llpm_sim::{EnvConfig, EnvName};
use llpm_transport::net::{NetSession, Role, TlsConfig, ZenohConfig};
use llpm_transport::signing::WeightsSigner;
use serde::Deserialize;

use super::CAR_RUN;
use crate::certs::TlsArgs;
use crate::runtime::keys::read_signing_key;

/// `llpm push`: sign a policy and send it to a car.
#[derive(Debug, Args)]
pub struct PushArgs {
    /// The car's id.
    #[arg(long, value_name = "ID")]
    pub car: u32,
    /// The policy file (policy.safetensors of a car training).
    pub policy: PathBuf,
    /// The signing key (`llpm keygen`): the car must trust its public half.
    #[arg(long, value_name = "KEY")]
    pub key: PathBuf,
    /// The policy's version; the car takes only versions newer than every one it accepted.
    /// Default: the current time in milliseconds since the UNIX epoch.
    #[arg(long, value_name = "N")]
    pub version: Option<u64>,
    /// A rollback: let the car take this older policy in place of version VERSION, the one it
    /// drives now (the car takes each rollback once, and only while VERSION drives).
    #[arg(long, value_name = "VERSION")]
    pub rollback_of: Option<u64>,
    /// The car config the policy was trained for, when the policy file does not say (older
    /// files without `llpm.env_config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Zenoh endpoint of the car to connect to; repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on, for a car that connects here; repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Mutual TLS with DIR/ca.pem and the learner's DIR/learner.pem, DIR/learner.key.
    #[command(flatten)]
    pub tls: TlsArgs,
    /// How long to wait for the car to appear and acknowledge, in seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub timeout: f64,
}

/// Sends the policy and waits for the car's acknowledgement; returns it (JSON).
///
/// # Errors
/// If the policy or key cannot be read, the car does not answer in time, or rejects it.
pub fn run_push(args: &PushArgs) -> Result<serde_json::Value> {
    let signer = read_signing_key(&args.key)?;
    let bytes = std::fs::read(&args.policy)
        .with_context(|| format!("reading the policy {}", args.policy.display()))?;
    let file = TensorFile::from_bytes(&bytes, &args.policy.display().to_string())?;
    llpm_nn::Policy::read_from(&file)?;
    let env = match (file.metadata("llpm.env_config"), &args.config) {
        (_, Some(path)) => {
            let env: EnvFileEnv = crate::config::load(Some(path), &[])?;
            env.env
        }
        (Some(text), None) => serde_json::from_str::<EnvConfig>(text).with_context(|| {
            format!("{}: metadata llpm.env_config is not an env config", args.policy.display())
        })?,
        (None, None) => bail!(
            "{}: the policy does not say which car it was trained for (no llpm.env_config): pass --config FILE",
            args.policy.display()
        ),
    };
    if env.name != EnvName::Car {
        bail!(
            "{}: a policy for {:?}, not for a car",
            args.policy.display(),
            env.name.as_str()
        );
    }
    let params = VehicleParams::of(&CarParams::from_config(&env.car));
    let version = args.version.unwrap_or_else(unix_ms);
    let descriptor = CarDescriptor::new(params, args.policy.display().to_string());
    let operator = Operator::open(
        args.car,
        &args.connect,
        &args.listen,
        args.tls.config(Role::CarOperator(args.car)),
        args.tls.insecure,
    )?;
    let timeout = Duration::from_secs_f64(args.timeout.max(0.1));
    let update = PolicyUpdate {
        version,
        rollback_of: args.rollback_of,
        descriptor: &descriptor,
        policy: &bytes,
    };
    let ack = operator.push(&signer, &update, timeout)?;
    if ack["accepted"] != true {
        bail!(
            "car {} rejected policy version {version}: {}",
            args.car,
            ack["reason"].as_str().unwrap_or("no reason given")
        );
    }
    Ok(ack)
}

/// Milliseconds since the UNIX epoch: the default policy version.
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// One policy for a car, before it is signed.
pub struct PolicyUpdate<'a> {
    /// Its version: the car takes only versions newer than all it accepted, unless a rollback.
    pub version: u64,
    /// A rollback's: the version driving, which it replaces.
    pub rollback_of: Option<u64>,
    /// The car it was trained for.
    pub descriptor: &'a CarDescriptor,
    /// The policy file (safetensors bytes).
    pub policy: &'a [u8],
}

#[derive(Debug, Deserialize)]
struct EnvFileEnv {
    env: EnvConfig,
}

/// `llpm car-control`: send a signed `estop` or `resume` to a car.
#[derive(Debug, Args)]
pub struct ControlArgs {
    /// The car's id.
    #[arg(long, value_name = "ID")]
    pub car: u32,
    /// `estop` or `resume`.
    pub word: String,
    /// The operator's signing key (`llpm keygen`): the car trusts its public half, as for
    /// policies. The word carries a counter (µs since the UNIX epoch) that the car takes only
    /// once.
    #[arg(long, value_name = "KEY")]
    pub key: PathBuf,
    /// Zenoh endpoint of the car; repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Mutual TLS with DIR/ca.pem and DIR/learner.pem, DIR/learner.key.
    #[command(flatten)]
    pub tls: TlsArgs,
    /// How long to wait for the car's answer, in seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub timeout: f64,
}

/// Signs the word, sends it and returns the car's answer (its `control` status: `accepted`,
/// and for a refused resume the `reason`).
///
/// # Errors
/// For another word, a key that cannot be read, or if the car does not answer in time.
pub fn run_control(args: &ControlArgs) -> Result<serde_json::Value> {
    let word = Control::parse(args.word.as_bytes())?;
    let signer = read_signing_key(&args.key)?;
    let operator = Operator::open(
        args.car,
        &args.connect,
        &[],
        args.tls.config(Role::CarOperator(args.car)),
        args.tls.insecure,
    )?;
    let answer = operator.control(
        &signer,
        word,
        Duration::from_secs_f64(args.timeout.max(0.1)),
    )?;
    if answer["accepted"] != true {
        bail!(
            "car {} refused the {}: {}",
            args.car,
            word.as_str(),
            answer["reason"].as_str().unwrap_or("no reason given")
        );
    }
    Ok(answer)
}

/// Microseconds since the UNIX epoch: a control word's counter.
fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// A session of a car's operator (`llpm push`, `car-control`, a training's `--push-to`): puts
/// on one of the car's keys and reads its status.
pub struct Operator {
    session: NetSession,
    statuses: std::sync::mpsc::Receiver<serde_json::Value>,
    _sub: llpm_transport::net::Subscription,
    car: u32,
}

impl Operator {
    /// Opens the session to car `car` (mutual TLS with `tls`; `insecure` accepts plain tcp/
    /// beyond loopback).
    ///
    /// # Errors
    /// If the Zenoh session cannot open or subscribe.
    pub fn open(
        car: u32,
        connect: &[String],
        listen: &[String],
        tls: Option<TlsConfig>,
        insecure: bool,
    ) -> Result<Self> {
        let config = ZenohConfig {
            connect: connect.to_vec(),
            listen: listen.to_vec(),
            tls,
            insecure,
            ..ZenohConfig::default()
        };
        let session = NetSession::open(&config, Role::CarOperator(car), CAR_RUN)
            .with_context(|| format!("opening a Zenoh session to car {car}"))?;
        let (tx, statuses) = std::sync::mpsc::channel();
        let sub = session.subscribe_to(&format!("{car}/status"), move |payload| {
            if payload.len() <= 64 * 1024 {
                if let Ok(value) = serde_json::from_slice(&payload.to_vec()) {
                    let _ = tx.send(value);
                }
            }
        })?;
        Ok(Self {
            session,
            statuses,
            _sub: sub,
            car,
        })
    }

    /// Signs `update`, sends it and returns the car's acknowledgement of that version
    /// (`accepted` true or false, with the reason).
    ///
    /// # Errors
    /// If the car does not appear or answer within `timeout`.
    pub fn push(
        &self,
        signer: &WeightsSigner,
        update: &PolicyUpdate<'_>,
        timeout: Duration,
    ) -> Result<serde_json::Value> {
        let message = encode_policy_update(
            signer,
            self.car,
            update.version,
            update.rollback_of,
            update.descriptor,
            update.policy,
        );
        let version = update.version;
        self.send_and_wait(
            &format!("{}/policy", self.car),
            &message,
            timeout,
            |event| event["event"] == "policy" && event["version"] == version,
        )
    }

    /// Signs `word` with a fresh counter, sends it and returns the car's answer to it.
    ///
    /// # Errors
    /// If the car does not appear or answer within `timeout`.
    pub fn control(
        &self,
        signer: &WeightsSigner,
        word: Control,
        timeout: Duration,
    ) -> Result<serde_json::Value> {
        let counter = unix_us();
        let msg = ControlMsg {
            car: self.car,
            word,
            counter,
        };
        self.send_and_wait(
            &format!("{}/control", self.car),
            &msg.sign(signer),
            timeout,
            |event| event["event"] == "control" && event["counter"] == counter,
        )
    }

    /// Waits for the car's subscriber, puts `message` on `rest`, and returns the first status
    /// that `matches`.
    fn send_and_wait(
        &self,
        rest: &str,
        message: &[u8],
        timeout: Duration,
        matches: impl Fn(&serde_json::Value) -> bool,
    ) -> Result<serde_json::Value> {
        let deadline = Instant::now() + timeout;
        let publisher = self.session.publisher(rest)?;
        if !publisher.wait_for_subscribers(timeout) {
            bail!(
                "car {} did not appear on {} within {timeout:?} (is `llpm car --car {}` running and reachable?)",
                self.car,
                publisher.key(),
                self.car
            );
        }
        publisher.put(message)?;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.statuses.recv_timeout(left) {
                Ok(event) if matches(&event) => return Ok(event),
                Ok(_) => continue,
                Err(_) => bail!(
                    "car {} did not answer on llpm/car/{}/status within {timeout:?}",
                    self.car,
                    self.car
                ),
            }
        }
    }
}
