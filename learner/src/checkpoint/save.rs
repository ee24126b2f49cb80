//! [`save_checkpoint`]: a learner's (and discriminator's) state into one sealed file.

use std::path::Path;

use llpm_nn::{StateWriter, TensorFile};
use llpm_proxy::Discriminator;

use super::seal::seal;
use super::{
    CheckpointError, CHECKPOINT_VERSION, DISC_PREFIX, HAS_DISC_KEY, KIND, KIND_KEY, META_KEY,
    PPO_PREFIX, VERSION_KEY,
};
use crate::ppo::Ppo;

/// Saves the training state of `ppo` (and of `disc`, if given) with the caller's
/// `meta_json` (iteration, env steps, run id, ...) to `path`, atomically: a failure leaves
/// any checkpoint already at `path` as it was. The directory must exist.
///
/// # Errors
/// [`CheckpointError::MetaJson`] if `meta_json` is not valid JSON (nothing is written),
/// [`CheckpointError::File`] holding a [`llpm_nn::TensorFileError::Io`] that names the file
/// and the step that failed.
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
    let file = checkpoint_file(ppo, disc, meta_json)?;
    file.save(path)?;
    Ok(())
}

/// The checkpoint's contents, sealed with their checksum.
pub(super) fn checkpoint_file(
    ppo: &Ppo,
    disc: Option<&Discriminator>,
    meta_json: &str,
) -> Result<TensorFile, CheckpointError> {
    let mut file = TensorFile::new();
    file.set_metadata(KIND_KEY, KIND);
    file.set_metadata(VERSION_KEY, &CHECKPOINT_VERSION.to_string());
    file.set_metadata(META_KEY, meta_json);

    let s = ppo.state();
    let mut w = StateWriter::new(&mut file, PPO_PREFIX);
    w.vector("actor.params", s.policy.net.params())?;
    w.vector("log_std", &s.policy.log_std)?;
    w.scalar("obs_clip", s.policy.obs_clip)?;
    w.vector("critic.params", s.critic.params())?;
    w.adam("adam_actor", &s.adam_actor)?;
    w.adam("adam_log_std", &s.adam_log_std)?;
    w.adam("adam_critic", &s.adam_critic)?;
    w.number("obs_dim", s.policy.obs_dim());
    w.text("action", &s.policy.action.to_text());
    w.text("hidden", &format!("{:?}", ppo.config.hidden));
    w.json("config", &ppo.config)?;
    w.number("updates", s.updates);
    w.rng("rng", &s.rng);
    w.running_norm("obs_norm", &s.policy.obs_norm);

    file.set_metadata(HAS_DISC_KEY, if disc.is_some() { "true" } else { "false" });
    if let Some(d) = disc {
        d.write_state(&mut file, DISC_PREFIX)?;
        StateWriter::new(&mut file, DISC_PREFIX).json("config", d.config())?;
    }
    seal(&mut file);
    Ok(file)
}
