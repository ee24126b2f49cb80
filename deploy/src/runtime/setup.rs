//! Setting a car up: the session's policy and control subscriptions, the log, the stored
//! policy (verified as any other) and the verifier thread.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use llpm_sim::car::{CarConfig, CarParams, PathTracker};
use llpm_transport::net::NetSession;
use llpm_transport::record::LiveServer;
use llpm_transport::weights::WEIGHTS_HEADER_BYTES;
use serde_json::json;

use super::{CarRuntime, CarSummary};
use crate::error::CarError;
use crate::log::{CarLog, Level};
use crate::policy_update::{PolicyCheck, MAX_DESCRIPTOR_BYTES, MAX_POLICY_BYTES};
use crate::safety::Safety;
use crate::store::PolicyStore;
use crate::vehicle::{Vehicle, Waker};
use crate::verifier::{lock, spawn_verifier, Mailbox};
use crate::wire::Control;

/// Policy messages waiting for the verifier; older ones are dropped beyond this.
const POLICY_QUEUE: usize = 4;

/// Everything a car run needs, resolved from the config and the command line.
#[derive(Debug, Clone)]
pub struct CarSetup {
    /// The car's id (`llpm/car/<id>/...`).
    pub id: u32,
    /// `[env.car]`: the vehicle parameters and the target path.
    pub car: CarConfig,
    /// Wall-clock control period.
    pub period: Duration,
    /// Budget from a reading's arrival to its command.
    pub deadline: Duration,
    /// The watchdog's `|d_e|` bound (m).
    pub max_lateral_m: f64,
    /// What a policy must pass.
    pub check: PolicyCheck,
    /// The last accepted policy.
    pub store: PolicyStore,
    /// The MCAP log to write.
    pub log_path: PathBuf,
    /// A Foxglove WebSocket server to serve the log's channels on, live.
    pub live: Option<Arc<LiveServer>>,
    /// Stop after this many cycles (tests, benchmarks).
    pub max_cycles: Option<u64>,
    /// Exit once the end of the path is reached.
    pub exit_at_end: bool,
}

