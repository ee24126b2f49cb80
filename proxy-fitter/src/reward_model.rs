//! [`RewardModel`]: what an actor turns transitions into rewards with — the task reward, a
//! proxy landscape, or a GAIfO discriminator — and how it travels in a weights message.

use llpm_nn::TensorFile;

use crate::error::ProxyError;
use crate::gaifo::{GaifoReward, GaifoScratch};
use crate::model::ProxyModel;
use crate::reward::{ProxyReward, ProxyRewardScratch, RewardTransform};
use crate::RewardShape;

/// The reward an actor optimises.
#[derive(Debug, Clone, PartialEq)]
pub enum RewardModel {
    /// The env's own task reward (the `true-reward` baseline).
    Task,
    /// A proxy landscape and its transform (LLPM, Lyapunov risk, quadratic).
    Proxy(ProxyReward),
    /// A GAIfO discriminator.
    Gaifo(GaifoReward),
}

/// What reaching a terminal state means, for [`RewardModel::terminal_value`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terminal {
    /// The goal was reached: the best state there is.
    Goal,
    /// The episode failed: nothing more is to be gained.
    Failure,
}

/// Reused buffers for [`RewardModel::rewards_into`].
#[derive(Debug, Clone)]
pub enum RewardScratch {
    /// Nothing to keep.
    Task,
    /// For a proxy reward.
    Proxy(ProxyRewardScratch),
    /// For a GAIfO reward.
    Gaifo(GaifoScratch),
}

impl RewardModel {
    /// The observation width the model takes; `None` for the task reward, which takes none.
    pub fn obs_dim(&self) -> Option<usize> {
        match self {
            RewardModel::Task => None,
            RewardModel::Proxy(p) => Some(p.model.obs_dim()),
            RewardModel::Gaifo(g) => Some(g.obs_dim()),
        }
    }

    /// The widths of the model's network, input to output; `None` for the task reward and
    /// a quadratic proxy, which have none. Two models of the same kind and widths can share
    /// a [`RewardScratch`].
    pub fn network_sizes(&self) -> Option<&[usize]> {
        match self {
            RewardModel::Task => None,
            RewardModel::Proxy(p) => p.model.net.as_ref().map(|n| n.sizes()),
            RewardModel::Gaifo(g) => Some(g.net().sizes()),
        }
    }

    /// Buffers for batches of up to `max_batch` transitions.
    pub fn scratch(&self, max_batch: usize) -> RewardScratch {
        match self {
            RewardModel::Task => RewardScratch::Task,
            RewardModel::Proxy(p) => RewardScratch::Proxy(p.scratch(max_batch)),
            RewardModel::Gaifo(g) => RewardScratch::Gaifo(g.scratch(max_batch)),
        }
    }

    /// Writes the reward of each transition `(obs[b], next[b])` into `out`; `task_reward`
    /// is copied for [`RewardModel::Task`]. No allocation.
    ///
    /// # Panics
    /// If the lengths disagree, or `scratch` was made for another kind of model.
    pub fn rewards_into(
        &self,
        obs: &[f32],
        next: &[f32],
        task_reward: &[f32],
        scratch: &mut RewardScratch,
        out: &mut [f32],
    ) {
        match (self, scratch) {
            (RewardModel::Task, _) => out.copy_from_slice(task_reward),
            (RewardModel::Proxy(p), RewardScratch::Proxy(s)) => p.rewards_into(obs, next, s, out),
            (RewardModel::Gaifo(g), RewardScratch::Gaifo(s)) => g.rewards_into(obs, next, s, out),
            _ => panic!("reward scratch made for another reward model"),
        }
    }

    /// The least and greatest reward the model can give; `None` for the task reward, whose
    /// range the env declares.
    pub fn bounds(&self) -> Option<(f32, f32)> {
        match self {
            RewardModel::Task => None,
            RewardModel::Proxy(p) => Some((p.transform.min_reward(), p.transform.max_reward())),
            RewardModel::Gaifo(g) => Some(g.bounds()),
        }
    }

