//! [`Policy`]: an actor network, its action head and the observation normaliser it was
//! trained with, self-described in one safetensors file that any framework can run.

use std::path::Path;

use rand::Rng;

use crate::activation::Activation;
use crate::categorical::Categorical;
use crate::error::TensorFileError;
use crate::gaussian::DiagGaussian;
use crate::init::Init;
use crate::mlp::Mlp;
use crate::running_norm::RunningNorm;
use crate::scratch::MlpScratch;
use crate::tensor_file::TensorFile;

/// The action space a policy acts in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyAction {
    /// `act_dim` continuous actions, normalised to [−1, 1] by the env; a diagonal Gaussian
    /// with a state-independent log-std.
    Continuous {
        /// Number of action entries.
        act_dim: usize,
    },
    /// One of `n` actions, written as one `f32` holding the index; a categorical over logits.
    Discrete {
        /// Number of actions.
        n: usize,
    },
}

impl PolicyAction {
    /// Entries one action occupies on the wire: `act_dim`, or 1 for a discrete index.
    pub fn wire_dim(self) -> usize {
        match self {
            PolicyAction::Continuous { act_dim } => act_dim,
            PolicyAction::Discrete { .. } => 1,
        }
    }

    /// Width of the network's output: means or logits.
    pub fn head_dim(self) -> usize {
        match self {
            PolicyAction::Continuous { act_dim } => act_dim,
            PolicyAction::Discrete { n } => n,
        }
    }

    /// The action space as files name it: `continuous:{act_dim}` or `discrete:{n}`.
    pub fn to_text(self) -> String {
        match self {
            PolicyAction::Continuous { act_dim } => format!("continuous:{act_dim}"),
            PolicyAction::Discrete { n } => format!("discrete:{n}"),
        }
    }

    fn from_text(text: &str) -> Option<Self> {
        let (kind, n) = text.split_once(':')?;
        let n: usize = n.parse().ok().filter(|&n| n > 0)?;
        match kind {
            "continuous" => Some(PolicyAction::Continuous { act_dim: n }),
            "discrete" => Some(PolicyAction::Discrete { n }),
            _ => None,
        }
    }
}

/// A stochastic policy: `net` maps normalised observations to Gaussian means (with
/// `log_std`) or categorical logits.
///
/// Observations are normalised as `clamp((obs − mean) / sqrt(var + eps), −clip, clip)` with
/// the statistics in `obs_norm`, frozen while the policy acts.
///
/// # File format
/// [`Policy::save`] writes safetensors: the network as `0.weight`, `0.bias`, `2.weight`, …
/// (a PyTorch `nn.Sequential`, see [`TensorFile`]), `log_std` (`[act_dim]`, continuous
/// only), `obs_mean`, `obs_var` (`[obs_dim]`); metadata `llpm.kind = "policy"`,
/// `llpm.action = "continuous:3" | "discrete:3"`, `llpm.obs_clip`, `llpm.obs_eps`,
/// `llpm.env` and any extra entries given. Running it with numpy alone: normalise the
/// observation as above, apply each `x = act(W @ x + b)`, and take the mean (continuous,
/// then clip to [−1, 1]) or the arg-max logit (discrete).
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// Observations → means or logits.
    pub net: Mlp,
    /// The log-std of a continuous policy (`[act_dim]`); empty for a discrete one.
    pub log_std: Vec<f32>,
    /// The action space.
    pub action: PolicyAction,
    /// Observation statistics used for normalisation.
    pub obs_norm: RunningNorm,
    /// Normalised observations are clamped to `±obs_clip`.
    pub obs_clip: f32,
}

/// Reused buffers for [`Policy::act_into`].
#[derive(Debug, Clone)]
pub struct PolicyScratch {
    normalized: Vec<f32>,
    mlp: MlpScratch,
}

const OBS_EPS: f64 = 1e-8;

