//! [`RolloutLayout`]: where each array of a rollout body lies, derived from four sizes; and
//! [`RolloutBatchMut`], the body's arrays borrowed separately for writing.

use super::RolloutHeader;

/// Floats per finished-episode record: task return, length, return of the optimised reward.
pub const EPISODE_RECORD: usize = 3;

/// The shape of a rollout body; every array's place in it derives from these four sizes.
///
/// Body, in order, all `f32`:
/// `obs[T+1][E][obs_dim]`, `act[T][E][act_dim]`, `logp[T][E]`, `reward[T][E]` (proxy),
/// `task_reward[T][E]`, `terminated[T][E]`, `truncated[T][E]` (flags as 0.0/1.0),
/// `final_obs[T][E][obs_dim]` (the observation an episode ended in, at the steps where
/// `terminated` or `truncated` is set, since `obs[t+1]` then already holds the reset
/// observation; zero elsewhere), `episodes[T·E][3]` (task return, length, return of the
/// optimised `reward`; the first `episode_count` records are used).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutLayout {
    /// `T`: steps per env.
    pub steps: usize,
    /// `E`: envs.
    pub envs: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
}

impl RolloutLayout {
    /// The lengths of the body's arrays, in order.
    pub(super) fn lengths(&self) -> [usize; 9] {
        let te = self.steps * self.envs;
        [
            (self.steps + 1) * self.envs * self.obs_dim,
            te * self.act_dim,
            te,
            te,
            te,
            te,
            te,
            te * self.obs_dim,
            te * EPISODE_RECORD,
        ]
    }

    /// Number of `f32` values in the body.
    pub fn body_len(&self) -> usize {
        self.lengths().iter().sum()
    }

    /// Number of bytes of header plus body.
    pub fn message_bytes(&self) -> usize {
        std::mem::size_of::<RolloutHeader>() + self.body_len() * 4
    }

    /// Capacity for finished-episode records: `T·E`, enough for an episode ending at every step.
    pub fn episode_capacity(&self) -> usize {
        self.steps * self.envs
    }
}

/// Splits `body` into the layout's arrays.
fn split<'a, T>(mut body: &'a mut [T], layout: &RolloutLayout) -> [&'a mut [T]; 9] {
    layout.lengths().map(|len| {
        let (head, tail) = std::mem::take(&mut body).split_at_mut(len);
        body = tail;
        head
    })
}

/// The arrays of a rollout body being written, borrowed separately.
#[derive(Debug)]
pub struct RolloutBatchMut<'a> {
    /// `obs[T+1][E][obs_dim]`.
    pub obs: &'a mut [f32],
    /// `act[T][E][act_dim]`.
    pub act: &'a mut [f32],
    /// `logp[T][E]`.
    pub logp: &'a mut [f32],
    /// `reward[T][E]`.
    pub reward: &'a mut [f32],
    /// `task_reward[T][E]`.
    pub task_reward: &'a mut [f32],
    /// `terminated[T][E]`.
    pub terminated: &'a mut [f32],
    /// `truncated[T][E]`.
    pub truncated: &'a mut [f32],
    /// `final_obs[T][E][obs_dim]`.
    pub final_obs: &'a mut [f32],
    /// `episodes[T·E][3]`.
    pub episodes: &'a mut [f32],
}

impl<'a> RolloutBatchMut<'a> {
    /// Splits a body buffer (of exactly `layout.body_len()` values) into its arrays.
    ///
    /// # Panics
    /// If `body.len() != layout.body_len()`.
    pub fn new(body: &'a mut [f32], layout: &RolloutLayout) -> Self {
        assert_eq!(
            body.len(),
            layout.body_len(),
            "rollout body has the wrong length"
        );
        let [obs, act, logp, reward, task_reward, terminated, truncated, final_obs, episodes] =
            split(body, layout);
        Self {
            obs,
            act,
            logp,
            reward,
            task_reward,
            terminated,
            truncated,
            final_obs,
            episodes,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::rollout::fixtures::layout;

    #[test]
    fn body_length_adds_every_array() {
        // obs 4·2·4 + act 3·2 + five T·E arrays + final_obs 3·2·4 + episodes 3·2·3
        assert_eq!(layout().body_len(), 32 + 6 + 5 * 6 + 24 + 18);
    }
}
