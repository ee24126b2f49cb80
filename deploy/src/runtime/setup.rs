//! Setting a car up: the car's state (what it accepted over its life), the session's policy
//! and control subscriptions, the outbox of status and telemetry, the log, the stored policy
//! (verified as any other) and the verifier thread.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use llpm_sim::car::{CarConfig, CarParams, PathTracker};
use llpm_transport::net::NetSession;
use llpm_transport::record::LiveServer;
use llpm_transport::weights::WEIGHTS_HEADER_BYTES;
use serde_json::json;

use super::{CarRuntime, CarSummary, Limits};
use crate::control::CONTROL_BYTES;
use crate::error::CarError;
use crate::log::{CarLog, Level};
use crate::outbox::Outbox;
use crate::policy_update::{PolicyCheck, VersionRule, MAX_DESCRIPTOR_BYTES, MAX_POLICY_BYTES};
use crate::reading_gate::ReadingGate;
use crate::safety::Safety;
use crate::store::PolicyStore;
use crate::vehicle::{Vehicle, Waker};
use crate::verifier::{lock, spawn_verifier, Mailbox, Verifier, CONTROL_QUEUE};

/// Policy messages waiting for the verifier; older ones are dropped beyond this.
const POLICY_QUEUE: usize = 4;

/// Everything a car run needs, resolved from the config and the command line.
#[derive(Debug, Clone)]
pub struct CarSetup {
    /// The car's id (`llpm/car/<id>/...`).
    pub id: u32,
    /// `[env.car]`: the vehicle parameters and the target path.
    pub car: CarConfig,
    /// Wall-clock control period; readings less than half of it apart are dropped.
    pub period: Duration,
    /// Budget from a reading's arrival to its command.
    pub deadline: Duration,
    /// A reading whose stamp is further than this from the car's clock is dropped.
    pub max_reading_age: Duration,
    /// The watchdog's `|d_e|` bound (m).
    pub max_lateral_m: f64,
    /// What a policy must pass; its trusted keys also sign the control records.
    pub check: PolicyCheck,
    /// The car's state directory: the last accepted policy and what it accepted.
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
    /// Sets the car up: reads its state, loads and verifies the stored policy (a car without
    /// one does not move), subscribes to its policy and control keys on `session` (run
    /// `car`), starts the verifier and the outbox, and opens the log.
    ///
    /// # Errors
    /// [`CarError`] if the path, the car's state, the session's declarations or the log
    /// cannot be made or read.
    pub fn new(
        setup: CarSetup,
        session: &NetSession,
        vehicle: Box<dyn Vehicle>,
        waker: Arc<Waker>,
    ) -> Result<Self, CarError> {
        let tracker = PathTracker::new(&setup.car).map_err(|e| CarError::Config(e.to_string()))?;
        let params = CarParams::from_config(&setup.car);
        let id = setup.id;
        let state = Arc::new(Mutex::new(setup.store.load_state()?));
        let outbox = Outbox::spawn(
            session.publisher(&format!("{id}/status"))?,
            session.publisher(&format!("{id}/telemetry"))?,
        );
        let out = outbox.sender();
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
                let mut controls = lock(&mailbox.controls);
                // A record is 88 bytes: anything longer is refused before it is copied.
                if payload.len() > CONTROL_BYTES || controls.len() >= CONTROL_QUEUE {
                    mailbox.controls_dropped.fetch_add(1, Ordering::Relaxed);
                } else {
                    controls.push_back(payload.to_vec());
                }
                drop(controls);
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
        let gate = ReadingGate::new(setup.max_reading_age, setup.period / 2);
        let mut runtime = Self {
            params,
            tracker,
            vehicle,
            waker,
            mailbox,
            outbox,
            out,
            state,
            _subscriptions: vec![policy_sub, control_sub],
            verifier: None,
            log: Some(log),
            safety: Safety::default(),
            gate,
            limits: Limits::default(),
            policy: None,
            cycle: 0,
            command_seq: 0,
            last_sensor_seq: 0,
            last_lateral: 0.0,
            link_down: false,
            finished: false,
            latencies: Vec::with_capacity(1024),
            summary: CarSummary::new(id),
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
        match self.setup.check.verify(&stored, VersionRule::Stored) {
            Ok(verified) => {
                let version = verified.version;
                self.note(
                    Level::Info,
                    &format!(
                        "resuming with the stored policy version {version} ({})",
                        verified.descriptor.source
                    ),
                );
                self.heal_state(version);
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

    /// A stored policy newer than the state's highest version (the car stopped between
    /// storing the one and the other) raises it.
    fn heal_state(&mut self, stored: u64) {
        let mut state = lock(&self.state);
        if state.highest_version.is_some_and(|h| h >= stored) {
            return;
        }
        state.accepted(stored, None);
        if let Err(err) = self.setup.store.save_state(&state) {
            drop(state);
            self.store_failed(&err.to_string());
        }
    }

    fn start_verifier(&mut self, driving: Option<u64>) {
        let verifier = Verifier {
            mailbox: Arc::clone(&self.mailbox),
            waker: Arc::clone(&self.waker),
            check: self.setup.check.clone(),
            store: self.setup.store.clone(),
            state: Arc::clone(&self.state),
        };
        self.verifier = Some(spawn_verifier(verifier, driving));
    }
}
