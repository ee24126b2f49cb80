//! The discriminator's training state in a checkpoint: everything but the expert data, so
//! that a restored discriminator updates exactly as the one saved would have.

use llpm_nn::{RunningNorm, StateReader, StateWriter, TensorFile, TensorFileError};

use super::Discriminator;

impl Discriminator {
    /// Stores the training state, all but the expert data, under names starting with
    /// `prefix`: tensors `{prefix}params` (the network, layout of [`Mlp::params`](llpm_nn::Mlp::params)),
    /// `{prefix}obs_mean`, `{prefix}obs_inv_std`, `{prefix}adam.m`, `{prefix}adam.v`, and
    /// metadata `{prefix}obs_dim`, `{prefix}hidden`, `{prefix}adam.t` and `{prefix}rng.seed`
    /// (hex), `{prefix}rng.stream`, `{prefix}rng.word_pos` (the sampler's exact position),
    /// with `update_every > 1`, `{prefix}iterations` (PPO iterations seen) and, with
    /// `normalize_reward`, `{prefix}reward_stats.*` (the reward's running statistics, exact),
    /// written by a [`StateWriter`]; with neither option the state is what it was before
    /// they existed, byte for byte.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if a name is taken.
    pub fn write_state(&self, file: &mut TensorFile, prefix: &str) -> Result<(), TensorFileError> {
        let mut w = StateWriter::new(file, prefix);
        w.vector("params", self.reward.net.params())?;
        w.vector("obs_mean", &self.reward.mean)?;
        w.vector("obs_inv_std", &self.reward.inv_std)?;
        w.adam("adam", &self.adam)?;
        w.number("obs_dim", self.obs_dim());
        w.text("hidden", &format!("{:?}", self.config.hidden));
        w.rng("rng", &self.rng);
        if self.config.update_every > 1 {
            w.number("iterations", self.iterations);
        }
        if self.config.normalize_reward {
            w.running_norm("reward_stats", &self.reward_stats);
        }
        Ok(())
    }

    /// Restores a training state stored by [`Discriminator::write_state`] under `prefix`,
    /// into a discriminator built with [`Discriminator::new`] on the same expert data and
    /// config: it then updates exactly as the one saved would have. The configuration and
    /// expert data stay this discriminator's; nothing changes on error. A state written
    /// before `update_every` and `normalize_reward` existed (no `{prefix}iterations`, no
    /// `{prefix}reward_stats.*`) restores with 0 iterations seen and empty reward
    /// statistics.
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] for a missing or malformed entry or a network of other
    /// sizes than this discriminator's (observation width, hidden widths),
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`] for a missing or
    /// misshapen tensor; all name the file and the entry.
    pub fn read_state(&mut self, file: &TensorFile, prefix: &str) -> Result<(), TensorFileError> {
        let r = StateReader::new(file, prefix);
        let expect = |name: &str, expected: String| {
            let found = r.text(name)?;
            if found == expected {
                Ok(())
            } else {
                Err(r.error(
                    name,
                    format!("the state is for {found}, this discriminator has {expected}"),
                ))
            }
        };
        expect("obs_dim", self.obs_dim().to_string())?;
        expect("hidden", format!("{:?}", self.config.hidden))?;
        let n = self.reward.net.num_params();
        let d = self.obs_dim();
        let adam = r.adam("adam", &self.adam)?;
        let rng = r.rng("rng")?;
        let params = r.finite_vector("params", n)?;
        let mean = r.finite_vector("obs_mean", d)?.to_vec();
        let inv_std = r.finite_vector("obs_inv_std", d)?.to_vec();
        let present = |name: &str| file.metadata(&r.key(name)).is_some();
        let iterations = if present("iterations") {
            r.number::<u64>("iterations")?
        } else {
            0
        };
        let reward_stats = if self.config.normalize_reward && present("reward_stats.count") {
            r.running_norm("reward_stats", 1)?
        } else {
            RunningNorm::new(1)
        };
        self.reward.net.set_params(params);
        self.reward.mean = mean;
        self.reward.inv_std = inv_std;
        self.adam = adam;
        self.rng = rng;
        self.iterations = iterations;
        self.reward_stats = reward_stats;
        self.refresh_reward_norm();
        Ok(())
    }
}
