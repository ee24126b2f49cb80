//! [`start_collector`]: where the learner's media are chosen, once — `llpm actor` processes
//! over iceoryx2 or actor threads over the in-process transport, plus a Zenoh session for
//! remote actors when `[transport.zenoh]` is set — and handed to the intake's [`Collector`].
#![cfg(feature = "train")]

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use llpm_actors::{ActorRunConfig, ActorSpec};
use llpm_learner::intake::{
    remote_rollout_capacity, Collector, IntakeConfig, LocalActors, Media, WeightsParts,
};
use llpm_nn::Policy;
use llpm_proxy::RewardModel;
use llpm_transport::inproc::{rollout_channel, InProcWeightsSink};
use llpm_transport::net::{NetRolloutSource, NetSession, Role};
use llpm_transport::roles::{RolloutSource, WeightsSink};
use llpm_transport::shm::{RolloutReceiver, ServiceSizes, ShmNode, WeightsSender};
use llpm_transport::signing::{Trust, WeightsSigner};
use llpm_transport::RolloutLayout;

use super::local_actors::{ActorThreads, ProcessActors};
use super::run_key;
use super::supervisor::Supervisor;
use crate::config::RunConfig;

/// What the intake needs of `config`, for a policy of `policy`'s widths.
pub fn intake_config(config: &RunConfig, policy: &Policy) -> IntakeConfig {
    let a = &config.actors;
    IntakeConfig {
        batches_per_iteration: a.batches_per_iteration(),
        max_lag: a.max_lag,
        take: a.take,
        elastic_wait_s: a.elastic_wait_s,
        layout: batch_layout(config, policy),
        obs_range: obs_range(config, policy.obs_dim()),
        local_slots: a.local_actors(),
        stall_timeout_s: config.transport.stall_timeout_s,
        start_timeout_s: config.transport.start_timeout_s,
    }
}

/// The env's observation ranges (`llpm_sim::obs_ranges`): what a batch must stay within, and
/// what the learner clips observations to before its running normaliser sees them.
pub fn obs_range(config: &RunConfig, obs_dim: usize) -> Vec<(f32, f32)> {
    llpm_sim::obs_ranges(&config.env, obs_dim)
}

/// The batch layout of `config`'s actors for a policy of `policy`'s widths.
pub fn batch_layout(config: &RunConfig, policy: &Policy) -> RolloutLayout {
    RolloutLayout {
        steps: config.actors.steps_per_env,
        envs: config.actors.envs_per_actor,
        obs_dim: policy.obs_dim(),
        act_dim: policy.action.wire_dim(),
    }
}

/// What a weights message carries of the run config to the actors: the sections an actor
/// reads ([`ActorRunConfig`]: the seed, `[env]`, `[actors]`) and nothing else, so that no
/// actor (nor anyone who fetches the weights) learns the signing key's path, the TLS files,
/// the car's endpoint or the rest of the run's setup.
///
/// # Errors
/// If it cannot be serialised.
pub fn actor_config_toml(config: &RunConfig) -> Result<String> {
    let sections = ActorRunConfig {
        seed: config.seed,
        env: config.env.clone(),
        actors: config.actors.clone(),
    };
    toml::to_string(&sections).context("serialising the actors' sections of the run config")
}

