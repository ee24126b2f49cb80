//! [`RolloutBatch`]: a received rollout, validated ([`RolloutBatch::parse`]) and read in place.

use super::header::{MESSAGE, ROLLOUT_FORMAT_VERSION, ROLLOUT_MAGIC};
use super::values::{self, Arrays};
use super::{RolloutHeader, RolloutLayout, EPISODE_RECORD};
use crate::wire::Preamble;
use crate::WireError;

/// A received rollout: header and body, validated, read in place.
#[derive(Debug, Clone, Copy)]
pub struct RolloutBatch<'a> {
    header: RolloutHeader,
    layout: RolloutLayout,
    offsets: [usize; 10],
    body: &'a [f32],
}

/// What a receiver expects of a rollout before it accepts it: the run and its shape. A
/// batch must have exactly this shape, so that no cheap small batch can stand in for an
/// actor's share of an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutExpect {
    /// The run the receiver serves.
    pub run_id: u64,
    /// The env's observation width.
    pub obs_dim: usize,
    /// The env's action width (1 for a discrete action index).
    pub act_dim: usize,
    /// `T`: steps per env in one actor batch (`actors.steps_per_env`).
    pub steps: usize,
    /// `E`: envs in one actor batch (`actors.envs_per_actor`).
    pub envs: usize,
    /// The number of discrete actions `n` (each action an integer in `0..n`), or `None` for
    /// a continuous action space.
    pub discrete_actions: Option<usize>,
    /// The env's `max_episode_steps`: no episode record is longer.
    pub max_episode_steps: usize,
}

