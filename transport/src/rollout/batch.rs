//! [`RolloutBatch`]: a received rollout, validated ([`RolloutBatch::parse`]) and read in place.

use super::header::{MESSAGE, ROLLOUT_FORMAT_VERSION, ROLLOUT_MAGIC};
use super::{RolloutHeader, RolloutLayout, EPISODE_RECORD};
use crate::wire::Preamble;
use crate::WireError;

/// A received rollout: header and body, validated, read in place.
#[derive(Debug, Clone, Copy)]
pub struct RolloutBatch<'a> {
    header: RolloutHeader,
    layout: RolloutLayout,
    body: &'a [f32],
}

/// What a receiver expects of a rollout before it accepts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutExpect {
    /// The run the receiver serves.
    pub run_id: u64,
    /// The env's observation width.
    pub obs_dim: usize,
    /// The env's action width.
    pub act_dim: usize,
}

impl<'a> RolloutBatch<'a> {
    /// Validates a header and body: magic, version, run id, dimensions, body length, finite
    /// values and 0/1 flags.
    ///
    /// # Errors
    /// A [`WireError`] naming the first field or value at fault.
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
        size("obs_dim", header.obs_dim as usize, expect.obs_dim)?;
        size("act_dim", header.act_dim as usize, expect.act_dim)?;
        let layout = header.layout();
        if layout.steps == 0 || layout.envs == 0 {
            return Err(WireError::Size {
                message: MESSAGE,
                field: "steps × envs",
                got: 0,
                expected: 1,
            });
        }
        size("body length", body.len(), layout.body_len())?;
        if header.episode_count as usize > layout.episode_capacity() {
            return Err(WireError::Size {
                message: MESSAGE,
                field: "episode_count",
                got: header.episode_count as usize,
                expected: layout.episode_capacity(),
            });
        }
        let batch = Self {
            header,
            layout,
            body,
        };
        batch.check_values()?;
        Ok(batch)
    }

    fn check_values(&self) -> Result<(), WireError> {
        const NAMES: [&str; 9] = [
            "obs",
            "act",
            "logp",
            "reward",
            "task_reward",
            "terminated",
            "truncated",
            "final_obs",
            "episodes",
        ];
        let mut rest = self.body;
        for (array, len) in NAMES.into_iter().zip(self.layout.lengths()) {
            let (values, tail) = rest.split_at(len);
            rest = tail;
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(WireError::NotFinite {
                    message: MESSAGE,
                    array,
                    index,
                    value: values[index],
                });
            }
            if array == "terminated" || array == "truncated" {
                if let Some(index) = values.iter().position(|&v| v != 0.0 && v != 1.0) {
                    return Err(WireError::Flag {
                        message: MESSAGE,
                        array,
                        index,
                        value: values[index],
                    });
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
        let lengths = self.layout.lengths();
        let start: usize = lengths[..index].iter().sum();
        &self.body[start..start + lengths[index]]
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
}
