//! Checkpoints: the complete training state of a [`Ppo`] learner, optionally of a GAIfO
//! [`Discriminator`], and the caller's JSON metadata, in one safetensors file, so that a run
//! resumes bit-exactly: [`save_checkpoint`] then [`load_checkpoint`] gives a learner whose
//! next updates are those the saved one would have made, to the bit.
//!
//! # File format
//! One safetensors file ([`TensorFile`]), written atomically: to a temporary file in the same
//! directory, fsynced, then renamed over the final name, so that the final name holds the old
//! checkpoint or the new one, never a partial one. f32 state is stored as tensors (all 1-D,
//! but `ppo.obs_clip`, a scalar):
//!
//! | tensor | values |
//! |---|---|
//! | `ppo.actor.params` | actor network ([`llpm_nn::Mlp::params`] layout) |
//! | `ppo.log_std` | log-std of a continuous policy (empty for a discrete one) |
//! | `ppo.obs_clip` | clip of the normalised observations |
//! | `ppo.critic.params` | value network |
//! | `ppo.adam_actor.m`, `ppo.adam_actor.v` | Adam moments of the actor network |
//! | `ppo.adam_log_std.m`, `ppo.adam_log_std.v` | Adam moments of the log-std |
//! | `ppo.adam_critic.m`, `ppo.adam_critic.v` | Adam moments of the critic |
//! | `disc.params`, `disc.obs_mean`, `disc.obs_inv_std`, `disc.adam.m`, `disc.adam.v` | the discriminator, if saved ([`Discriminator::write_state`]) |
//!
//! Integers, the RNG positions and the f64 observation statistics are metadata strings (f64
//! values as the 16 hexadecimal digits of their bits, so they come back exact):
//! `llpm.kind = "checkpoint"`, `llpm.checkpoint.version`, `llpm.checkpoint.meta` (the
//! caller's JSON), `llpm.checkpoint.discriminator` (`true`/`false`),
//! `llpm.checkpoint.sha256` (over every tensor and every other metadata entry, so that
//! corruption is detected), `ppo.obs_dim`, `ppo.action` (`continuous:N` / `discrete:N`),
//! `ppo.hidden`, `ppo.config` (JSON, for reference), `ppo.updates`,
//! `ppo.adam_{actor,log_std,critic}.t`, `ppo.rng.{seed,stream,word_pos}`,
//! `ppo.obs_norm.{count,mean,m2,epsilon}`, and with a discriminator its `disc.*` entries
//! and `disc.config` (JSON, for reference).
//!
//! Not stored: the hyperparameters (the caller passes them again, so they may be changed on
//! resume, at the price of exactness), the learning rates set in the optimisers (each update
//! sets them from the config) and the expert data (passed again to restore a
//! discriminator).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use llpm_nn::{Adam, PolicyAction, RunningNorm, TensorFile, TensorFileError};
use llpm_proxy::{Discriminator, ExpertDataset, GaifoConfig, ProxyError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use crate::config::PpoConfig;
use crate::ppo::{Ppo, PpoState};

/// Version of the checkpoint layout; bump it whenever the layout changes.
pub const CHECKPOINT_VERSION: u32 = 1;

const KIND_KEY: &str = "llpm.kind";
const KIND: &str = "checkpoint";
const VERSION_KEY: &str = "llpm.checkpoint.version";
const META_KEY: &str = "llpm.checkpoint.meta";
const HAS_DISC_KEY: &str = "llpm.checkpoint.discriminator";
const CHECKSUM_KEY: &str = "llpm.checkpoint.sha256";
const DISC_PREFIX: &str = "disc.";

/// The three optimisers of a [`PpoState`], with their names in the file.
const ADAMS: [&str; 3] = ["adam_actor", "adam_log_std", "adam_critic"];

/// A checkpoint could not be written or read; every message names the checkpoint file and
/// the tensor or metadata entry at fault.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Creating, writing, syncing, renaming or reading a file failed.
    #[error("checkpoint {}: {action} {}: {source}", path.display(), file.display())]
    Io {
        /// The checkpoint.
        path: PathBuf,
        /// The file the operation was about (the checkpoint or its temporary file).
        file: PathBuf,
        /// What was being done (`"reading"`, `"creating temporary file"`, ...).
        action: &'static str,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid safetensors file (truncated, garbage, non-f32 tensors).
    #[error("checkpoint {}: {reason}", path.display())]
    Format {
        /// The checkpoint.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file's contents do not match the checksum stored in it.
    #[error("checkpoint {}: corrupted: the contents do not match the stored checksum", path.display())]
    Checksum {
        /// The checkpoint.
        path: PathBuf,
    },
    /// A tensor is missing.
    #[error("checkpoint {}: tensor `{name}` is missing", path.display())]
    MissingTensor {
        /// The checkpoint.
        path: PathBuf,
        /// The tensor.
        name: String,
    },
    /// A tensor has the wrong shape for the learner being restored.
    #[error("checkpoint {}: tensor `{name}` has shape {got:?}, expected {expected:?}", path.display())]
    TensorShape {
        /// The checkpoint.
        path: PathBuf,
        /// The tensor.
        name: String,
        /// Its shape in the file.
        got: Vec<usize>,
        /// The shape the learner needs.
        expected: Vec<usize>,
    },
    /// A metadata entry is missing or malformed.
    #[error("checkpoint {}: metadata `{key}`: {reason}", path.display())]
    Metadata {
        /// The checkpoint.
        path: PathBuf,
        /// The metadata key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The checkpoint was written for another shape of learner than the one asked for.
    #[error(
        "checkpoint {}: `{key}` is {found} in the checkpoint, but {expected} was asked for",
        path.display()
    )]
    Mismatch {
        /// The checkpoint.
        path: PathBuf,
        /// The metadata key describing the shape (`ppo.obs_dim`, `ppo.hidden`, ...).
        key: String,
        /// The value in the checkpoint.
        found: String,
        /// The value asked for.
        expected: String,
    },
    /// A discriminator was asked for, but the checkpoint holds none.
    #[error("checkpoint {}: holds no discriminator state, but one was asked for", path.display())]
    NoDiscriminator {
        /// The checkpoint.
        path: PathBuf,
    },
    /// The caller's metadata is not valid JSON.
    #[error("checkpoint {}: the metadata is not valid JSON: {reason}", path.display())]
    MetaJson {
        /// The checkpoint.
        path: PathBuf,
        /// What the JSON parser reported.
        reason: String,
    },
}

/// What to restore a discriminator with: the expert data (not stored in checkpoints) and
/// the GAIfO configuration.
#[derive(Debug, Clone)]
pub struct DiscriminatorSpec<'a> {
    /// The expert transitions the discriminator was trained on.
    pub dataset: &'a ExpertDataset,
    /// The GAIfO hyperparameters (its hidden widths must be those of the checkpoint).
    pub config: GaifoConfig,
}