impl<'a> RolloutBatch<'a> {
    /// Validates a header and body: magic, version, run id, reserved field, sizes within the
    /// [limits](super::limits) and equal to `expect`'s, body length, then every value in one
    /// pass: observations, rewards and log-probabilities finite and within their bounds,
    /// discrete actions integers in `0..n`, flags 0 or 1, one episode record per ended
    /// episode and each record's length an integer in `1..=max_episode_steps`.
    ///
    /// # Errors
    /// A [`WireError`] naming the first field or value at fault, what was found and what
    /// was expected.
    ///
    /// # Examples
    /// ```
    /// use llpm_transport::{RolloutBatch, RolloutExpect, RolloutHeader, RolloutLayout};
    ///
    /// let layout = RolloutLayout { steps: 2, envs: 1, obs_dim: 3, act_dim: 1 };
    /// let expect = RolloutExpect {
    ///     run_id: 7,
    ///     obs_dim: 3,
    ///     act_dim: 1,
    ///     steps: 2,
    ///     envs: 1,
    ///     discrete_actions: Some(3),
    ///     max_episode_steps: 500,
    /// };
    /// let header = RolloutHeader::new(7, 0, 1, layout);
    /// let body = vec![0.0; layout.body_len()];
    /// let batch = RolloutBatch::parse(header, &body, &expect)?;
    /// assert_eq!(batch.obs().len(), 3 * 3);
    ///
    /// let mut bad = body.clone();
    /// bad[9] = 3.0; // the first action: 3 is not one of 0, 1, 2
    /// let err = RolloutBatch::parse(header, &bad, &expect).unwrap_err();
    /// assert!(err.to_string().contains("`act` entry 0 is 3"));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn parse(
        header: RolloutHeader,
        body: &'a [f32],
        expect: &RolloutExpect,
    ) -> Result<Self, WireError> {
        let preamble = Preamble {
            magic: header.magic,
            format_version: header.format_version,
            run_id: header.run_id,
        };
        preamble.check(
            MESSAGE,
            ROLLOUT_MAGIC,
            ROLLOUT_FORMAT_VERSION,
            Some(expect.run_id),
        )?;
        let size = |field, got: usize, expected: usize| {
            if got == expected {
                Ok(())
            } else {
                Err(WireError::Size {
                    message: MESSAGE,
                    field,
                    got,
                    expected,
                })
            }
        };
        size("reserved", header.reserved as usize, 0)?;
        let layout = header.layout();
        let body_len = layout.check()?;
        size("obs_dim", layout.obs_dim, expect.obs_dim)?;
        size("act_dim", layout.act_dim, expect.act_dim)?;
        size("steps", layout.steps, expect.steps)?;
        size("envs", layout.envs, expect.envs)?;
        size("body length", body.len(), body_len)?;
        let capacity = layout.episode_capacity();
        let episode_count = header.episode_count as usize;
        if episode_count > capacity {
            return Err(WireError::Limit {
                message: MESSAGE,
                field: "episode_count",
                got: episode_count as u64,
                low: 0,
                high: capacity as u64,
            });
        }
        let batch = Self {
            header,
            layout,
            offsets: layout.offsets(),
            body,
        };
        let arrays = Arrays {
            obs: batch.array(0),
            act: batch.array(1),
            logp: batch.array(2),
            reward: batch.array(3),
            task_reward: batch.array(4),
            terminated: batch.array(5),
            truncated: batch.array(6),
            final_obs: batch.array(7),
            episodes: batch.array(8),
        };
        values::check(&arrays, episode_count, expect)?;
        Ok(batch)
    }

    /// Checks every observation, and the final observation of every ended episode, against
    /// its entry's `(low, high)` range (`ranges`: one per observation entry, the env's;
    /// empty: nothing to check). [`RolloutBatch::parse`] bounds all values by the
    /// transport's limits only; this is the env's own, tighter, envelope.
    ///
    /// # Errors
    /// [`WireError::OutOfRange`] naming the array, the flat index, the value and its range.
    ///
    /// # Panics
    /// If `ranges` is neither empty nor one per observation entry.
    pub fn check_obs_ranges(&self, ranges: &[(f32, f32)]) -> Result<(), WireError> {
        if ranges.is_empty() {
            return Ok(());
        }
        let d = self.layout.obs_dim;
        assert_eq!(ranges.len(), d, "one observation range per entry");
        let out_of_range = |array, index: usize, value: f32| {
            let (low, high) = ranges[index % d];
            WireError::OutOfRange {
                message: MESSAGE,
                array,
                index,
                value,
                low,
                high,
            }
        };
        let inside = |i: usize, v: f32| {
            let (low, high) = ranges[i % d];
            (v >= low) & (v <= high)
        };
        let obs = self.obs();
        if let Some(i) = (0..obs.len()).find(|&i| !inside(i, obs[i])) {
            return Err(out_of_range("obs", i, obs[i]));
        }
        let (terminated, truncated, fin) = (self.terminated(), self.truncated(), self.final_obs());
        for (step, (&a, &b)) in terminated.iter().zip(truncated).enumerate() {
            if a == 1.0 || b == 1.0 {
                let at = step * d;
                if let Some(i) = (at..at + d).find(|&i| !inside(i, fin[i])) {
                    return Err(out_of_range("final_obs", i, fin[i]));
                }
            }
        }
        Ok(())
    }

    /// The header.
    pub fn header(&self) -> &RolloutHeader {
        &self.header
    }

    /// The body's shape.
    pub fn layout(&self) -> RolloutLayout {
        self.layout
    }

    fn array(&self, index: usize) -> &'a [f32] {
        &self.body[self.offsets[index]..self.offsets[index + 1]]
    }

    /// `obs[T+1][E][obs_dim]`: `obs[t]` is the observation the action at `t` was chosen on.
    pub fn obs(&self) -> &'a [f32] {
        self.array(0)
    }
    /// `act[T][E][act_dim]`.
    pub fn act(&self) -> &'a [f32] {
        self.array(1)
    }
    /// `logp[T][E]`: the behaviour policy's log-probability of each action.
    pub fn logp(&self) -> &'a [f32] {
        self.array(2)
    }
    /// `reward[T][E]`: the reward the learner optimises (proxy, or task for true-reward).
    pub fn reward(&self) -> &'a [f32] {
        self.array(3)
    }
    /// `task_reward[T][E]`: the env's own reward, for evaluation.
    pub fn task_reward(&self) -> &'a [f32] {
        self.array(4)
    }
    /// `terminated[T][E]` as 0.0/1.0.
    pub fn terminated(&self) -> &'a [f32] {
        self.array(5)
    }
    /// `truncated[T][E]` as 0.0/1.0.
    pub fn truncated(&self) -> &'a [f32] {
        self.array(6)
    }
    /// `final_obs[T][E][obs_dim]`: the last observation of an episode that ended at `t`.
    pub fn final_obs(&self) -> &'a [f32] {
        self.array(7)
    }
    /// The used finished-episode records, `[episode_count][3]` (task return, length,
    /// reward return).
    pub fn episodes(&self) -> &'a [f32] {
        &self.array(8)[..self.header.episode_count as usize * EPISODE_RECORD]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::fixtures::{filled, layout, EXPECT};

    #[test]
    fn written_arrays_read_back_at_their_places() {
        let layout = layout();
        let (header, body) = filled(&layout);
        let batch = RolloutBatch::parse(header, &body, &EXPECT).unwrap();
        assert_eq!(batch.obs()[31], 31.0);
        assert_eq!(batch.terminated()[5], 1.0);
        assert_eq!(batch.truncated(), &[0.0; 6]);
        assert_eq!(batch.episodes(), &[-7.5, 4.0, 1.5]);
        assert_eq!(batch.final_obs().len(), 24);
    }

    #[test]
    fn corrupt_headers_and_values_are_rejected_with_their_field() {
        let layout = layout();
        let (header, body) = filled(&layout);
        let cases: Vec<(RolloutHeader, Vec<f32>, &str)> = vec![
            (
                RolloutHeader { magic: 1, ..header },
                body.clone(),
                "bad magic",
            ),
            (
                RolloutHeader {
                    format_version: 1,
                    ..header
                },
                body.clone(),
                "format version 1",
            ),
            (
                RolloutHeader {
                    run_id: 8,
                    ..header
                },
                body.clone(),
                "run id",
            ),
            (
                RolloutHeader {
                    obs_dim: 5,
                    ..header
                },
                body.clone(),
                "obs_dim is 5",
            ),
            (header, body[..body.len() - 1].to_vec(), "body length"),
            (
                RolloutHeader {
                    episode_count: 7,
                    ..header
                },
                body.clone(),
                "episode_count is 7",
            ),
            (
                header,
                {
                    let mut b = body.clone();
                    b[40] = f32::NAN; // inside `logp` (offset 32 + 6)
                    b
                },
                "`logp` entry 2 is NaN",
            ),
            (
                header,
                {
                    let mut b = body.clone();
                    b[32 + 6 + 6 * 4] = 0.5; // first `truncated` entry
                    b
                },
                "`truncated` entry 0 is 0.5",
            ),
        ];
        for (header, body, expected) in cases {
            let err = RolloutBatch::parse(header, &body, &EXPECT).unwrap_err();
            assert!(
                err.to_string().contains(expected),
                "{err} (wanted {expected})"
            );
        }
    }

    #[test]
    fn observations_outside_the_envs_ranges_are_refused_naming_entry_and_range() {
        let layout = layout();
        let (header, mut body) = filled(&layout);
        let wide = [(0.0, 31.0); 4];
        let batch = RolloutBatch::parse(header, &body, &EXPECT).unwrap();
        batch.check_obs_ranges(&wide).unwrap();
        batch.check_obs_ranges(&[]).unwrap();
        // obs values are 0..32: the last one (entry 3) is beyond 30.
        let tight = [(0.0, 31.0), (0.0, 31.0), (0.0, 31.0), (0.0, 30.0)];
        let err = batch.check_obs_ranges(&tight).unwrap_err().to_string();
        assert!(
            err.contains("`obs` entry 31 is 3.1e1") && err.contains("3e1"),
            "{err}"
        );
        // A final observation counts only where an episode ended (step 5 of the six).
        let offsets = layout.offsets();
        body[offsets[7]] = -5.0;
        let batch = RolloutBatch::parse(header, &body, &EXPECT).unwrap();
        batch.check_obs_ranges(&wide).unwrap();
        body[offsets[7] + 5 * 4 + 2] = 1e6;
        let batch = RolloutBatch::parse(header, &body, &EXPECT).unwrap();
        let err = batch.check_obs_ranges(&wide).unwrap_err().to_string();
        assert!(err.contains("`final_obs` entry 22 is 1e6"), "{err}");
    }
}
