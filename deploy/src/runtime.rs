//! [`CarRuntime`]: the control loop. Each sensor reading starts a cycle: features against the
//! target path ([`PathTracker`], as the simulator computes them), the policy's mean action,
//! the watchdog, the command, telemetry and the log. Policy updates are verified on their own
//! thread and swapped in at the start of a cycle.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use llpm_nn::{Policy, PolicyScratch};
use llpm_sim::car::{CarConfig, CarParams, PathTracker};
use llpm_transport::net::{BytesPublisher, NetSession, Subscription};
use llpm_transport::record::{now_ns, LiveServer};
use llpm_transport::weights::WEIGHTS_HEADER_BYTES;
use serde_json::{json, Value};

use crate::error::CarError;
use crate::log::{CarLog, Level, OBS_NAMES};
use crate::policy_update::{PolicyCheck, MAX_DESCRIPTOR_BYTES, MAX_POLICY_BYTES};
use crate::safety::{Safety, StopReason};
use crate::store::PolicyStore;
pub use crate::summary::CarSummary;
use crate::vehicle::{Reading, Vehicle, Waker};
use crate::verifier::{lock, spawn_verifier, Mailbox};
use crate::wire::{Command, Control, FLAG_STOP};

/// Policy messages waiting for the verifier; older ones are dropped beyond this.
const POLICY_QUEUE: usize = 4;
/// Latencies kept for the percentiles of the summary (the newest).
const LATENCY_WINDOW: usize = 1 << 16;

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

    /// Runs until `interrupt` is set, `max_cycles` are done or (with `exit_at_end`) the path
    /// ends; returns the summary.
    ///
    /// # Errors
    /// [`CarError`] if the vehicle or the log fails.
    pub fn run(mut self, interrupt: &AtomicBool) -> Result<CarSummary, CarError> {
        let period = self.setup.period;
        let stale_after = 2 * period;
        let mut seen = self.waker.events();
        let mut last_arrival = Instant::now();
        let mut last_cycle: Option<Instant> = None;
        let mut next_stop_resend = Instant::now() + period;
        self.publish_status(json!({
            "event": "started", "policy_version": self.summary.policy_version,
            "period_s": period.as_secs_f64(),
        }));
        loop {
            if interrupt.load(Ordering::Relaxed)
                || self.setup.max_cycles.is_some_and(|n| self.cycle >= n)
            {
                break;
            }
            let stale_at = last_arrival + stale_after;
            let mut wake = stale_at.min(next_stop_resend);
            if let Some(due) = self.vehicle.next_due() {
                wake = wake.min(due);
            }
            // Wake at least every 100 ms to see an interrupt.
            wake = wake.min(Instant::now() + Duration::from_millis(100));
            seen = self.waker.wait_until(seen, wake);
            self.drain_events()?;
            self.handle_controls(last_arrival + stale_after)?;
            let now = Instant::now();
            if let Some(reading) = self.vehicle.poll(now) {
                if let Some(prev) = last_cycle {
                    if reading.arrived.saturating_duration_since(prev) > period * 3 / 2 {
                        self.summary.reading_gaps += 1;
                    }
                }
                last_cycle = Some(reading.arrived);
                last_arrival = reading.arrived;
                next_stop_resend = reading.arrived + period;
                if self.cycle_once(reading)? {
                    break;
                }
                continue;
            }
            // The watchdog arms with the first reading: a car waiting for its sensors at
            // start is not a fault (it sends stops all the same).
            let waiting = last_cycle.is_none();
            if now >= stale_at
                && !waiting
                && self.stop(
                    StopReason::SensorStale,
                    "no sensor reading for 2 control periods",
                )?
            {
                next_stop_resend = now;
            }
            if now >= next_stop_resend && (now >= stale_at || waiting) {
                // Without readings the stop is repeated every period, and these ticks are the
                // cycle boundaries where a policy may come in (the car still waits for data).
                self.swap_in();
                self.send_stop()?;
                next_stop_resend = now + period;
            }
        }
        self.finish()
    }

    /// One cycle for one reading. Returns whether to exit (the path ended, `exit_at_end`).
    fn cycle_once(&mut self, reading: Reading) -> Result<bool, CarError> {
        self.swap_in();
        let pose = reading.sensors.pose;
        let proj = self.tracker.track(pose[0], pose[1]);
        let features = self.tracker.features(&proj, &pose);
        self.last_lateral = features[2];
        self.last_sensor_seq = reading.sensors.seq;
        if features[2].abs() > self.setup.max_lateral_m {
            self.stop(
                StopReason::LateralBound,
                &format!(
                    "|d_e| = {:.3} m beyond the bound {} m",
                    features[2].abs(),
                    self.setup.max_lateral_m
                ),
            )?;
        }
        let at_end = self.tracker.at_end(&proj);
        if at_end && !self.summary.reached_end && self.policy.is_some() {
            self.summary.reached_end = true;
            self.summary.periods_to_end = Some(self.driven);
            self.stop(StopReason::PathEnd, "the end of the target path")?;
        }
        let obs = features.map(|f| f as f32);
        let mut action = [0f32; 2];
        let mut driving = false;
        if let (None, Some((policy, scratch, _))) = (self.safety.stopped(), self.policy.as_mut()) {
            let mut log_prob = [0f32; 1];
            policy.act_into(
                &obs,
                scratch,
                None::<&mut rand_chacha::ChaCha8Rng>,
                &mut action,
                &mut log_prob,
            );
            if action.iter().all(|a| a.is_finite()) {
                driving = true;
            } else {
                self.stop(
                    StopReason::PolicyOutput,
                    &format!("the policy's action {action:?} is not finite"),
                )?;
            }
        }
        let command = if driving {
            let a = action.map(|a| f64::from(a).clamp(-1.0, 1.0));
            Command {
                seq: self.command_seq,
                sensor_seq: reading.sensors.seq,
                accel_mps2: a[0] * self.params.max_accel_mps2,
                steer_rad: a[1] * self.params.max_steer_rad,
                flags: 0,
            }
        } else {
            self.stop_command()
        };
        self.vehicle.send(&command)?;
        self.command_seq += 1;
        let latency = reading.arrived.elapsed();
        let latency_us = latency.as_secs_f64() * 1e6;
        if latency > self.setup.deadline {
            self.summary.late_cycles += 1;
            if self.summary.late_cycles <= 10 || self.summary.late_cycles.is_power_of_two() {
                tracing::warn!(
                    "car {}: cycle {} late: command {latency_us:.0} µs after the reading (deadline {:?}); {} late so far",
                    self.setup.id, self.cycle, self.setup.deadline, self.summary.late_cycles
                );
            }
        }
        if self.latencies.len() == LATENCY_WINDOW {
            self.latencies.remove(0);
        }
        self.latencies.push(latency_us);
        if driving {
            self.driven += 1;
            self.sum_abs[0] += features[2].abs();
            self.sum_abs[1] += features[1].abs();
        }
        let version = self.policy.as_ref().map(|p| p.2);
        let stopped = self.stop_reason().map(StopReason::as_str);
        let time_ns = now_ns();
        let state = json!({
            "cycle": self.cycle, "sensor_seq": reading.sensors.seq, "stamp_ns": reading.sensors.stamp_ns,
            "pose": pose, "features": features,
            "obs_names": OBS_NAMES,
            "policy_version": version, "stopped": stopped, "latency_us": latency_us,
        });
        let command_json = json!({
            "cycle": self.cycle, "sensor_seq": reading.sensors.seq,
            "accel_mps2": command.accel_mps2, "steer_rad": command.steer_rad,
            "action": action, "stop": command.is_stop(),
        });
        let telemetry = json!({
            "car": self.setup.id, "cycle": self.cycle, "sensor_seq": reading.sensors.seq,
            "pose": pose, "features": features, "command": command_json,
            "policy_version": version, "stopped": stopped, "latency_us": latency_us,
            "late_cycles": self.summary.late_cycles,
        });
        if let Err(err) = self.telemetry.put(telemetry.to_string().as_bytes()) {
            tracing::warn!("car {}: telemetry not sent: {err}", self.setup.id);
        }
        if let Some(log) = self.log.as_mut() {
            log.cycle(time_ns, &state, &command_json, pose)?;
        }
        self.cycle += 1;
        self.summary.cycles = self.cycle;
        Ok(at_end && self.setup.exit_at_end && self.summary.reached_end)
    }

    /// Swaps in a verified policy waiting for the cycle boundary, and acknowledges it.
    fn swap_in(&mut self) {
        let Some((verified, arrived)) = lock(&self.mailbox.verified).take() else {
            return;
        };
        let swap_us = arrived.elapsed().as_secs_f64() * 1e6;
        let version = verified.version;
        let scratch = verified.policy.scratch(1);
        let previous = self.policy.as_ref().map(|p| p.2);
        self.policy = Some((verified.policy, scratch, version));
        self.summary.policy_version = Some(version);
        self.summary.policies_accepted += 1;
        self.summary.swap_us.push(swap_us);
        let event = json!({
            "event": "policy", "accepted": true, "version": version, "previous": previous,
            "sha256": verified.sha256, "source": verified.descriptor.source,
            "cycle": self.cycle, "swap_us": swap_us,
        });
        self.publish_status(event.clone());
        self.note(
            Level::Info,
            &format!(
                "policy version {version} driving from cycle {} ({})",
                self.cycle, verified.descriptor.source
            ),
        );
        if let Some(log) = self.log.as_mut() {
            let _ = log.policy(now_ns(), &event);
        }
    }

    fn drain_events(&mut self) -> Result<(), CarError> {
        let events = std::mem::take(&mut *lock(&self.mailbox.events));
        for event in events {
            self.summary.policies_rejected += 1;
            let reason = event["reason"].as_str().unwrap_or("").to_owned();
            if event.get("car").is_none() {
                // Refused in the subscriber (too large): not published yet.
                self.publish_status(event.clone());
            }
            if let Some(log) = self.log.as_mut() {
                log.policy(now_ns(), &event)?;
                log.line(
                    now_ns(),
                    Level::Warning,
                    &format!("policy rejected: {reason}"),
                )?;
            }
        }
        Ok(())
    }

    fn handle_controls(&mut self, stale_at: Instant) -> Result<(), CarError> {
        let words: Vec<Control> = lock(&self.mailbox.controls).drain(..).collect();
        for word in words {
            match word {
                Control::EStop => {
                    self.stop(StopReason::EStop, "e-stop")?;
                    self.send_stop()?;
                }
                Control::Resume => {
                    let cause = if Instant::now() >= stale_at {
                        Some(StopReason::SensorStale)
                    } else if self.last_lateral.abs() > self.setup.max_lateral_m {
                        Some(StopReason::LateralBound)
                    } else if self.safety.stopped() == Some(StopReason::PathEnd) {
                        Some(StopReason::PathEnd)
                    } else {
                        None
                    };
                    match self.safety.resume(cause) {
                        Ok(()) => {
                            self.publish_status(
                                json!({"event": "resume", "accepted": true, "cycle": self.cycle}),
                            );
                            self.note(Level::Info, "resumed by the operator");
                        }
                        Err(reason) => {
                            self.publish_status(json!({"event": "resume", "accepted": false, "reason": reason, "cycle": self.cycle}));
                            self.note(Level::Warning, &format!("resume refused: {reason}"));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Latches a stop; on a new one, publishes and logs it. Returns whether it was new.
    fn stop(&mut self, reason: StopReason, detail: &str) -> Result<bool, CarError> {
        if !self.safety.stop(reason) {
            return Ok(false);
        }
        self.summary
            .stops
            .push((self.cycle, reason.as_str().to_owned()));
        self.publish_status(json!({
            "event": "stop", "reason": reason.as_str(), "detail": detail, "cycle": self.cycle,
        }));
        let level = if reason == StopReason::PathEnd {
            Level::Info
        } else {
            Level::Warning
        };
        self.note(level, &format!("stop: {reason}: {detail}"));
        Ok(true)
    }

    fn stop_reason(&self) -> Option<StopReason> {
        self.safety
            .stopped()
            .or(self.policy.is_none().then_some(StopReason::NoPolicy))
    }

    fn stop_command(&self) -> Command {
        Command {
            seq: self.command_seq,
            sensor_seq: self.last_sensor_seq,
            accel_mps2: -self.params.max_accel_mps2,
            steer_rad: 0.0,
            flags: FLAG_STOP,
        }
    }

    fn send_stop(&mut self) -> Result<(), CarError> {
        let command = self.stop_command();
        self.vehicle.send(&command)?;
        self.command_seq += 1;
        Ok(())
    }

    fn publish_status(&self, mut event: Value) {
        event["car"] = json!(self.setup.id);
        if let Err(err) = self.status.put(event.to_string().as_bytes()) {
            tracing::warn!("car {}: status not sent: {err}", self.setup.id);
        }
    }

    /// Logs a line to stderr and to the MCAP log.
    fn note(&mut self, level: Level, message: &str) {
        let id = self.setup.id;
        match level {
            Level::Info => tracing::info!("car {id}: {message}"),
            Level::Warning => tracing::warn!("car {id}: {message}"),
            Level::Error => tracing::error!("car {id}: {message}"),
        }
        if let Some(log) = self.log.as_mut() {
            if let Err(err) = log.line(now_ns(), level, message) {
                tracing::warn!("car {id}: log: {err}");
            }
        }
    }

    fn finish(mut self) -> Result<CarSummary, CarError> {
        // A car that stops its runtime leaves the vehicle braking.
        let _ = self.send_stop();
        self.mailbox.closing.store(true, Ordering::Release);
        self.mailbox.raw_ready.notify_all();
        if let Some(handle) = self.verifier.take() {
            let _ = handle.join();
        }
        self.drain_events()?;
        let mut sorted = self.latencies.clone();
        sorted.sort_by(f64::total_cmp);
        let pct = |q: f64| {
            if sorted.is_empty() {
                f64::NAN
            } else {
                sorted[((sorted.len() - 1) as f64 * q).round() as usize]
            }
        };
        self.summary.latency_p50_us = pct(0.5);
        self.summary.latency_p99_us = pct(0.99);
        if self.driven > 0 {
            self.summary.mean_abs_lateral_m = self.sum_abs[0] / self.driven as f64;
            self.summary.mean_abs_heading_rad = self.sum_abs[1] / self.driven as f64;
        }
        self.summary.sensor_rejected = self.vehicle.rejected();
        self.publish_status(json!({"event": "exit", "cycles": self.cycle}));
        if let Some(log) = self.log.take() {
            log.finish()?;
        }
        Ok(self.summary)
    }
}
