//! [`CarRuntime`]: the control loop. Each sensor reading starts a cycle: features against the
//! target path ([`PathTracker`], as the simulator computes them), the policy's mean action,
//! the watchdog, the command, telemetry and the log. Policy updates are verified on their own
//! thread and swapped in at the start of a cycle.
//!
//! The stages, a file each: `setup.rs` (the session's subscriptions, the log, the stored
//! policy, the verifier), `run.rs` (the loop: waits, readings, the stale-sensor watchdog),
//! `cycle.rs` (one reading → features → action → command → telemetry and log), `swap.rs`
//! (verified policies in at the cycle boundary, rejections out), `stops.rs` (the operator's
//! controls, the latched stops and the stop command), `report.rs` (status messages and log
//! lines) and `finish.rs` (the vehicle left braking, the summary).

use std::sync::Arc;

use llpm_nn::{Policy, PolicyScratch};
use llpm_sim::car::{CarParams, PathTracker};
use llpm_transport::net::{BytesPublisher, Subscription};

use crate::log::CarLog;
use crate::safety::Safety;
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

/// The car runtime: one per car.
pub struct CarRuntime {
    setup: CarSetup,
    params: CarParams,
    tracker: PathTracker,
    vehicle: Box<dyn Vehicle>,
    waker: Arc<Waker>,
    mailbox: Arc<Mailbox>,
    status: Arc<BytesPublisher>,
    telemetry: BytesPublisher,
    _subscriptions: Vec<Subscription>,
    verifier: Option<std::thread::JoinHandle<()>>,
    log: Option<CarLog>,
    safety: Safety,
    policy: Option<(Policy, PolicyScratch, u64)>,
    cycle: u64,
    command_seq: u64,
    last_sensor_seq: u64,
    last_lateral: f64,
    latencies: Vec<f64>,
    summary: CarSummary,
    sum_abs: [f64; 2],
    driven: u64,
}