impl CarRuntime {
    /// Sets the car up: loads and verifies the stored policy (a car without one does not
    /// move), subscribes to its policy and control keys on `session` (run `car`), starts the
    /// verifier and opens the log.
    ///
    /// # Errors
    /// [`CarError`] if the path, the session's declarations or the log cannot be made.
    pub fn new(
        setup: CarSetup,
        session: &NetSession,
        vehicle: Box<dyn Vehicle>,
        waker: Arc<Waker>,
    ) -> Result<Self, CarError> {
        let tracker = PathTracker::new(&setup.car).map_err(|e| CarError::Config(e.to_string()))?;
        let params = CarParams::from_config(&setup.car);
        let id = setup.id;
        let status = Arc::new(session.publisher(&format!("{id}/status"))?);
        let telemetry = session.publisher(&format!("{id}/telemetry"))?;
        let mailbox = Arc::new(Mailbox::default());
        let max_policy = WEIGHTS_HEADER_BYTES as u64 + MAX_DESCRIPTOR_BYTES + MAX_POLICY_BYTES;
        let policy_sub = {
            let (mailbox, waker) = (Arc::clone(&mailbox), Arc::clone(&waker));
            session.subscribe_to(&format!("{id}/policy"), move |payload| {
                if payload.len() as u64 > max_policy {
                    lock(&mailbox.events).push(json!({
                        "event": "policy", "accepted": false,
                        "reason": format!("{} bytes, more than the {max_policy} a car policy may have", payload.len()),
                    }));
                    waker.notify();
                    return;
                }
                let mut raw = lock(&mailbox.raw);
                if raw.len() == POLICY_QUEUE {
                    raw.pop_front();
                }
                raw.push_back((payload.to_vec(), Instant::now()));
                mailbox.raw_ready.notify_all();
            })?
        };
        let control_sub = {
            let (mailbox, waker) = (Arc::clone(&mailbox), Arc::clone(&waker));
            session.subscribe_to(&format!("{id}/control"), move |payload| {
                let mut bytes = [0u8; crate::wire::MAX_CONTROL_BYTES + 1];
                let n = payload.len().min(bytes.len());
                let mut at = 0;
                for slice in payload.slices() {
                    let take = slice.len().min(n - at);
                    bytes[at..at + take].copy_from_slice(&slice[..take]);
                    at += take;
                    if at == n {
                        break;
                    }
                }
                match Control::parse(&bytes[..n]) {
                    Ok(word) => lock(&mailbox.controls).push_back(word),
                    Err(err) => tracing::warn!("car {id}: {err}"),
                }
                waker.notify();
            })?
        };
        let target = (0..tracker.path().len())
            .map(|i| {
                let (x, y, _) = tracker.path().pose(i);
                [x, y]
            })
            .collect();
        if let Some(dir) = setup.log_path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| CarError::File {
                path: dir.to_path_buf(),
                reason: format!("creating the log directory: {e}"),
            })?;
        }
        let log = CarLog::create(&setup.log_path, target, setup.live.as_deref())?;
        let summary = CarSummary {
            car: id,
            cycles: 0,
            late_cycles: 0,
            reading_gaps: 0,
            stops: Vec::new(),
            policies_accepted: 0,
            policies_rejected: 0,
            policy_version: None,
            latency_p50_us: f64::NAN,
            latency_p99_us: f64::NAN,
            swap_us: Vec::new(),
            mean_abs_lateral_m: f64::NAN,
            mean_abs_heading_rad: f64::NAN,
            reached_end: false,
            periods_to_end: None,
            sensor_rejected: 0,
        };
        let mut runtime = Self {
            params,
            tracker,
            vehicle,
            waker,
            mailbox,
            status,
            telemetry,
            _subscriptions: vec![policy_sub, control_sub],
            verifier: None,
            log: Some(log),
            safety: Safety::default(),
            policy: None,
            cycle: 0,
            command_seq: 0,
            last_sensor_seq: 0,
            last_lateral: 0.0,
            latencies: Vec::with_capacity(1024),
            summary,
            sum_abs: [0.0; 2],
            driven: 0,
            setup,
        };
        let resumed = runtime.load_stored();
        runtime.start_verifier(resumed);
        Ok(runtime)
    }

    /// The stored policy, verified as any other; its version, if it drives.
    fn load_stored(&mut self) -> Option<u64> {
        let stored = match self.setup.store.load() {
            Ok(Some(bytes)) => bytes,
            Ok(None) => {
                self.note(
                    Level::Warning,
                    "no stored policy: the car stays still until one is pushed",
                );
                return None;
            }
            Err(err) => {
                self.note(
                    Level::Error,
                    &format!("{err}: the car stays still until a policy is pushed"),
                );
                return None;
            }
        };
        match self.setup.check.verify(&stored, None) {
            Ok(verified) => {
                let version = verified.version;
                self.note(
                    Level::Info,
                    &format!(
                        "resuming with the stored policy version {version} ({})",
                        verified.descriptor.source
                    ),
                );
                self.publish_status(json!({
                    "event": "policy", "accepted": true, "version": version,
                    "sha256": verified.sha256, "stored": true,
                }));
                let scratch = verified.policy.scratch(1);
                self.policy = Some((verified.policy, scratch, version));
                self.summary.policy_version = Some(version);
                Some(version)
            }
            Err(reason) => {
                self.note(
                    Level::Error,
                    &format!("the stored policy {} fails verification ({reason}): the car stays still until a policy is pushed", self.setup.store.path().display()),
                );
                None
            }
        }
    }

    fn start_verifier(&mut self, driving: Option<u64>) {
        self.verifier = Some(spawn_verifier(
            Arc::clone(&self.mailbox),
            Arc::clone(&self.waker),
            Arc::clone(&self.status),
            self.setup.check.clone(),
            self.setup.store.clone(),
            self.setup.id,
            driving,
        ));
    }
}
