//! `--push-to`: while a car is trained, evaluate the policy now and then and push it to the
//! robot car when it beats the last one the car accepted. Pushing (signing, waiting for the car,
//! its acknowledgement) runs on a thread of its own, so a slow or absent car never stalls the
//! training; at most one push is in flight, and evaluations meanwhile are skipped.

use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result};
use llpm_deploy::{CarDescriptor, VehicleParams};
use llpm_nn::{Policy, TensorFile};
use llpm_sim::car::CarParams;
use llpm_sim::{derive_seed, AnyEnv};
use serde::Serialize;

use super::evaluate::{evaluate_policy, normalized_score};
use crate::car::{unix_ms, Operator, PolicyUpdate};
use crate::config::{PushConfig, RunConfig, Scores};
use crate::episodes::EpisodeSummary;
use crate::policy_info::PolicyInfo;
use crate::runtime::keys::read_signing_key;

/// The RNG stream of the push evaluations (apart from the final evaluation's).
const PUSH_EVAL_STREAM: u64 = 0x7075_7368;

/// One push and the car's answer (also in `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct PushRecord {
    /// Iterations done when the policy was evaluated.
    pub iteration: usize,
    /// Its normalized score in that evaluation.
    pub normalized_score: f64,
    /// The version it was pushed as.
    pub version: u64,
    /// Whether the car took it.
    pub accepted: bool,
    /// The car's reason for a rejection, or why no answer came.
    pub reason: Option<String>,
}

/// A policy on its way to the car.
struct Job {
    record: PushRecord,
    bytes: Vec<u8>,
}

/// Evaluates and pushes; owned by the training loop.
pub struct CarPusher {
    config: PushConfig,
    jobs: Option<SyncSender<Job>>,
    answers: Receiver<PushRecord>,
    thread: Option<JoinHandle<()>>,
    in_flight: bool,
    /// The score of the last policy the car accepted.
    best: f64,
    last_version: u64,
    metadata: Vec<(String, String)>,
    records: Vec<PushRecord>,
}

impl CarPusher {
    /// Opens the Zenoh session to the car and starts the pushing thread.
    ///
    /// # Errors
    /// Without a signing key, or if the session cannot open.
    pub fn start(config: &RunConfig, push: &PushConfig, source: &str) -> Result<Self> {
        let key = config
            .transport
            .signing_key
            .as_deref()
            .context("[push] needs [transport] signing_key")?;
        let signer = read_signing_key(key).context("[transport] signing_key")?;
        let insecure = config.transport.insecure;
        let operator = Operator::open(push.car, &push.connect, &[], push.tls.clone(), insecure)
            .with_context(|| format!("[push]: opening the session to car {}", push.car))?;
        let descriptor = CarDescriptor::new(
            VehicleParams::of(&CarParams::from_config(&config.env.car)),
            source.to_owned(),
        );
        let timeout = Duration::from_secs_f64(push.timeout_s);
        let (jobs, inbox) = mpsc::sync_channel::<Job>(1);
        let (outbox, answers) = mpsc::channel();
        let car = push.car;
        let thread = std::thread::Builder::new()
            .name("car-push".into())
            .spawn(move || {
                for mut job in inbox {
                    let update = PolicyUpdate {
                        version: job.record.version,
                        rollback_of: None,
                        descriptor: &descriptor,
                        policy: &job.bytes,
                    };
                    match operator.push(&signer, &update, timeout) {
                        Ok(ack) => {
                            job.record.accepted = ack["accepted"] == true;
                            job.record.reason = ack["reason"].as_str().map(str::to_owned);
                        }
                        Err(err) => job.record.reason = Some(format!("{err:#}")),
                    }
                    if outbox.send(job.record).is_err() {
                        return;
                    }
                }
            })
            .context("starting the car-push thread")?;
        // The metadata of `policy.safetensors` (what goes in and comes out), and the env config.
        let spec = llpm_sim::Env::spec(&llpm_sim::AnyEnv::from_config(&config.env)?).clone();
        let mut metadata = PolicyInfo::of(&spec, config.train.method.as_str()).metadata();
        metadata.push((
            "llpm.env_config".into(),
            serde_json::to_string(&config.env)?,
        ));
        tracing::info!(
            "pushing to car {car} every {} iterations when the policy beats the last one the car took ({} evaluation episodes)",
            push.every,
            push.episodes
        );
        Ok(Self {
            config: push.clone(),
            jobs: Some(jobs),
            answers,
            thread: Some(thread),
            in_flight: false,
            best: f64::NEG_INFINITY,
            last_version: 0,
            metadata,
            records: Vec::new(),
        })
    }

    /// After iteration `done` of `total`: takes in the car's answers, and on an evaluation
    /// iteration with no push in flight evaluates `policy` and pushes it if it beats the best
    /// the car took.
    ///
    /// # Errors
    /// If the evaluation or the policy's encoding fails.
    pub fn after_iteration(
        &mut self,
        done: usize,
        total: usize,
        env: &AnyEnv,
        policy: &Policy,
        scores: &Scores,
        seed: u64,
    ) -> Result<()> {
        self.take_answers();
        if self.in_flight || !(done.is_multiple_of(self.config.every) || done == total) {
            return Ok(());
        }
        let eval_seed = derive_seed(seed, PUSH_EVAL_STREAM, done as u64);
        let episodes = evaluate_policy(env, policy, self.config.episodes, eval_seed)?;
        let summary = EpisodeSummary::of(llpm_sim::Env::spec(env), &episodes);
        let score = normalized_score(summary.task_return.mean, scores);
        if score.is_nan() || score <= self.best {
            tracing::debug!(
                "iteration {done}: score {score:.3}, not above {:.3}: no push",
                self.best
            );
            return Ok(());
        }
        let mut file = TensorFile::new();
        policy.write_to(&mut file)?;
        for (key, value) in &self.metadata {
            file.set_metadata(key, value);
        }
        file.set_metadata("llpm.iteration", &done.to_string());
        let bytes = file.to_bytes()?;
        self.last_version = unix_ms().max(self.last_version + 1);
        let job = Job {
            record: PushRecord {
                iteration: done,
                normalized_score: score,
                version: self.last_version,
                accepted: false,
                reason: None,
            },
            bytes,
        };
        if let Some(jobs) = &self.jobs {
            if jobs.try_send(job).is_ok() {
                self.in_flight = true;
            }
        }
        Ok(())
    }

    /// Waits for the push in flight (at most its timeout and a little) and returns every
    /// push's record.
    pub fn finish(mut self) -> Vec<PushRecord> {
        if self.in_flight {
            let wait = Duration::from_secs_f64(self.config.timeout_s + 2.0);
            if let Ok(record) = self.answers.recv_timeout(wait) {
                self.answer(record);
            }
        }
        drop(self.jobs.take());
        if let Some(thread) = self.thread.take() {
            if !self.in_flight {
                let _ = thread.join();
            }
        }
        self.records
    }

    fn take_answers(&mut self) {
        loop {
            match self.answers.try_recv() {
                Ok(record) => self.answer(record),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            }
        }
    }

    fn answer(&mut self, record: PushRecord) {
        self.in_flight = false;
        let car = self.config.car;
        if record.accepted {
            self.best = record.normalized_score;
            tracing::info!(
                "car {car} took the policy of iteration {} (score {:.3}) as version {}",
                record.iteration,
                record.normalized_score,
                record.version
            );
        } else {
            tracing::warn!(
                "car {car} did not take the policy of iteration {} (version {}): {}",
                record.iteration,
                record.version,
                record.reason.as_deref().unwrap_or("no reason given")
            );
        }
        self.records.push(record);
    }
}