    /// The value of a terminal state: the reward of staying absorbed in it for ever,
    /// `r / (1 − γ)`.
    ///
    /// A goal absorbs at the model's greatest reward, a failure at its least, so that no
    /// reward pays for ending early or for avoiding the goal. The task reward absorbs at 0:
    /// llpm's task rewards are 0 at Acrobot's goal (−1 per step before it) and
    /// `exp(−cost) ∈ (0, 1]` per step where termination is a failure.
    pub fn terminal_value(&self, terminal: Terminal, gamma: f32) -> f32 {
        let absorbed = match (self.bounds(), terminal) {
            (None, _) => 0.0,
            (Some((_, hi)), Terminal::Goal) => hi,
            (Some((lo, _)), Terminal::Failure) => lo,
        };
        absorbed / (1.0 - gamma)
    }

    /// Stores the model in `file` under metadata `reward.kind` (`task`, `proxy`, `gaifo`).
    ///
    /// # Errors
    /// [`ProxyError::File`] if a name is taken.
    pub fn write_to(&self, file: &mut TensorFile) -> Result<(), ProxyError> {
        match self {
            RewardModel::Task => file.set_metadata("reward.kind", "task"),
            RewardModel::Proxy(p) => {
                file.set_metadata("reward.kind", "proxy");
                p.model.write_to(file)?;
                let t = &p.transform;
                let shape = match t.shape {
                    RewardShape::Log => "log",
                    RewardShape::Exp => "exp",
                };
                file.set_metadata("reward.shape", shape);
                file.insert(
                    "reward.params",
                    vec![5],
                    vec![t.k, t.epsilon, t.beta2, t.v_clip, t.dt_s],
                )?;
            }
            RewardModel::Gaifo(g) => {
                file.set_metadata("reward.kind", "gaifo");
                g.write_to(file)?;
            }
        }
        Ok(())
    }

    /// Reads a model written by [`RewardModel::write_to`], checking every entry (see
    /// [`ProxyModel::read_from`] and [`GaifoReward::read_from`]; a proxy's transform
    /// parameters must be finite, `k`, `ε`, `v_clip` and `Δt` positive, `β2` ≥ 0), so that
    /// the model returned computes rewards and terminal values without a panic.
    ///
    /// # Errors
    /// [`ProxyError`] naming the file and entry at fault.
    pub fn read_from(file: &TensorFile) -> Result<Self, ProxyError> {
        let meta_err = |key: &str, reason: &str| ProxyError::Metadata {
            source_name: file.source_name().to_string(),
            key: key.to_string(),
            reason: reason.to_string(),
        };
        match file.metadata("reward.kind") {
            Some("task") => Ok(RewardModel::Task),
            Some("gaifo") => Ok(RewardModel::Gaifo(GaifoReward::read_from(file)?)),
            Some("proxy") => {
                let shape = match file.metadata("reward.shape") {
                    Some("log") => RewardShape::Log,
                    Some("exp") => RewardShape::Exp,
                    _ => return Err(meta_err("reward.shape", "expected `log` or `exp`")),
                };
                let p = file.tensor_with_shape("reward.params", &[5])?;
                let transform = RewardTransform {
                    shape,
                    k: p[0],
                    epsilon: p[1],
                    beta2: p[2],
                    v_clip: p[3],
                    dt_s: p[4],
                };
                if let Some(reason) = transform.problem() {
                    return Err(file
                        .value_error(
                            "reward.params",
                            format!("[k, epsilon, beta2, v_clip, dt_s]: {reason}"),
                        )
                        .into());
                }
                Ok(RewardModel::Proxy(ProxyReward {
                    model: ProxyModel::read_from(file)?,
                    transform,
                }))
            }
            _ => Err(meta_err(
                "reward.kind",
                "missing or not task, proxy or gaifo",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_round_trips_through_a_tensor_file() {
        let proxy = RewardModel::Proxy(ProxyReward {
            model: ProxyModel::quadratic(vec![0.0, 1.0], vec![1.0, 2.0], 0.5),
            transform: RewardTransform {
                shape: RewardShape::Exp,
                k: 2.0,
                epsilon: 0.01,
                beta2: 0.1,
                v_clip: 2.0,
                dt_s: 0.05,
            },
        });
        for model in [RewardModel::Task, proxy] {
            let mut file = TensorFile::new();
            model.write_to(&mut file).unwrap();
            let back = TensorFile::from_bytes(&file.to_bytes().unwrap(), "msg").unwrap();
            assert_eq!(RewardModel::read_from(&back).unwrap(), model);
        }
        let err = RewardModel::read_from(&TensorFile::new())
            .unwrap_err()
            .to_string();
        assert!(err.contains("reward.kind"), "{err}");
    }
}
