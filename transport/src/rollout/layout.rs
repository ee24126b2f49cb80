//! [`RolloutLayout`]: where each array of a rollout body lies, derived from four sizes; and
//! [`RolloutBatchMut`], the body's arrays borrowed separately for writing.

use super::header::MESSAGE;
use super::limits::{MAX_ACT_DIM, MAX_BODY_BYTES, MAX_ENVS, MAX_OBS_DIM, MAX_STEPS};
use super::RolloutHeader;
use crate::WireError;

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
    /// The lengths of the body's arrays, in order, or `None` if one overflows `usize`.
    fn checked_lengths(&self) -> Option<[usize; 9]> {
        let te = self.steps.checked_mul(self.envs)?;
        let obs = self.steps.checked_add(1)?.checked_mul(self.envs)?;
        Some([
            obs.checked_mul(self.obs_dim)?,
            te.checked_mul(self.act_dim)?,
            te,
            te,
            te,
            te,
            te,
            te.checked_mul(self.obs_dim)?,
            te.checked_mul(EPISODE_RECORD)?,
        ])
    }

    /// The body's length in `f32`s, or `None` if it overflows `usize`.
    fn checked_body_len(&self) -> Option<usize> {
        self.checked_lengths()?
            .iter()
            .try_fold(0usize, |sum, &len| sum.checked_add(len))
    }

    /// The lengths of the body's arrays, in order.
    ///
    /// # Panics
    /// If a length overflows `usize` (never for a layout that passed [`Self::check`]).
    pub(super) fn lengths(&self) -> [usize; 9] {
        self.checked_lengths()
            .expect("rollout layout overflows usize")
    }

    /// The offset of each array in the body, in order, and the body's length last.
    pub(super) fn offsets(&self) -> [usize; 10] {
        let mut offsets = [0; 10];
        for (i, len) in self.lengths().into_iter().enumerate() {
            offsets[i + 1] = offsets[i] + len;
        }
        offsets
    }

    /// Checks a layout a header declares against the [limits](super::limits): `T`, `E` and
    /// the dims each at least 1 and at most their limit, the body at most
    /// [`MAX_BODY_BYTES`]; all sizes derived with checked arithmetic. Returns the body's
    /// length in `f32`s.
    ///
    /// # Errors
    /// [`WireError::Limit`] naming the first size out of range.
    pub fn check(&self) -> Result<usize, WireError> {
        let limit = |field, got: usize, high: usize| {
            if (1..=high).contains(&got) {
                Ok(())
            } else {
                Err(WireError::Limit {
                    message: MESSAGE,
                    field,
                    got: got as u64,
                    low: 1,
                    high: high as u64,
                })
            }
        };
        limit("steps", self.steps, MAX_STEPS)?;
        limit("envs", self.envs, MAX_ENVS)?;
        limit("obs_dim", self.obs_dim, MAX_OBS_DIM)?;
        limit("act_dim", self.act_dim, MAX_ACT_DIM)?;
        let body_len = self.checked_body_len();
        let bytes = body_len.and_then(|len| len.checked_mul(4));
        limit("body bytes", bytes.unwrap_or(usize::MAX), MAX_BODY_BYTES)?;
        Ok(body_len.unwrap_or(0))
    }

    /// Number of `f32` values in the body.
    ///
    /// # Panics
    /// If it overflows `usize`: a layout no actor could allocate. A received layout goes
    /// through [`Self::check`] first.
    pub fn body_len(&self) -> usize {
        self.checked_body_len()
            .expect("rollout layout overflows usize")
    }

    /// Number of bytes of header plus body.
    ///
    /// # Panics
    /// As [`Self::body_len`].
    pub fn message_bytes(&self) -> usize {
        std::mem::size_of::<RolloutHeader>() + self.body_len() * 4
    }

    /// Capacity for finished-episode records: `T·E`, enough for an episode ending at every step.
    ///
    /// # Panics
    /// As [`Self::body_len`].
    pub fn episode_capacity(&self) -> usize {
        self.lengths()[2]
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
    use super::*;
    use crate::rollout::fixtures::layout;

    #[test]
    fn check_bounds_every_size_and_never_wraps() {
        assert_eq!(layout().check(), Ok(layout().body_len()));
        let at_limits = RolloutLayout {
            steps: MAX_STEPS,
            envs: MAX_ENVS,
            obs_dim: MAX_OBS_DIM,
            act_dim: MAX_ACT_DIM,
        };
        let field = |l: RolloutLayout| match l.check() {
            Err(WireError::Limit { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(at_limits), "body bytes");
        assert_eq!(
            field(RolloutLayout {
                steps: 0,
                ..layout()
            }),
            "steps"
        );
        assert_eq!(
            field(RolloutLayout {
                envs: MAX_ENVS + 1,
                ..layout()
            }),
            "envs"
        );
        assert_eq!(
            field(RolloutLayout {
                obs_dim: usize::MAX,
                ..layout()
            }),
            "obs_dim"
        );
        assert_eq!(
            field(RolloutLayout {
                act_dim: 0,
                ..layout()
            }),
            "act_dim"
        );
        // The product that wraps to an empty body in u64 (acrobot, obs 6, act 1).
        let wraps = RolloutLayout {
            steps: 2_454_267_026,
            envs: 1 << 31,
            obs_dim: 6,
            act_dim: 1,
        };
        assert_eq!(field(wraps), "steps");
        let (t, e) = (wraps.steps as u64, wraps.envs as u64);
        let wrapped = t.wrapping_mul(e).wrapping_mul(21).wrapping_add(6 * e);
        assert_eq!(wrapped, 0, "unchecked, the body length wraps to 0");
        assert_eq!(wraps.checked_body_len(), None);
        // Just under the body limit is accepted.
        let big = RolloutLayout {
            steps: 1 << 16,
            envs: 16,
            obs_dim: 17,
            act_dim: 6,
        };
        assert!(big.check().unwrap() * 4 <= MAX_BODY_BYTES);
    }

    #[test]
    fn body_length_adds_every_array() {
        // obs 4·2·4 + act 3·2 + five T·E arrays + final_obs 3·2·4 + episodes 3·2·3
        assert_eq!(layout().body_len(), 32 + 6 + 5 * 6 + 24 + 18);
    }
}