/// Starts the actors `config` asks for — `llpm actor` processes over iceoryx2, or threads
/// of this process — logging into `log_dir` with seeds of `first_incarnation`, and the
/// Zenoh session for remote actors if configured. The first weights are `policy` and
/// `reward`; every weights message is signed by `signer`, whose public key the local
/// actors are given to trust.
///
/// # Errors
/// If a service, the Zenoh session, a process or a thread cannot be created.
pub fn start_collector(
    config: &RunConfig,
    run_id: u64,
    log_dir: PathBuf,
    first_incarnation: u32,
    policy: &Policy,
    reward: &RewardModel,
    signer: WeightsSigner,
) -> Result<Collector> {
    let intake = intake_config(config, policy);
    let parts = WeightsParts::new(actor_config_toml(config)?, policy, reward)?;
    let trust = Trust::key(signer.public());
    let key_file = log_dir.join("weights.pub");
    let run = run_key(run_id);
    let local = config.actors.local_actors();
    let t = &config.transport;
    let mut sources: Vec<Box<dyn RolloutSource>> = Vec::new();
    let mut sinks: Vec<Box<dyn WeightsSink>> = Vec::new();
    let local_actors: Box<dyn LocalActors> = if config.actors.processes {
        let node = ShmNode::create(&format!("llpm-learner-{run}"))?;
        llpm_transport::shm::cleanup_dead_nodes(node.config());
        let sizes = ServiceSizes::for_actors(local.max(config.actors.actors));
        sources.push(Box::new(RolloutReceiver::create(&node, &run, sizes)?));
        let bytes: usize = parts.slices().iter().map(|p| p.len()).sum();
        let weights = WeightsSender::create(&node, &run, sizes, bytes.next_power_of_two())?;
        sinks.push(Box::new(weights));
        let supervisor = Supervisor::spawn(
            local,
            &run,
            log_dir,
            first_incarnation,
            signer.public(),
            config.actors.on_failure,
        )?;
        Box::new(ProcessActors { supervisor, node })
    } else {
        let sink = InProcWeightsSink::new();
        // The layout is the actors' to know; an in-process writer only needs a body size.
        let (writer, source) = rollout_channel(intake.layout);
        let wait = Duration::from_secs_f64(t.start_timeout_s.max(1.0));
        let like = ActorSpec {
            id: 0,
            incarnation: first_incarnation,
            run_id,
            log_dir,
            wait,
            leave_when_silent: false,
            max_batches: 0,
            trust,
            pause_per_batch: Duration::ZERO,
        };
        let threads = ActorThreads::spawn(local, &like, &sink, &writer)?;
        sources.push(Box::new(source));
        sinks.push(Box::new(sink));
        Box::new(threads)
    };
    let session = match &t.zenoh_session() {
        Some(zc) => {
            let capacity = remote_rollout_capacity(&intake);
            // Zenoh itself reassembles no message longer than a rollout of the run.
            let zc = &zc.clone().with_max_message_bytes(capacity.message_bytes());
            let session = NetSession::open(zc, Role::Learner, &run)
                .with_context(|| format!("opening the learner's Zenoh session ({zc:?})"))?;
            sinks.push(Box::new(session.weights_publisher()?));
            sources.push(Box::new(NetRolloutSource::open(&session, capacity)?));
            let tls = if zc.tls.is_some() {
                " --tls-dir <certs>"
            } else {
                ""
            };
            tracing::info!(
                "remote actors can join with `llpm actor --run {run} --zenoh <endpoint> --id <n> --trust-key {}{tls}` (learner listens on {:?})",
                key_file.display(),
                zc.listen
            );
            Some(session)
        }
        None => None,
    };
    let media = Media {
        sources,
        sinks,
        local: local_actors,
        session,
    };
    Ok(Collector::new(&intake, run_id, media, parts, signer))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actors_are_sent_only_the_sections_they_read() {
        let mut config = RunConfig {
            seed: 11,
            ..RunConfig::default()
        };
        config.actors.envs_per_actor = 3;
        config.transport.signing_key = Some("/secret/learner.key".into());
        config.transport.zenoh = Some(llpm_transport::net::ZenohConfig {
            listen: vec!["tls/0.0.0.0:7447".into()],
            tls: Some(llpm_transport::net::TlsConfig::in_dir(
                std::path::Path::new("/etc/llpm/certs"),
                "learner",
            )),
            ..Default::default()
        });
        let text = actor_config_toml(&config).unwrap();
        for secret in ["secret", "certs", "7447", "[ppo]", "[transport", "[train]"] {
            assert!(!text.contains(secret), "{secret:?} in\n{text}");
        }
        let read = ActorRunConfig::from_toml(&text).unwrap();
        assert_eq!(read.seed, 11);
        assert_eq!(read.actors, config.actors);
        assert_eq!(read.env, config.env);
    }
}