/// A loaded checkpoint.
#[derive(Debug)]
pub struct Checkpoint {
    /// The learner, in the state it was saved in.
    pub ppo: Ppo,
    /// The discriminator, if one was asked for.
    pub disc: Option<Discriminator>,
    /// The caller's JSON metadata, as given to [`save_checkpoint`].
    pub meta_json: String,
}

/// Saves the training state of `ppo` (and of `disc`, if given) with the caller's
/// `meta_json` (iteration, env steps, run id, ...) to `path`, atomically: a failure leaves
/// any checkpoint already at `path` as it was. The directory must exist.
///
/// # Errors
/// [`CheckpointError::MetaJson`] if `meta_json` is not valid JSON (nothing is written),
/// [`CheckpointError::Io`] naming the file and the step that failed.
pub fn save_checkpoint(
    path: &Path,
    ppo: &Ppo,
    disc: Option<&Discriminator>,
    meta_json: &str,
) -> Result<(), CheckpointError> {
    if let Err(e) = serde_json::from_str::<serde_json::Value>(meta_json) {
        return Err(CheckpointError::MetaJson {
            path: path.to_path_buf(),
            reason: e.to_string(),
        });
    }
    let file = checkpoint_file(path, ppo, disc, meta_json)?;
    file.save(path).map_err(|e| file_error(path, e))
}

/// Loads the checkpoint at `path` into a learner for `obs_dim` observations, `action` and
/// `config` (whose hidden widths must be the checkpoint's), and, if `disc` is given, a
/// discriminator on its expert data and config. A discriminator in the file is ignored
/// when `disc` is `None`.
///
/// # Errors
/// A [`CheckpointError`] naming the file and the entry at fault: unreadable, truncated or
/// corrupted file, another kind of file, a learner of other shapes than asked for, a
/// missing or misshapen tensor, or a discriminator asked for but absent.
pub fn load_checkpoint(
    path: &Path,
    obs_dim: usize,
    action: PolicyAction,
    config: PpoConfig,
    disc: Option<DiscriminatorSpec<'_>>,
) -> Result<Checkpoint, CheckpointError> {
    let file = TensorFile::open(path).map_err(|e| file_error(path, e))?;
    let r = Reader { file: &file, path };
    if r.text(KIND_KEY)? != KIND {
        return Err(r.bad(
            KIND_KEY,
            format!("expected `{KIND}` (is this a checkpoint?)"),
        ));
    }
    let version: u32 = r.number(VERSION_KEY)?;
    if version != CHECKPOINT_VERSION {
        return Err(r.bad(
            VERSION_KEY,
            format!("version {version}, this build reads version {CHECKPOINT_VERSION}"),
        ));
    }
    if r.text(CHECKSUM_KEY)? != checksum(&file) {
        return Err(CheckpointError::Checksum {
            path: path.to_path_buf(),
        });
    }
    r.expect("ppo.obs_dim", obs_dim.to_string())?;
    r.expect("ppo.action", action_text(action))?;
    r.expect("ppo.hidden", format!("{:?}", config.hidden))?;
    let mut ppo = Ppo::new(obs_dim, action, config, 0);
    let state = read_ppo_state(&r, ppo.state())?;
    ppo.set_state(state);
    let disc = match disc {
        None => None,
        Some(spec) => {
            if r.text(HAS_DISC_KEY)? != "true" {
                return Err(CheckpointError::NoDiscriminator {
                    path: path.to_path_buf(),
                });
            }
            let mut d = Discriminator::new(spec.dataset, spec.config, 0);
            d.read_state(&file, DISC_PREFIX)
                .map_err(|e| proxy_error(path, e))?;
            Some(d)
        }
    };
    Ok(Checkpoint {
        ppo,
        disc,
        meta_json: r.text(META_KEY)?.to_string(),
    })
}

