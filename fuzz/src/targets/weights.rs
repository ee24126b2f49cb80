//! `weights`: a weights message as a remote actor without `--trust-key` receives it (the worst
//! case: no signature to stop a forgery), with its SHA-256 recomputed over the mutated body as
//! any attacker can: `WeightsMsg::decode`, then what the actor does on its first weights —
//! the run config parsed and validated, the policy and reward model read, the actor built.
//!
//! Seeds: a message of every env's shipped config (one env and 8 steps per actor, so that a
//! valid input builds quickly) with a fresh policy and the task reward.

use llpm_actors::{build_actor, ActorRunConfig};
use llpm_learner::intake::WeightsParts;
use llpm_nn::{Activation, Policy, PolicyAction};
use llpm_proxy::RewardModel;
use llpm_sim::{ActionSpace, AnyEnv, Env};
use llpm_transport::weights::{encode, WEIGHTS_HEADER_BYTES};
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use crate::target::{Field, Rejection, Shape, Target};

/// The weights message target.
pub struct Weights {
    seeds: Vec<Vec<u8>>,
}

impl Weights {
    /// A message for every env llpm ships a config for.
    pub fn new() -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let seeds = llpm_sim::EnvName::ALL
            .iter()
            .map(|name| {
                let text = llpm_sim::shipped_config(name.as_str()).expect("a shipped config");
                let mut config = ActorRunConfig::from_toml(text).expect("the shipped configs load");
                config.actors.envs_per_actor = 1;
                config.actors.steps_per_env = 8;
                let toml = toml::to_string(&config).expect("a config serialises");
                let spec = AnyEnv::from_config(&config.env)
                    .expect("the shipped envs build")
                    .spec()
                    .clone();
                let action = match spec.action_space {
                    ActionSpace::Discrete { n } => PolicyAction::Discrete { n },
                    ActionSpace::Continuous { .. } => PolicyAction::Continuous {
                        act_dim: spec.action_dim(),
                    },
                };
                let policy = Policy::new(spec.obs_dim(), action, &[8], Activation::Tanh, &mut rng);
                let parts = WeightsParts::new(toml, &policy, &RewardModel::Task)
                    .expect("a fresh policy serialises");
                let header = parts.header(7, 1, 0, WeightsKind::Weights);
                let mut out = Vec::new();
                encode(&header, parts.slices(), &mut out);
                out
            })
            .collect();
        Self { seeds }
    }
}

impl Target for Weights {
    fn name(&self) -> &'static str {
        "weights"
    }

    fn seeds(&self) -> Vec<Vec<u8>> {
        self.seeds.clone()
    }

    fn shape(&self) -> Shape {
        let tokens = [
            "[actors]",
            "[env]",
            "[ppo]",
            "envs_per_actor = ",
            "steps_per_env = ",
            "actors = ",
            "max_lag = ",
            "hidden = [",
            "name = \"hopper\"",
            "name = \"acrobot\"",
            "= -1",
            "= 0",
            "= 1e308",
            "= nan",
            "= inf",
            "= 4294967296",
            "= 1000000000000",
            "\"\n",
            "\n[",
            "llpm.action",
            "discrete:3",
            "continuous:1000000",
            "layer_sizes",
            "F32",
            "\"shape\":",
            "llpm.kind",
            "reward",
            "gaifo",
        ];
        Shape {
            // Magic, format version, kind, reserved (4 bytes); run id, version, request and
            // the three part lengths (8 bytes).
            fields: vec![
                Field::new(0, 4),
                Field::new(4, 4),
                Field::new(8, 8),
                Field::new(16, 8),
                Field::new(24, 8),
                Field::new(32, 4),
                Field::new(36, 4),
                Field::new(40, 8),
                Field::new(48, 8),
                Field::new(56, 8),
            ],
            f32_body: None,
            tokens: tokens.iter().map(|t| t.as_bytes().to_vec()).collect(),
            structured: None,
        }
    }

    fn run(&mut self, input: &[u8]) -> Result<(), Rejection> {
        let mut input = input.to_vec();
        if input.len() >= WEIGHTS_HEADER_BYTES {
            // Reseal: the SHA-256 protects against accidents, not against an attacker.
            let digest: [u8; 32] = Sha256::digest(&input[WEIGHTS_HEADER_BYTES..]).into();
            let mut header = WeightsHeader::from_bytes(&input)?;
            header.sha256 = digest;
            input[..WEIGHTS_HEADER_BYTES].copy_from_slice(&header.to_bytes());
        }
        let msg = WeightsMsg::decode(&input, None)?;
        if msg.kind == WeightsKind::Weights {
            let (_, actor) = build_actor(&msg, 0, 0).map_err(|e| chain(&e))?;
            std::hint::black_box(actor.layout());
        }
        Ok(())
    }
}

/// `err` and its sources, one after the other.
fn chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(e) = source {
        text.push_str(": ");
        text.push_str(&e.to_string());
        source = e.source();
    }
    text
}
