//! [`CarRuntime`]: the control loop. Each sensor reading that passes the reading gate starts a
//! cycle: features against the target path ([`PathTracker`], as the simulator computes them),
//! the policy's mean action, the watchdog, the command, telemetry and the log. Policy updates
//! are verified on their own thread and swapped in at the start of a cycle. Every way out of
//! the loop — the end, an error, a panic unwinding, a drop — sends STOP to the vehicle.
//!
//! The stages, a file each: `setup.rs` (the session's subscriptions, the log, the stored
//! policy and the car's state, the verifier), `run.rs` (the loop: waits, readings through the
//! gate, the stale-sensor watchdog), `cycle.rs` (one reading → features → action → command →
//! telemetry and log), `swap.rs` (verified policies in at the cycle boundary, rejections out),
//! `stops.rs` (the operator's signed controls, the stop causes and the stop command),
//! `report.rs` (status messages and log lines, rate-limited for rejected input) and
//! `finish.rs` (the vehicle left braking, the summary; the drop guard).

use std::sync::{Arc, Mutex};

use llpm_nn::{Policy, PolicyScratch};
use llpm_sim::car::{CarParams, PathTracker};
use llpm_transport::net::Subscription;

use crate::log::CarLog;
use crate::outbox::{Outbox, OutboxSender};
use crate::rate::RateLimit;
use crate::reading_gate::ReadingGate;
use crate::safety::Safety;
use crate::store::CarState;
use crate::vehicle::{Vehicle, Waker};
use crate::verifier::Mailbox;

mod cycle;
mod finish;
mod report;
mod run;
mod setup;
mod stops;
mod swap;

pub use crate::summary::CarSummary;
pub use setup::CarSetup;

/// Rate limits of the car's reports of rejected input, one per kind.
#[derive(Debug, Default)]
struct Limits {
    controls: RateLimit,
    policies: RateLimit,
    readings: RateLimit,
    faults: RateLimit,
}

/// The car runtime: one per car.
pub struct CarRuntime {
    setup: CarSetup,
    params: CarParams,
    tracker: PathTracker,
    vehicle: Box<dyn Vehicle>,
    waker: Arc<Waker>,
    mailbox: Arc<Mailbox>,
    outbox: Outbox,
    out: OutboxSender,
    state: Arc<Mutex<CarState>>,
    _subscriptions: Vec<Subscription>,
    verifier: Option<std::thread::JoinHandle<()>>,
    log: Option<CarLog>,
    safety: Safety,
    gate: ReadingGate,
    limits: Limits,
    policy: Option<(Policy, PolicyScratch, u64)>,
    cycle: u64,
    command_seq: u64,
    last_sensor_seq: u64,
    last_lateral: f64,
    /// The last command could not be sent.
    link_down: bool,
    /// The STOP of the end was sent: the drop guard has nothing left to do.
    finished: bool,
    latencies: Vec<f64>,
    summary: CarSummary,
    sum_abs: [f64; 2],
    driven: u64,
}