impl Policy {
    /// A fresh policy: hidden layers with `activation`, orthogonal init (gain √2 for hidden
    /// layers, 0.01 for the output, as the common PPO references do), log-std 0.
    pub fn new<R: Rng + ?Sized>(
        obs_dim: usize,
        action: PolicyAction,
        hidden: &[usize],
        activation: Activation,
        rng: &mut R,
    ) -> Self {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(action.head_dim());
        let mut acts = vec![activation; hidden.len()];
        acts.push(Activation::Identity);
        let mut net = Mlp::new(&sizes, &acts);
        let layers = net.num_layers();
        for l in 0..layers {
            let gain = if l + 1 == layers { 0.01 } else { 2f32.sqrt() };
            net.init_layer(l, Init::Orthogonal { gain }, rng);
        }
        let log_std = match action {
            PolicyAction::Continuous { act_dim } => vec![0.0; act_dim],
            PolicyAction::Discrete { .. } => Vec::new(),
        };
        Self {
            net,
            log_std,
            action,
            obs_norm: RunningNorm::new(obs_dim).with_epsilon(OBS_EPS),
            obs_clip: 10.0,
        }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.net.input_dim()
    }

    /// Buffers for batches of up to `max_batch` observations.
    pub fn scratch(&self, max_batch: usize) -> PolicyScratch {
        PolicyScratch {
            normalized: vec![0.0; max_batch * self.obs_dim()],
            mlp: self.net.scratch(max_batch),
        }
    }

    /// Normalises a batch of observations into `out` (same shape).
    pub fn normalize_into(&self, obs: &[f32], out: &mut [f32]) {
        self.obs_norm.normalize_into(obs, out, self.obs_clip);
    }

    /// Chooses an action for each observation of `obs` (`[batch][obs_dim]`): sampled with
    /// `rng`, or the mode (mean / arg-max) when `rng` is `None`. Writes actions
    /// (`[batch][wire_dim]`) and their log-probabilities (`[batch]`). No allocation.
    ///
    /// # Panics
    /// If the lengths disagree or the batch exceeds the scratch's.
    pub fn act_into<R: Rng + ?Sized>(
        &self,
        obs: &[f32],
        scratch: &mut PolicyScratch,
        rng: Option<&mut R>,
        actions: &mut [f32],
        log_prob: &mut [f32],
    ) {
        let batch = log_prob.len();
        let x = &mut scratch.normalized[..batch * self.obs_dim()];
        self.normalize_into(obs, x);
        let out = self.net.forward(x, batch, &mut scratch.mlp);
        match self.action {
            PolicyAction::Continuous { act_dim } => {
                let head = DiagGaussian::new(act_dim);
                match rng {
                    Some(rng) => head.sample_into(out, &self.log_std, rng, actions),
                    None => actions.copy_from_slice(out),
                }
                head.log_prob_into(out, &self.log_std, actions, log_prob);
            }
            PolicyAction::Discrete { n } => {
                let head = Categorical::new(n);
                match rng {
                    Some(rng) => head.sample_into(out, rng, actions),
                    None => {
                        for (row, a) in out.chunks_exact(n).zip(actions.iter_mut()) {
                            let best = (0..n).fold(0, |b, k| if row[k] > row[b] { k } else { b });
                            *a = best as f32;
                        }
                    }
                }
                head.log_prob_into(out, actions, log_prob);
            }
        }
    }

    /// Stores the policy in `file` (see the type's docs for names).
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if `file` already holds one of the names.
    pub fn write_to(&self, file: &mut TensorFile) -> Result<(), TensorFileError> {
        let d = self.obs_dim();
        file.insert_mlp("", &self.net)?;
        if !self.log_std.is_empty() {
            file.insert("log_std", vec![self.log_std.len()], self.log_std.clone())?;
        }
        let (mut mean, mut var) = (vec![0.0; d], vec![0.0; d]);
        self.obs_norm.mean_var_into(&mut mean, &mut var);
        file.insert("obs_mean", vec![d], mean)?;
        file.insert("obs_var", vec![d], var)?;
        file.set_metadata("llpm.kind", "policy");
        file.set_metadata("llpm.action", &self.action.to_text());
        file.set_metadata("llpm.obs_clip", &format!("{:e}", self.obs_clip));
        file.set_metadata("llpm.obs_eps", &format!("{OBS_EPS:e}"));
        file.set_metadata("llpm.obs_count", &self.obs_norm.count().to_string());
        // The exact f64 statistics, so that a policy read back (by an actor process, or
        // from a checkpoint) normalises bit for bit as the learner's does.
        file.set_metadata("llpm.obs_mean_f64", &join_f64(self.obs_norm.mean()));
        file.set_metadata("llpm.obs_m2_f64", &join_f64(self.obs_norm.m2()));
        Ok(())
    }

