//! What an env declares about itself: [`EnvSpec`], [`ActionSpace`], [`TerminationMeaning`],
//! and the per-step result [`StepInfo`].

use crate::error::ActionError;

/// The action space of an env.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionSpace {
    /// `n` discrete actions. The action is **one `f32` holding the index** (`0.0, 1.0, ...`);
    /// a value that is not an integer in `0..n` is an [`ActionError::Discrete`].
    Discrete {
        /// Number of actions.
        n: usize,
    },
    /// A box of `low.len()` continuous entries. All llpm envs use normalised actions with
    /// `low = -1`, `high = 1`; values outside are clipped to the box by the env (documented
    /// per env), NaN/inf are an [`ActionError::NotFinite`].
    Continuous {
        /// Lower bound per entry.
        low: Vec<f32>,
        /// Upper bound per entry.
        high: Vec<f32>,
    },
}

impl ActionSpace {
    /// Number of `f32` entries one action occupies: 1 for discrete, `low.len()` for continuous.
    pub fn dim(&self) -> usize {
        match self {
            ActionSpace::Discrete { .. } => 1,
            ActionSpace::Continuous { low, .. } => low.len(),
        }
    }

    /// The number of discrete actions `n`, or `None` for a continuous space.
    pub fn discrete_n(&self) -> Option<usize> {
        match self {
            ActionSpace::Discrete { n } => Some(*n),
            ActionSpace::Continuous { .. } => None,
        }
    }

    /// Checks an action against this space without changing it.
    ///
    /// # Errors
    /// [`ActionError::Len`] for a wrong length, [`ActionError::NotFinite`] for NaN/inf,
    /// [`ActionError::Discrete`] for a discrete value that is not an integer in `0..n`.
    pub fn check(&self, action: &[f32]) -> Result<(), ActionError> {
        let expected = self.dim();
        if action.len() != expected {
            return Err(ActionError::Len {
                got: action.len(),
                expected,
            });
        }
        for (index, &value) in action.iter().enumerate() {
            if !value.is_finite() {
                return Err(ActionError::NotFinite { index, value });
            }
        }
        if let ActionSpace::Discrete { n } = *self {
            let value = action[0];
            if value < 0.0 || value.fract() != 0.0 || value as usize >= n {
                return Err(ActionError::Discrete { value, n });
            }
        }
        Ok(())
    }
}

/// What one action entry does in the env: the physical command is
/// `offset + scale × a`, with `a` the entry clipped to the action space's box (for a discrete
/// space, `a` is the index), in `unit`.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionScaling {
    /// The physical quantity commanded (`acceleration`, `torque`, ...).
    pub quantity: String,
    /// Its unit (`m/s^2`, `rad`, `N m`, `rad/s`).
    pub unit: String,
    /// The command at `a = 0`.
    pub offset: f64,
    /// The command per unit of `a`.
    pub scale: f64,
}

impl ActionScaling {
    /// `offset + scale × a` of `quantity` in `unit`.
    pub fn new(quantity: &str, unit: &str, offset: f64, scale: f64) -> Self {
        Self {
            quantity: quantity.into(),
            unit: unit.into(),
            offset,
            scale,
        }
    }
}

/// What `terminated = true` means for an env.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TerminationMeaning {
    /// The goal was reached (Acrobot): a terminal state is the best possible state.
    Success,
    /// The episode failed (car left the track, quadrotor crashed): a terminal state is worth
    /// nothing more.
    Failure,
}

/// Static description of an env.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// Env name as used on the command line (`acrobot`, `car`, `quadrotor`).
    pub name: String,
    /// Observation entries, in order (also CSV column names). `obs_dim = obs_names.len()`.
    pub obs_names: Vec<String>,
    /// Full simulator state entries, in order, as written by [`crate::Env::state_into`].
    pub state_names: Vec<String>,
    /// Action entries, in order (one name `action` for a discrete space).
    pub action_names: Vec<String>,
    /// The action space.
    pub action_space: ActionSpace,
    /// What each action entry commands, one per entry of `action_names` (the nominal
    /// mapping: configured actuator biases and delays of a sim-to-real gap are left out).
    pub action_scaling: Vec<ActionScaling>,
    /// Control period `Δt` in seconds: simulated time per [`crate::Env::step`].
    pub dt_s: f64,
    /// Steps after which an episode is truncated.
    pub max_episode_steps: usize,
    /// The equilibrium (goal) observation `s*`, `obs_dim` entries.
    pub goal_obs: Vec<f32>,
    /// The two observation entries a 2-D picture of a function of the observation is drawn
    /// over (indices into `obs_names`, horizontal axis first), such as a proxy landscape.
    pub landscape_dims: (usize, usize),
    /// What termination means.
    pub termination: TerminationMeaning,
}

impl EnvSpec {
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_names.len()
    }
    /// Number of `f32` entries of one action (see [`ActionSpace::dim`]).
    pub fn action_dim(&self) -> usize {
        self.action_space.dim()
    }
    /// Number of `f64` entries of the full simulator state.
    pub fn state_dim(&self) -> usize {
        self.state_names.len()
    }
    /// The observation names of [`EnvSpec::landscape_dims`] (axis labels of such a picture).
    ///
    /// # Panics
    /// If `landscape_dims` is not a pair of indices below `obs_dim` (a programmer error).
    pub fn landscape_names(&self) -> (&str, &str) {
        let (i, j) = self.landscape_dims;
        (&self.obs_names[i], &self.obs_names[j])
    }
}

/// The result of one [`crate::Env::step`] besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Task reward of this transition (see each env's docs for its range).
    pub task_reward: f32,
    /// The episode ended in a terminal state (meaning: [`EnvSpec::termination`]).
    pub terminated: bool,
    /// The episode was cut short (time limit, end of path) in a non-terminal state.
    pub truncated: bool,
}

/// Names from string literals, for building specs.
pub(crate) fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_check_rejects_fraction_negative_and_out_of_range() {
        let space = ActionSpace::Discrete { n: 3 };
        assert!(space.check(&[2.0]).is_ok());
        assert!(matches!(
            space.check(&[3.0]),
            Err(ActionError::Discrete { .. })
        ));
        assert!(matches!(
            space.check(&[-1.0]),
            Err(ActionError::Discrete { .. })
        ));
        assert!(matches!(
            space.check(&[0.5]),
            Err(ActionError::Discrete { .. })
        ));
        assert!(matches!(
            space.check(&[f32::NAN]),
            Err(ActionError::NotFinite { .. })
        ));
        assert!(matches!(
            space.check(&[0.0, 1.0]),
            Err(ActionError::Len { .. })
        ));
    }

    #[test]
    fn continuous_check_rejects_nan_and_wrong_length() {
        let space = ActionSpace::Continuous {
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        };
        assert!(space.check(&[5.0, -1.0]).is_ok());
        assert!(matches!(
            space.check(&[0.0, f32::INFINITY]),
            Err(ActionError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            space.check(&[0.0]),
            Err(ActionError::Len {
                got: 1,
                expected: 2
            })
        ));
    }
}