/// The checkpoint's contents, sealed with their checksum; `path` names it in errors.
fn checkpoint_file(
    path: &Path,
    ppo: &Ppo,
    disc: Option<&Discriminator>,
    meta_json: &str,
) -> Result<TensorFile, CheckpointError> {
    let fe = |e: TensorFileError| file_error(path, e);
    let s = ppo.state();
    let mut file = TensorFile::new();
    let mut vector = |name: &str, data: &[f32]| -> Result<(), CheckpointError> {
        file.insert(name, vec![data.len()], data.to_vec())
            .map_err(fe)
    };
    vector("ppo.actor.params", s.policy.net.params())?;
    vector("ppo.log_std", &s.policy.log_std)?;
    vector("ppo.critic.params", s.critic.params())?;
    for (name, adam) in ADAMS.iter().zip(adams(&s)) {
        vector(&format!("ppo.{name}.m"), adam.first_moment())?;
        vector(&format!("ppo.{name}.v"), adam.second_moment())?;
    }
    file.insert("ppo.obs_clip", vec![], vec![s.policy.obs_clip])
        .map_err(fe)?;

    let json = |what: &str, value: Result<String, serde_json::Error>| {
        value.map_err(|e| CheckpointError::Format {
            path: path.to_path_buf(),
            reason: format!("serialising {what}: {e}"),
        })
    };
    file.set_metadata(KIND_KEY, KIND);
    file.set_metadata(VERSION_KEY, &CHECKPOINT_VERSION.to_string());
    file.set_metadata(META_KEY, meta_json);
    file.set_metadata("ppo.obs_dim", &s.policy.obs_dim().to_string());
    file.set_metadata("ppo.action", &action_text(s.policy.action));
    file.set_metadata("ppo.hidden", &format!("{:?}", ppo.config.hidden));
    file.set_metadata(
        "ppo.config",
        &json("the PPO config", serde_json::to_string(&ppo.config))?,
    );
    file.set_metadata("ppo.updates", &s.updates.to_string());
    for (name, adam) in ADAMS.iter().zip(adams(&s)) {
        file.set_metadata(&format!("ppo.{name}.t"), &adam.steps().to_string());
    }
    write_rng(&mut file, "ppo.rng", &s.rng);
    let norm = &s.policy.obs_norm;
    file.set_metadata("ppo.obs_norm.count", &norm.count().to_string());
    file.set_metadata("ppo.obs_norm.mean", &f64s_text(norm.mean()));
    file.set_metadata("ppo.obs_norm.m2", &f64s_text(norm.m2()));
    file.set_metadata("ppo.obs_norm.epsilon", &f64s_text(&[norm.epsilon()]));

    file.set_metadata(HAS_DISC_KEY, if disc.is_some() { "true" } else { "false" });
    if let Some(d) = disc {
        d.write_state(&mut file, DISC_PREFIX)
            .map_err(|e| proxy_error(path, e))?;
        file.set_metadata(
            "disc.config",
            &json("the GAIfO config", serde_json::to_string(d.config()))?,
        );
    }
    seal(&mut file);
    Ok(file)
}

/// Sets the checksum entry of `file` to the checksum of its other contents.
fn seal(file: &mut TensorFile) {
    let sum = checksum(file);
    file.set_metadata(CHECKSUM_KEY, &sum);
}