    /// Reads a policy written by [`Policy::write_to`].
    ///
    /// # Errors
    /// A [`TensorFileError`] naming the file and the tensor or metadata key at fault, for
    /// a missing entry, a wrong shape, or a network that does not fit the action space.
    pub fn read_from(file: &TensorFile) -> Result<Self, TensorFileError> {
        let bad = |key: &str, reason: String| TensorFileError::Metadata {
            source_name: file.source_name().to_string(),
            key: key.to_string(),
            reason,
        };
        let text = |key: &str| {
            file.metadata(key)
                .ok_or_else(|| bad(key, "missing (is this an llpm policy file?)".into()))
        };
        if text("llpm.kind")? != "policy" {
            return Err(bad("llpm.kind", "expected `policy`".into()));
        }
        let action_text = text("llpm.action")?;
        let action = PolicyAction::from_text(action_text).ok_or_else(|| {
            bad(
                "llpm.action",
                format!("`{action_text}`, expected `continuous:N` or `discrete:N`"),
            )
        })?;
        let number = |key: &str| -> Result<f64, TensorFileError> {
            text(key)?
                .parse()
                .map_err(|_| bad(key, "not a number".into()))
        };
        let obs_clip = number("llpm.obs_clip")? as f32;
        let obs_eps = number("llpm.obs_eps")?;
        let count = number("llpm.obs_count")? as u64;
        let net = file.mlp("")?;
        if net.output_dim() != action.head_dim() {
            return Err(bad(
                "llpm.action",
                format!(
                    "{action_text} needs {} network outputs, the network has {}",
                    action.head_dim(),
                    net.output_dim()
                ),
            ));
        }
        let d = net.input_dim();
        let log_std = match action {
            PolicyAction::Continuous { act_dim } => {
                file.tensor_with_shape("log_std", &[act_dim])?.to_vec()
            }
            PolicyAction::Discrete { .. } => Vec::new(),
        };
        let mean = file.tensor_with_shape("obs_mean", &[d])?;
        let var = file.tensor_with_shape("obs_var", &[d])?;
        let exact = |key: &str| -> Result<Option<Vec<f64>>, TensorFileError> {
            let Some(text) = file.metadata(key) else {
                return Ok(None);
            };
            let values = text
                .split(',')
                .map(str::parse::<f64>)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|_| bad(key, "expected comma-separated numbers".into()))?;
            if values.len() != d {
                return Err(bad(key, format!("{} values, expected {d}", values.len())));
            }
            Ok(Some(values))
        };
        let obs_norm = match (exact("llpm.obs_mean_f64")?, exact("llpm.obs_m2_f64")?) {
            (Some(mean), Some(m2)) => RunningNorm::from_parts(count, mean, m2),
            _ => RunningNorm::from_mean_var(count, mean, var),
        };
        Ok(Self {
            net,
            log_std,
            action,
            obs_norm: obs_norm.with_epsilon(obs_eps),
            obs_clip,
        })
    }

    /// Saves the policy atomically to `path`, with extra metadata entries (e.g. `llpm.env`).
    ///
    /// # Errors
    /// As [`TensorFile::save`].
    pub fn save(
        &self,
        path: impl AsRef<Path>,
        metadata: &[(&str, &str)],
    ) -> Result<(), TensorFileError> {
        let mut file = TensorFile::new();
        self.write_to(&mut file)?;
        for (k, v) in metadata {
            file.set_metadata(k, v);
        }
        file.save(path)
    }

    /// Loads a policy file, returning the policy and the file (for its metadata).
    ///
    /// # Errors
    /// As [`TensorFile::open`] and [`Policy::read_from`].
    pub fn load(path: impl AsRef<Path>) -> Result<(Self, TensorFile), TensorFileError> {
        let file = TensorFile::open(path)?;
        let policy = Self::read_from(&file)?;
        Ok((policy, file))
    }
}

