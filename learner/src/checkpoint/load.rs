//! [`load_checkpoint`]: a sealed file back into a learner (and a discriminator), checked
//! against the shapes asked for.

use std::path::Path;

use llpm_nn::{
    check_log_std, check_obs_clip, PolicyAction, StateReader, TensorFile, TensorFileError,
    MAX_LAYER_WIDTH, MAX_STEPS,
};
use llpm_proxy::{Discriminator, ExpertDataset, GaifoConfig};

use super::seal::checksum;
use super::{
    CheckpointError, CHECKPOINT_VERSION, CHECKSUM_KEY, DISC_PREFIX, HAS_DISC_KEY, KIND, KIND_KEY,
    META_KEY, PPO_PREFIX, VERSION_KEY,
};
use crate::config::PpoConfig;
use crate::ppo::{Ppo, PpoState};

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
    /// The caller's JSON metadata, as given to [`save_checkpoint`](super::save_checkpoint).
    pub meta_json: String,
}

/// Loads the checkpoint at `path` into a learner for `obs_dim` observations, `action` and
/// `config` (whose hidden widths must be the checkpoint's), and, if `disc` is given, a
/// discriminator on its expert data and config. A discriminator in the file is ignored
/// when `disc` is `None`.
///
/// # Errors
/// A [`CheckpointError`] naming the file and the entry at fault: unreadable, truncated or
/// corrupted file, another kind of file, a learner of other shapes than asked for, a
/// missing or misshapen tensor, state out of range (even under a valid checksum, which
/// anyone can recompute: non-finite parameters or moments, counts beyond 2^48, an RNG
/// position beyond its stream, normaliser statistics out of range), a discriminator asked
/// for but absent, or a learner asked for that cannot be built
/// ([`CheckpointError::Invalid`]).
pub fn load_checkpoint(
    path: &Path,
    obs_dim: usize,
    action: PolicyAction,
    config: PpoConfig,
    disc: Option<DiscriminatorSpec<'_>>,
) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| TensorFileError::Io {
        path: path.to_path_buf(),
        action: "reading the checkpoint",
        source,
    })?;
    let want = LoadAs {
        obs_dim,
        action,
        config,
        disc,
    };
    parse_checkpoint(&bytes, path, want)
}

/// What a checkpoint is loaded as: the arguments of [`load_checkpoint`] after the path.
pub(super) struct LoadAs<'a> {
    /// The learner's observation width.
    pub obs_dim: usize,
    /// Its action space.
    pub action: PolicyAction,
    /// Its PPO configuration (hidden widths as in the checkpoint).
    pub config: PpoConfig,
    /// The discriminator to restore, if any.
    pub disc: Option<DiscriminatorSpec<'a>>,
}

/// [`load_checkpoint`] of a file's bytes already in memory; `path` names it in errors.
pub(super) fn parse_checkpoint(
    bytes: &[u8],
    path: &Path,
    want: LoadAs<'_>,
) -> Result<Checkpoint, CheckpointError> {
    let LoadAs {
        obs_dim,
        action,
        config,
        disc,
    } = want;
    let invalid = |reason: String| CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    config.validate().map_err(|e| invalid(e.to_string()))?;
    if let Some(spec) = &disc {
        spec.config.validate().map_err(|e| invalid(e.to_string()))?;
    }
    let widths = [("obs_dim", obs_dim), ("action", action.head_dim())];
    for (what, width) in widths {
        if !(1..=MAX_LAYER_WIDTH).contains(&width) {
            let reason = format!("{what} of width {width}, expected 1 to {MAX_LAYER_WIDTH}");
            return Err(invalid(reason));
        }
    }
    let file = TensorFile::from_bytes(bytes, &format!("checkpoint {}", path.display()))?;
    let top = StateReader::new(&file, "");
    if top.text(KIND_KEY)? != KIND {
        return Err(top
            .error(
                KIND_KEY,
                format!("expected `{KIND}` (is this a checkpoint?)"),
            )
            .into());
    }
    let version: u32 = top.number(VERSION_KEY)?;
    if version != CHECKPOINT_VERSION {
        let reason = format!("version {version}, this build reads version {CHECKPOINT_VERSION}");
        return Err(top.error(VERSION_KEY, reason).into());
    }
    if top.text(CHECKSUM_KEY)? != checksum(&file) {
        return Err(CheckpointError::Checksum {
            path: path.to_path_buf(),
        });
    }
    let r = StateReader::new(&file, PPO_PREFIX);
    let expect = |name: &str, expected: String| {
        let found = r.text(name)?;
        if found == expected {
            return Ok(());
        }
        Err(CheckpointError::Mismatch {
            path: path.to_path_buf(),
            key: r.key(name),
            found: found.to_string(),
            expected,
        })
    };
    expect("obs_dim", obs_dim.to_string())?;
    expect("action", action.to_text())?;
    expect("hidden", format!("{:?}", config.hidden))?;
    let mut ppo = Ppo::new(obs_dim, action, config, 0);
    let state = read_ppo_state(r, ppo.state())?;
    ppo.set_state(state);
    let disc = match disc {
        None => None,
        Some(spec) => {
            if top.text(HAS_DISC_KEY)? != "true" {
                return Err(CheckpointError::NoDiscriminator {
                    path: path.to_path_buf(),
                });
            }
            let mut d = Discriminator::new(spec.dataset, spec.config, 0);
            d.read_state(&file, DISC_PREFIX)?;
            Some(d)
        }
    };
    Ok(Checkpoint {
        ppo,
        disc,
        meta_json: top.text(META_KEY)?.to_string(),
    })
}

/// `template` (a fresh learner's state, giving the shapes) with every part read from `r`,
/// each checked as [`Policy::read_from`](llpm_nn::Policy::read_from) checks a policy file:
/// finite parameters, a log-std within ±[`MAX_ABS_LOG_STD`](llpm_nn::MAX_ABS_LOG_STD)
/// ([`check_log_std`]), a clip finite and > 0 ([`check_obs_clip`]), an update count of at
/// most [`MAX_STEPS`], and the optimiser, RNG and normaliser state as [`StateReader`] checks
/// them.
fn read_ppo_state(r: StateReader<'_>, template: PpoState) -> Result<PpoState, TensorFileError> {
    let mut s = template;
    let actor = r.finite_vector("actor.params", s.policy.net.num_params())?;
    s.policy.net.set_params(actor);
    let log_std = r.vector("log_std", s.policy.log_std.len())?;
    check_log_std(log_std).map_err(|reason| r.file().value_error(&r.key("log_std"), reason))?;
    s.policy.log_std = log_std.to_vec();
    let obs_clip = r.scalar("obs_clip")?;
    check_obs_clip(obs_clip).map_err(|reason| r.file().value_error(&r.key("obs_clip"), reason))?;
    s.policy.obs_clip = obs_clip;
    let critic = r.finite_vector("critic.params", s.critic.num_params())?;
    s.critic.set_params(critic);
    s.adam_actor = r.adam("adam_actor", &s.adam_actor)?;
    s.adam_log_std = r.adam("adam_log_std", &s.adam_log_std)?;
    s.adam_critic = r.adam("adam_critic", &s.adam_critic)?;
    s.rng = r.rng("rng")?;
    s.updates = r.number("updates")?;
    if s.updates > MAX_STEPS {
        return Err(r.error("updates", format!("{}, expected at most 2^48", s.updates)));
    }
    s.policy.obs_norm = r.running_norm("obs_norm", s.policy.obs_dim())?;
    Ok(s)
}