/// SHA-256, in hex, of every tensor (name, shape, values) and every metadata entry but the
/// checksum itself, in name order.
fn checksum(file: &TensorFile) -> String {
    let mut h = Sha256::new();
    let mut put = |bytes: &[u8]| {
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    for name in file.names() {
        put(name.as_bytes());
        if let Ok(t) = file.tensor(name) {
            let shape: Vec<u8> = t
                .shape
                .iter()
                .flat_map(|&n| (n as u64).to_le_bytes())
                .collect();
            put(&shape);
            let data: Vec<u8> = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
            put(&data);
        }
    }
    for (key, value) in file.metadata_map() {
        if key != CHECKSUM_KEY {
            put(key.as_bytes());
            put(value.as_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The three optimisers of `s`, in the order of [`ADAMS`].
fn adams(s: &PpoState) -> [&Adam; 3] {
    [&s.adam_actor, &s.adam_log_std, &s.adam_critic]
}

/// `template` (a fresh learner's state, giving the shapes) with every part read from `r`.
fn read_ppo_state(r: &Reader<'_>, template: PpoState) -> Result<PpoState, CheckpointError> {
    let mut s = template;
    let vector = |name: &str, len: usize| r.tensor(name, &[len]).map(<[f32]>::to_vec);
    let n_actor = s.policy.net.num_params();
    s.policy
        .net
        .set_params(&vector("ppo.actor.params", n_actor)?);
    s.policy.log_std = vector("ppo.log_std", s.policy.log_std.len())?;
    s.policy.obs_clip = match r.tensor("ppo.obs_clip", &[])? {
        [clip] => *clip,
        _ => return Err(r.shape_error("ppo.obs_clip", &[])),
    };
    let n_critic = s.critic.num_params();
    s.critic.set_params(&vector("ppo.critic.params", n_critic)?);
    for (name, adam) in
        ADAMS
            .iter()
            .zip([&mut s.adam_actor, &mut s.adam_log_std, &mut s.adam_critic])
    {
        let n = adam.first_moment().len();
        let m = vector(&format!("ppo.{name}.m"), n)?;
        let v = vector(&format!("ppo.{name}.v"), n)?;
        let t = r.number(&format!("ppo.{name}.t"))?;
        *adam = Adam::from_state(adam.config().clone(), t, m, v);
    }
    s.rng = r.rng("ppo.rng")?;
    s.updates = r.number("ppo.updates")?;
    let d = s.policy.obs_dim();
    let count = r.number("ppo.obs_norm.count")?;
    let mean = r.f64s("ppo.obs_norm.mean", d)?;
    let m2 = r.f64s("ppo.obs_norm.m2", d)?;
    let epsilon = r.f64s("ppo.obs_norm.epsilon", 1)?;
    s.policy.obs_norm = RunningNorm::from_parts(count, mean, m2).with_epsilon(epsilon[0]);
    Ok(s)
}

/// Reads the entries of a checkpoint file, with errors naming it.
struct Reader<'a> {
    file: &'a TensorFile,
    path: &'a Path,
}

impl Reader<'_> {
    fn bad(&self, key: &str, reason: String) -> CheckpointError {
        CheckpointError::Metadata {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            reason,
        }
    }

    fn shape_error(&self, name: &str, expected: &[usize]) -> CheckpointError {
        CheckpointError::TensorShape {
            path: self.path.to_path_buf(),
            name: name.to_string(),
            got: self
                .file
                .tensor(name)
                .map(|t| t.shape.clone())
                .unwrap_or_default(),
            expected: expected.to_vec(),
        }
    }

    /// The values of tensor `name`, checked to have `shape`.
    fn tensor(&self, name: &str, shape: &[usize]) -> Result<&[f32], CheckpointError> {
        let t = self
            .file
            .tensor(name)
            .map_err(|_| CheckpointError::MissingTensor {
                path: self.path.to_path_buf(),
                name: name.to_string(),
            })?;
        if t.shape != shape {
            return Err(self.shape_error(name, shape));
        }
        Ok(&t.data)
    }

    fn text(&self, key: &str) -> Result<&str, CheckpointError> {
        self.file
            .metadata(key)
            .ok_or_else(|| self.bad(key, "missing".into()))
    }

    fn number<T: FromStr>(&self, key: &str) -> Result<T, CheckpointError> {
        let text = self.text(key)?;
        text.parse()
            .map_err(|_| self.bad(key, format!("`{text}` is not a valid number")))
    }

    /// Checks that `key` holds `expected`, describing the learner's shape.
    fn expect(&self, key: &str, expected: String) -> Result<(), CheckpointError> {
        let found = self.text(key)?;
        if found == expected {
            return Ok(());
        }
        Err(CheckpointError::Mismatch {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            found: found.to_string(),
            expected,
        })
    }

    /// `len` f64 values written by [`f64s_text`].
    fn f64s(&self, key: &str, len: usize) -> Result<Vec<f64>, CheckpointError> {
        let text = self.text(key)?;
        let values = text
            .split_whitespace()
            .map(|w| u64::from_str_radix(w, 16).map(f64::from_bits))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| self.bad(key, "expected hexadecimal f64 bit patterns".into()))?;
        if values.len() != len {
            return Err(self.bad(key, format!("{} values, expected {len}", values.len())));
        }
        Ok(values)
    }

    /// The RNG written by [`write_rng`] under `prefix`.
    fn rng(&self, prefix: &str) -> Result<ChaCha8Rng, CheckpointError> {
        let seed_key = format!("{prefix}.seed");
        let text = self.text(&seed_key)?;
        let mut seed = [0u8; 32];
        let valid = text.len() == 64
            && text.is_ascii()
            && seed.iter_mut().enumerate().all(|(i, b)| {
                u8::from_str_radix(&text[2 * i..2 * i + 2], 16)
                    .map(|v| *b = v)
                    .is_ok()
            });
        if !valid {
            return Err(self.bad(&seed_key, "expected 64 hexadecimal digits".into()));
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.number(&format!("{prefix}.stream"))?);
        rng.set_word_pos(self.number(&format!("{prefix}.word_pos"))?);
        Ok(rng)
    }
}

/// Stores the exact position of `rng`: seed (hex), stream and word position.
fn write_rng(file: &mut TensorFile, prefix: &str, rng: &ChaCha8Rng) {
    let seed: String = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
    file.set_metadata(&format!("{prefix}.seed"), &seed);
    file.set_metadata(&format!("{prefix}.stream"), &rng.get_stream().to_string());
    file.set_metadata(
        &format!("{prefix}.word_pos"),
        &rng.get_word_pos().to_string(),
    );
}

/// f64 values as the space-separated hex of their bits (exact, unlike decimal via JSON).
fn f64s_text(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{:016x}", v.to_bits()))
        .collect::<Vec<_>>()
        .join(" ")
}

fn action_text(action: PolicyAction) -> String {
    match action {
        PolicyAction::Continuous { act_dim } => format!("continuous:{act_dim}"),
        PolicyAction::Discrete { n } => format!("discrete:{n}"),
    }
}

/// A [`TensorFileError`] about the checkpoint at `path`.
fn file_error(path: &Path, e: TensorFileError) -> CheckpointError {
    let path = path.to_path_buf();
    match e {
        TensorFileError::Io {
            path: file,
            action,
            source,
        } => CheckpointError::Io {
            path,
            file,
            action,
            source,
        },
        TensorFileError::Format { len, reason, .. } => CheckpointError::Format {
            path,
            reason: format!("not a valid safetensors file ({len} bytes): {reason}"),
        },
        TensorFileError::MissingTensor { name, .. } => {
            CheckpointError::MissingTensor { path, name }
        }
        TensorFileError::Shape {
            name,
            got,
            expected,
            ..
        } => CheckpointError::TensorShape {
            path,
            name,
            got,
            expected,
        },
        TensorFileError::Metadata { key, reason, .. } => {
            CheckpointError::Metadata { path, key, reason }
        }
        TensorFileError::Dtype {
            name,
            got,
            expected,
            ..
        } => CheckpointError::Format {
            path,
            reason: format!("tensor `{name}` has dtype {got}, expected {expected}"),
        },
        TensorFileError::Duplicate { name, .. } => CheckpointError::Format {
            path,
            reason: format!("`{name}` is given twice"),
        },
    }
}

/// A [`ProxyError`] from the discriminator's part of the checkpoint at `path`.
fn proxy_error(path: &Path, e: ProxyError) -> CheckpointError {
    match e {
        ProxyError::File(e) => file_error(path, e),
        ProxyError::Metadata { key, reason, .. } => CheckpointError::Metadata {
            path: path.to_path_buf(),
            key,
            reason,
        },
        other => CheckpointError::Format {
            path: path.to_path_buf(),
            reason: format!("discriminator: {other}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::UpdateStats;
    use llpm_proxy::GaifoStats;
    use llpm_transport::{
        RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout,
    };
    use rand::Rng;

    const OBS: usize = 3;
    const K: u64 = 5;
    const SAVE_AT: u64 = 2;
    const CONT: PolicyAction = PolicyAction::Continuous { act_dim: 2 };

    fn config() -> PpoConfig {
        PpoConfig {
            hidden: vec![16, 16],
            minibatch_size: 32,
            chunk_size: 16,
            epochs: 3,
            ent_coef: 0.01,
            log_std_init: -0.5,
            ..PpoConfig::default()
        }
    }

    /// A rollout of 16 steps × 4 envs, actions sampled from the learner's current policy,
    /// with some terminations and truncations; `k` seeds it.
    fn rollout(ppo: &Ppo, k: u64) -> (RolloutHeader, Vec<f32>) {
        let layout = RolloutLayout {
            steps: 16,
            envs: 4,
            obs_dim: OBS,
            act_dim: ppo.policy.action.wire_dim(),
        };
        let te = layout.steps * layout.envs;
        let mut body = vec![0.0; layout.body_len()];
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + k);
        let b = RolloutBatchMut::new(&mut body, &layout);
        for v in b.obs.iter_mut() {
            *v = rng.random_range(-2.0..2.0) + k as f32 * 0.1;
        }
        let mut scratch = ppo.policy.scratch(te);
        ppo.policy.act_into(
            &b.obs[..te * OBS],
            &mut scratch,
            Some(&mut rng),
            b.act,
            b.logp,
        );
        for i in 0..te {
            b.reward[i] = rng.random_range(-1.0..1.0);
            b.task_reward[i] = b.reward[i];
            if i % 7 == 3 {
                b.terminated[i] = 1.0;
            } else if i % 11 == 5 {
                b.truncated[i] = 1.0;
                for v in &mut b.final_obs[i * OBS..(i + 1) * OBS] {
                    *v = rng.random_range(-2.0..2.0);
                }
            }
        }
        (RolloutHeader::new(1, 0, k, layout), body)
    }

    /// GAIfO "learner transitions" of iteration `k`.
    fn transitions(k: u64) -> (Vec<f32>, Vec<f32>) {
        let s: Vec<f32> = (0..60 * OBS)
            .map(|i| ((i as u64 + 7 * k) as f32 * 0.37).sin())
            .collect();
        let next = s.iter().map(|x| x * 1.1 + 0.05).collect();
        (s, next)
    }

    fn expert() -> ExpertDataset {
        let obs: Vec<f32> = (0..40 * OBS).map(|i| (i as f32 * 0.61).cos()).collect();
        ExpertDataset::new(obs, OBS, vec![10; 4]).unwrap()
    }

    fn gaifo_config() -> GaifoConfig {
        GaifoConfig {
            hidden: vec![8, 8],
            updates_per_iteration: 3,
            batch_size: 16,
            ..GaifoConfig::default()
        }
    }

    /// PPO (and GAIfO) iterations `range` of `K`: two rollouts per update.
    fn iterate(
        ppo: &mut Ppo,
        mut disc: Option<&mut Discriminator>,
        range: std::ops::Range<u64>,
    ) -> Vec<(UpdateStats, Option<GaifoStats>)> {
        let expect = RolloutExpect {
            run_id: 1,
            obs_dim: OBS,
            act_dim: ppo.policy.action.wire_dim(),
        };
        range
            .map(|k| {
                let gaifo = disc.as_deref_mut().map(|d| {
                    let (s, n) = transitions(k);
                    d.update(&s, &n)
                });
                let raw = [rollout(ppo, 2 * k), rollout(ppo, 2 * k + 1)];
                let batches: Vec<RolloutBatch<'_>> = raw
                    .iter()
                    .map(|(h, b)| RolloutBatch::parse(*h, b, &expect).unwrap())
                    .collect();
                let stats = ppo.update(&batches, 0.0, k as f32 / K as f32);
                (stats, gaifo)
            })
            .collect()
    }

    /// Every stored bit of a learner (and discriminator): the checkpoint's bytes.
    fn state_bytes(ppo: &Ppo, disc: Option<&Discriminator>) -> Vec<u8> {
        checkpoint_file(Path::new("test"), ppo, disc, "{}")
            .unwrap()
            .to_bytes()
            .unwrap()
    }

    fn stats_bits(stats: &[(UpdateStats, Option<GaifoStats>)]) -> Vec<Vec<u64>> {
        stats
            .iter()
            .map(|(u, g)| {
                let mut bits: Vec<u64> = [
                    u.pg_loss,
                    u.v_loss,
                    u.entropy,
                    u.approx_kl,
                    u.clip_frac,
                    u.explained_var,
                    u.lr,
                ]
                .iter()
                .map(|v| v.to_bits() as u64)
                .collect();
                bits.extend([u.epochs as u64, u.samples as u64]);
                if let Some(g) = g {
                    bits.extend([g.loss, g.d_expert, g.d_learner].map(|v| v.to_bits() as u64));
                }
                bits
            })
            .collect()
    }

    fn params_bits(ppo: &Ppo) -> Vec<u32> {
        ppo.policy
            .net
            .params()
            .iter()
            .chain(&ppo.policy.log_std)
            .chain(ppo.critic.params())
            .map(|v| v.to_bits())
            .collect()
    }

    #[test]
    fn a_resumed_ppo_run_is_bit_identical_to_an_uninterrupted_one() {
        let dir = tempfile::tempdir().unwrap();
        for action in [CONT, PolicyAction::Discrete { n: 3 }] {
            let mut straight = Ppo::new(OBS, action, config(), 7);
            let all = iterate(&mut straight, None, 0..K);

            let mut first = Ppo::new(OBS, action, config(), 7);
            let head = iterate(&mut first, None, 0..SAVE_AT);
            assert_eq!(stats_bits(&head), stats_bits(&all[..SAVE_AT as usize]));
            let path = dir.path().join("latest.safetensors");
            let meta = r#"{"iteration": 2, "env_steps": 256, "run_id": 1, "batch_seq": [3, 4]}"#;
            save_checkpoint(&path, &first, None, meta).unwrap();

            let loaded = load_checkpoint(&path, OBS, action, config(), None).unwrap();
            assert_eq!(loaded.meta_json, meta);
            assert!(loaded.disc.is_none());
            let mut resumed = loaded.ppo;
            assert_eq!(resumed.updates(), SAVE_AT);
            assert_eq!(state_bytes(&resumed, None), state_bytes(&first, None));
            drop(first);
            let tail = iterate(&mut resumed, None, SAVE_AT..K);
            assert_eq!(stats_bits(&tail), stats_bits(&all[SAVE_AT as usize..]));
            assert_eq!(params_bits(&resumed), params_bits(&straight));
            assert_eq!(state_bytes(&resumed, None), state_bytes(&straight, None));

            // The comparison can fail: without the saved RNG the shuffles, and so the
            // parameters, differ.
            let mut reseeded = load_checkpoint(&path, OBS, action, config(), None)
                .unwrap()
                .ppo;
            let mut state = reseeded.state();
            state.rng = ChaCha8Rng::seed_from_u64(7);
            reseeded.set_state(state);
            iterate(&mut reseeded, None, SAVE_AT..K);
            assert_ne!(params_bits(&reseeded), params_bits(&straight));
        }
    }

    #[test]
    fn a_resumed_gaifo_run_is_bit_identical_to_an_uninterrupted_one() {
        let dir = tempfile::tempdir().unwrap();
        let data = expert();
        let spec = || DiscriminatorSpec {
            dataset: &data,
            config: gaifo_config(),
        };
        let mut ppo = Ppo::new(OBS, CONT, config(), 3);
        let mut disc = Discriminator::new(&data, gaifo_config(), 5);
        let all = iterate(&mut ppo, Some(&mut disc), 0..K);

        let mut ppo1 = Ppo::new(OBS, CONT, config(), 3);
        let mut disc1 = Discriminator::new(&data, gaifo_config(), 5);
        iterate(&mut ppo1, Some(&mut disc1), 0..SAVE_AT);
        let path = dir.path().join("ckpt.safetensors");
        save_checkpoint(&path, &ppo1, Some(&disc1), r#"{"iteration": 2}"#).unwrap();
        drop((ppo1, disc1));

        let loaded = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap();
        let (mut ppo2, mut disc2) = (loaded.ppo, loaded.disc.unwrap());
        let tail = iterate(&mut ppo2, Some(&mut disc2), SAVE_AT..K);
        assert_eq!(stats_bits(&tail), stats_bits(&all[SAVE_AT as usize..]));
        assert_eq!(disc2.reward(), disc.reward());
        assert_eq!(
            state_bytes(&ppo2, Some(&disc2)),
            state_bytes(&ppo, Some(&disc))
        );

        // Without the discriminator's RNG position the minibatches, and so the network,
        // differ: the comparison above can fail.
        let loaded = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap();
        let mut file = TensorFile::new();
        loaded.disc.unwrap().write_state(&mut file, "d.").unwrap();
        file.set_metadata("d.rng.word_pos", "0");
        let mut fresh = Discriminator::new(&data, gaifo_config(), 5);
        fresh.read_state(&file, "d.").unwrap();
        for k in SAVE_AT..K {
            let (s, n) = transitions(k);
            fresh.update(&s, &n);
        }
        assert_ne!(fresh.reward(), disc.reward());

        // A discriminator in the file is ignored when none is asked for; one asked for from
        // a checkpoint without one is an error.
        assert!(load_checkpoint(&path, OBS, CONT, config(), None)
            .unwrap()
            .disc
            .is_none());
        save_checkpoint(&path, &ppo2, None, "{}").unwrap();
        let err = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap_err();
        assert!(
            matches!(err, CheckpointError::NoDiscriminator { .. }),
            "{err}"
        );
    }

    /// A copy of the checkpoint at `path` with `edit` applied to its tensors (name, shape,
    /// data; `None` drops the tensor) and metadata, resealed so that the checksum passes.
    fn rewrite(
        path: &Path,
        out: &Path,
        edit: impl Fn(&str, &[usize], &[f32]) -> Option<(Vec<usize>, Vec<f32>)>,
        meta: &[(&str, &str)],
    ) {
        let src = TensorFile::open(path).unwrap();
        let mut file = TensorFile::new();
        for name in src.names() {
            let t = src.tensor(name).unwrap();
            if let Some((shape, data)) = edit(name, &t.shape, &t.data) {
                file.insert(name, shape, data).unwrap();
            }
        }
        for (k, v) in src.metadata_map() {
            file.set_metadata(k, v);
        }
        for (k, v) in meta {
            file.set_metadata(k, v);
        }
        seal(&mut file);
        file.save(out).unwrap();
    }

    fn keep(_: &str, shape: &[usize], data: &[f32]) -> Option<(Vec<usize>, Vec<f32>)> {
        Some((shape.to_vec(), data.to_vec()))
    }

    #[test]
    fn corrupted_truncated_and_misshapen_checkpoints_are_errors_naming_file_and_entry() {
        let dir = tempfile::tempdir().unwrap();
        let data = expert();
        let mut ppo = Ppo::new(OBS, CONT, config(), 1);
        let mut disc = Discriminator::new(&data, gaifo_config(), 2);
        iterate(&mut ppo, Some(&mut disc), 0..1);
        let good = dir.path().join("good.safetensors");
        save_checkpoint(&good, &ppo, Some(&disc), "{}").unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let bad = dir.path().join("bad.safetensors");
        let load = |disc_config: Option<GaifoConfig>| {
            let spec = disc_config.map(|config| DiscriminatorSpec {
                dataset: &data,
                config,
            });
            load_checkpoint(&bad, OBS, CONT, config(), spec)
        };
        let bad_name = bad.display().to_string();
        let check = |err: CheckpointError, needle: &str| {
            let msg = err.to_string();
            assert!(
                msg.contains(&format!("checkpoint {bad_name}")) && msg.contains(needle),
                "{needle}: {msg}"
            );
            err
        };

        // Truncated anywhere: a format error.
        for cut in [0, 7, 20, bytes.len() / 2, bytes.len() - 1] {
            std::fs::write(&bad, &bytes[..cut]).unwrap();
            let err = check(load(Some(gaifo_config())).unwrap_err(), "");
            assert!(matches!(err, CheckpointError::Format { .. }), "{err}");
        }
        // Any flipped byte, in the header or in the data: an error, never a panic.
        for pos in (0..bytes.len()).step_by(53).chain([bytes.len() - 1]) {
            let mut corrupt = bytes.clone();
            corrupt[pos] ^= 0xff;
            std::fs::write(&bad, &corrupt).unwrap();
            check(load(Some(gaifo_config())).unwrap_err(), "");
        }
        // A flipped value in the tensor data is caught by the checksum.
        let mut corrupt = bytes.clone();
        let last = corrupt.len() - 2;
        corrupt[last] ^= 0x01;
        std::fs::write(&bad, &corrupt).unwrap();
        let err = check(load(None).unwrap_err(), "checksum");
        assert!(matches!(err, CheckpointError::Checksum { .. }));

        // A misshapen tensor, with a valid checksum.
        rewrite(
            &good,
            &bad,
            |name, shape, data| {
                if name == "ppo.critic.params" {
                    Some((vec![data.len() - 1], data[1..].to_vec()))
                } else {
                    keep(name, shape, data)
                }
            },
            &[],
        );
        let n = ppo.critic.num_params();
        let err = check(
            load(None).unwrap_err(),
            &format!(
                "tensor `ppo.critic.params` has shape [{}], expected [{n}]",
                n - 1
            ),
        );
        assert!(matches!(err, CheckpointError::TensorShape { .. }));
        // A missing tensor, of the learner or of the discriminator.
        for missing in ["ppo.adam_critic.v", "disc.adam.m"] {
            rewrite(
                &good,
                &bad,
                |name, shape, data| (name != missing).then(|| keep(name, shape, data)).flatten(),
                &[],
            );
            check(
                load(Some(gaifo_config())).unwrap_err(),
                &format!("tensor `{missing}` is missing"),
            );
        }
        // Malformed metadata.
        for key in [
            "ppo.rng.word_pos",
            "ppo.obs_norm.mean",
            "ppo.adam_actor.t",
            "disc.rng.seed",
        ] {
            rewrite(&good, &bad, keep, &[(key, "x")]);
            let err = check(load(Some(gaifo_config())).unwrap_err(), &format!("`{key}`"));
            assert!(matches!(err, CheckpointError::Metadata { .. }), "{err}");
        }

        // A learner of another shape than the checkpoint's.
        std::fs::copy(&good, &bad).unwrap();
        let shapes = [
            (
                4,
                CONT,
                vec![16, 16],
                "`ppo.obs_dim` is 3 in the checkpoint, but 4",
            ),
            (
                OBS,
                PolicyAction::Discrete { n: 2 },
                vec![16, 16],
                "`ppo.action` is continuous:2 in the checkpoint, but discrete:2",
            ),
            (
                OBS,
                CONT,
                vec![16, 17],
                "`ppo.hidden` is [16, 16] in the checkpoint, but [16, 17]",
            ),
        ];
        for (obs_dim, action, hidden, needle) in shapes {
            let config = PpoConfig { hidden, ..config() };
            let err = load_checkpoint(&bad, obs_dim, action, config, None).unwrap_err();
            assert!(matches!(err, CheckpointError::Mismatch { .. }), "{err}");
            check(err, needle);
        }
        let err = load(Some(GaifoConfig {
            hidden: vec![8],
            ..gaifo_config()
        }))
        .unwrap_err();
        check(err, "`disc.hidden`");
        assert!(load(Some(gaifo_config())).is_ok());

        // Not a checkpoint, or no file at all.
        ppo.policy.save(&bad, &[]).unwrap();
        check(load(None).unwrap_err(), "`llpm.kind`");
        std::fs::remove_file(&bad).unwrap();
        let err = check(load(None).unwrap_err(), "reading");
        assert!(matches!(err, CheckpointError::Io { .. }));
    }

    #[test]
    fn a_failed_save_leaves_the_existing_checkpoint_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latest.safetensors");
        let mut ppo = Ppo::new(OBS, CONT, config(), 4);
        save_checkpoint(&path, &ppo, None, r#"{"iteration": 0}"#).unwrap();
        let original = std::fs::read(&path).unwrap();
        iterate(&mut ppo, None, 0..1);
        let intact = || {
            assert_eq!(std::fs::read(&path).unwrap(), original);
            let names: Vec<_> = std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with('.'))
                .collect();
            assert!(names.is_empty(), "temporary files left behind: {names:?}");
        };

        // Invalid metadata: nothing is written.
        let err = save_checkpoint(&path, &ppo, None, "{not json").unwrap_err();
        assert!(matches!(err, CheckpointError::MetaJson { .. }), "{err}");
        intact();

        // A missing directory: an I/O error naming the checkpoint, nothing created.
        let missing = dir.path().join("no/such/dir/latest.safetensors");
        let err = save_checkpoint(&missing, &ppo, None, "{}").unwrap_err();
        assert!(matches!(err, CheckpointError::Io { .. }), "{err}");
        assert!(
            err.to_string().contains(&missing.display().to_string()),
            "{err}"
        );
        assert!(!dir.path().join("no").exists());
        intact();

        // The rename fails (the final name is a directory): the temporary file is removed.
        let blocked = dir.path().join("blocked.safetensors");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("keep"), b"x").unwrap();
        let err = save_checkpoint(&blocked, &ppo, None, "{}").unwrap_err();
        assert!(err.to_string().contains("renaming"), "{err}");
        intact();

        // A read-only directory (only effective when not running as root).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let perms = |mode| {
                std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(mode)).unwrap()
            };
            perms(0o555);
            let probe = dir.path().join("probe");
            if std::fs::write(&probe, b"").is_ok() {
                std::fs::remove_file(&probe).unwrap();
                eprintln!("running as root: the read-only directory case is not checkable");
            } else {
                let err = save_checkpoint(&path, &ppo, None, "{}").unwrap_err();
                assert!(matches!(err, CheckpointError::Io { .. }), "{err}");
            }
            perms(0o755);
            intact();
        }

        // A save that crashed mid-way leaves only a temporary file, which loading ignores.
        let stale = dir.path().join(".latest.safetensors.tmp-1-0");
        std::fs::write(&stale, &original[..original.len() / 2]).unwrap();
        let back = load_checkpoint(&path, OBS, CONT, config(), None).unwrap();
        assert_eq!(back.meta_json, r#"{"iteration": 0}"#);
        assert_eq!(back.ppo.updates(), 0);
        std::fs::remove_file(&stale).unwrap();

        // And a successful save replaces the checkpoint.
        save_checkpoint(&path, &ppo, None, r#"{"iteration": 1}"#).unwrap();
        let back = load_checkpoint(&path, OBS, CONT, config(), None).unwrap();
        assert_eq!(back.ppo.updates(), 1);
        assert_eq!(state_bytes(&back.ppo, None), state_bytes(&ppo, None));
    }
}