/// Numbers joined by commas, each printed so that it parses back to the same `f64`.
fn join_f64(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn policies() -> Vec<Policy> {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut cont = Policy::new(
            4,
            PolicyAction::Continuous { act_dim: 2 },
            &[16, 16],
            Activation::Tanh,
            &mut rng,
        );
        cont.log_std = vec![-0.5, 0.25];
        cont.obs_norm
            .update(&[1.0, 2.0, 3.0, 4.0, -1.0, 0.0, 1.0, 9.0]);
        let disc = Policy::new(
            6,
            PolicyAction::Discrete { n: 3 },
            &[8],
            Activation::Relu,
            &mut rng,
        );
        vec![cont, disc]
    }

    #[test]
    fn save_then_load_is_bit_exact_and_acts_the_same() {
        let dir = tempfile::tempdir().unwrap();
        for (i, policy) in policies().into_iter().enumerate() {
            let path = dir.path().join(format!("p{i}.safetensors"));
            policy.save(&path, &[("llpm.env", "test")]).unwrap();
            let (back, file) = Policy::load(&path).unwrap();
            assert_eq!(back.net, policy.net);
            assert_eq!(back.log_std, policy.log_std);
            assert_eq!(file.metadata("llpm.env"), Some("test"));
            let d = policy.obs_dim();
            let obs: Vec<f32> = (0..3 * d).map(|k| (k as f32 * 0.7).cos() * 3.0).collect();
            let w = policy.action.wire_dim();
            let (mut a1, mut a2) = (vec![0.0; 3 * w], vec![0.0; 3 * w]);
            let (mut l1, mut l2) = (vec![0.0; 3], vec![0.0; 3]);
            let none: Option<&mut ChaCha8Rng> = None;
            policy.act_into(&obs, &mut policy.scratch(3), none, &mut a1, &mut l1);
            let none: Option<&mut ChaCha8Rng> = None;
            back.act_into(&obs, &mut back.scratch(3), none, &mut a2, &mut l2);
            assert_eq!(a1, a2);
            // The normaliser travels exactly (f64 metadata), so the log-probabilities match
            // bit for bit, not just closely.
            assert_eq!(back.obs_norm.count(), policy.obs_norm.count());
            assert_eq!(back.obs_norm.mean(), policy.obs_norm.mean());
            assert_eq!(back.obs_norm.m2(), policy.obs_norm.m2());
            assert_eq!(l1, l2);
        }
    }

    #[test]
    fn a_file_without_the_exact_statistics_falls_back_to_the_f32_tensors() {
        let policy = &policies()[0];
        let mut file = TensorFile::new();
        policy.write_to(&mut file).unwrap();
        let mut plain = TensorFile::new();
        for name in file.names() {
            let t = file.tensor(name).unwrap();
            plain.insert(name, t.shape.clone(), t.data.clone()).unwrap();
        }
        for (k, v) in file.metadata_map() {
            if !k.ends_with("_f64") {
                plain.set_metadata(k, v);
            }
        }
        let back = Policy::read_from(&plain).unwrap();
        assert_eq!(back.obs_norm.count(), policy.obs_norm.count());
        for (a, b) in back.obs_norm.mean().iter().zip(policy.obs_norm.mean()) {
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
        file.set_metadata("llpm.obs_m2_f64", "1,2");
        let err = Policy::read_from(&file).unwrap_err().to_string();
        assert!(
            err.contains("llpm.obs_m2_f64") && err.contains("expected 4"),
            "{err}"
        );
    }

    #[test]
    fn a_non_policy_file_is_a_named_error() {
        let mut file = TensorFile::new();
        file.set_metadata("llpm.kind", "proxy");
        let err = Policy::read_from(&file).unwrap_err().to_string();
        assert!(err.contains("llpm.kind"), "{err}");
        let mut file = TensorFile::new();
        policies()[1].write_to(&mut file).unwrap();
        file.set_metadata("llpm.action", "discrete:4");
        let err = Policy::read_from(&file).unwrap_err().to_string();
        assert!(err.contains("needs 4 network outputs"), "{err}");
    }

    #[test]
    fn sampled_discrete_actions_are_valid_indices() {
        let policy = &policies()[1];
        let obs = vec![0.5f32; 6 * 50];
        let (mut a, mut l) = (vec![0.0; 50], vec![0.0; 50]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        policy.act_into(
            &obs,
            &mut policy.scratch(50),
            Some(&mut rng),
            &mut a,
            &mut l,
        );
        assert!(a.iter().all(|&x| x == 0.0 || x == 1.0 || x == 2.0));
        assert!(l.iter().all(|&x| x <= 0.0 && x > -5.0));
    }
}
