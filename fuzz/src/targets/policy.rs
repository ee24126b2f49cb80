//! `policy`: a policy file as an actor receives it in a weights message (or reads it from
//! disk): `TensorFile::from_bytes`, then `Policy::read_from`; a policy read is then used
//! (one forward pass, sampled and deterministic) and written back.
//!
//! Seeds: a freshly initialised policy for every env's observation and action space.

use llpm_nn::{Activation, Policy, PolicyAction, TensorFile};
use llpm_sim::{ActionSpace, Env};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::target::{Field, Rejection, Shape, Target};

/// The policy target.
pub struct PolicyTarget {
    seeds: Vec<Vec<u8>>,
}

impl PolicyTarget {
    /// Initialises and writes a policy for every env.
    pub fn new() -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let seeds = super::envs::all()
            .iter()
            .map(|env| {
                let spec = env.spec();
                let action = match spec.action_space {
                    ActionSpace::Discrete { n } => PolicyAction::Discrete { n },
                    ActionSpace::Continuous { .. } => PolicyAction::Continuous {
                        act_dim: spec.action_dim(),
                    },
                };
                let mut policy =
                    Policy::new(spec.obs_dim(), action, &[8, 8], Activation::Tanh, &mut rng);
                let obs: Vec<f32> = (0..3 * spec.obs_dim()).map(|i| i as f32 * 0.1).collect();
                policy.obs_norm.update(&obs);
                let mut file = TensorFile::new();
                policy.write_to(&mut file).expect("a fresh file");
                file.set_metadata("llpm.env", &spec.name);
                file.to_bytes().expect("f32 tensors serialise")
            })
            .collect();
        Self { seeds }
    }
}

impl Target for PolicyTarget {
    fn name(&self) -> &'static str {
        "policy"
    }

    fn seeds(&self) -> Vec<Vec<u8>> {
        self.seeds.clone()
    }

    fn shape(&self) -> Shape {
        let tokens = [
            "\"dtype\":\"F32\"",
            "F16",
            "I64",
            "BOOL",
            "\"shape\":",
            "\"data_offsets\":",
            "__metadata__",
            "llpm.action",
            "discrete:3",
            "discrete:0",
            "continuous:0",
            "continuous:4294967296",
            "discrete:18446744073709551615",
            "llpm.obs_clip",
            "llpm.obs_count",
            "llpm.obs_mean_f64",
            "llpm.obs_m2_f64",
            "llpm.obs_eps",
            "layer_sizes",
            "activations",
            "\"relu\"",
            "\"identity\"",
            "NaN",
            "inf",
            "-inf",
            "-1",
            "0",
            "1e308",
            "-0",
            "100000000",
            "4294967295",
            "18446744073709551615",
            "[]",
            "[0]",
            "[0,0]",
            "[4294967296,4294967296]",
            "[100000,100000]",
            ",",
            "\"",
            "{",
            "}",
            "\\u0000",
            "0.weight",
            "0.bias",
            "2.weight",
            "log_std",
            "obs_mean",
            "obs_var",
        ];
        Shape {
            fields: vec![Field::new(0, 8)],
            f32_body: None,
            tokens: tokens.iter().map(|t| t.as_bytes().to_vec()).collect(),
            structured: Some(crate::safetensors::mutate),
        }
    }

    fn run(&mut self, input: &[u8]) -> Result<(), Rejection> {
        let file = TensorFile::from_bytes(input, "fuzz input")?;
        let policy = Policy::read_from(&file)?;
        let batch = 2;
        let mut scratch = policy.scratch(batch);
        let obs = vec![0.5; batch * policy.obs_dim()];
        let mut act = vec![0.0; batch * policy.action.wire_dim()];
        let mut logp = vec![0.0; batch];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        policy.act_into(&obs, &mut scratch, Some(&mut rng), &mut act, &mut logp);
        policy.act_into::<ChaCha8Rng>(&obs, &mut scratch, None, &mut act, &mut logp);
        let mut back = TensorFile::new();
        policy.write_to(&mut back)?;
        std::hint::black_box(back.to_bytes()?);
        Ok(())
    }
}
