//! The value pass of [`RolloutBatch::parse`](super::RolloutBatch::parse): one linear pass
//! over the body, each array checked against its bound from [`limits`](super::limits).
//!
//! Each check folds a chunk of values into one flag without branching (so the compiler
//! vectorises it) and only looks for the index once a chunk fails: a 2 MB body takes
//! about 30 µs (`tests/rollout_parse_cost.rs`).

use super::header::MESSAGE;
use super::limits::{ACT_BOUND, LOGP_MAX, LOGP_MIN, OBS_BOUND, RETURN_BOUND, REWARD_BOUND};
use super::{RolloutExpect, EPISODE_RECORD};
use crate::WireError;

/// Values per branch-free chunk.
const CHUNK: usize = 256;

/// The body's arrays, split at the layout's offsets.
pub(super) struct Arrays<'a> {
    pub obs: &'a [f32],
    pub act: &'a [f32],
    pub logp: &'a [f32],
    pub reward: &'a [f32],
    pub task_reward: &'a [f32],
    pub terminated: &'a [f32],
    pub truncated: &'a [f32],
    pub final_obs: &'a [f32],
    pub episodes: &'a [f32],
}

/// Checks every value of a body whose sizes are already checked; `episode_count` records
/// are used, one per ended episode.
///
/// # Errors
/// The first value at fault, naming its array, index, value and bound.
pub(super) fn check(
    a: &Arrays<'_>,
    episode_count: usize,
    expect: &RolloutExpect,
) -> Result<(), WireError> {
    within("obs", a.obs, -OBS_BOUND, OBS_BOUND)?;
    match expect.discrete_actions {
        Some(n) => integers("act", a.act, 0, n.saturating_sub(1) as u64)?,
        None => within("act", a.act, -ACT_BOUND, ACT_BOUND)?,
    }
    within("logp", a.logp, LOGP_MIN, LOGP_MAX)?;
    within("reward", a.reward, -REWARD_BOUND, REWARD_BOUND)?;
    within("task_reward", a.task_reward, -REWARD_BOUND, REWARD_BOUND)?;
    let ended = flags(a.terminated, a.truncated)?;
    within("final_obs", a.final_obs, -OBS_BOUND, OBS_BOUND)?;
    // Unused records hold what an earlier batch left in the buffer: finite and bounded too.
    within("episodes", a.episodes, -RETURN_BOUND, RETURN_BOUND)?;
    if episode_count != ended {
        return Err(WireError::Size {
            message: MESSAGE,
            field: "episode_count (one record per ended episode)",
            got: episode_count,
            expected: ended,
        });
    }
    let lengths = a.episodes.iter().skip(1).step_by(EPISODE_RECORD);
    let max_steps = expect.max_episode_steps as u64;
    if let Some((k, &value)) = lengths
        .take(episode_count)
        .enumerate()
        .find(|(_, &v)| !is_integer_in(v, 1.0, max_steps as f32))
    {
        return Err(WireError::Integer {
            message: MESSAGE,
            array: "episodes",
            index: k * EPISODE_RECORD + 1,
            value,
            low: 1,
            high: max_steps,
        });
    }
    Ok(())
}

/// Every value of `values` in `[low, high]` (so finite), or the first that is not.
fn within(array: &'static str, values: &[f32], low: f32, high: f32) -> Result<(), WireError> {
    let inside = |v: f32| (v >= low) & (v <= high);
    let Some(index) = first_failing(values, inside) else {
        return Ok(());
    };
    let value = values[index];
    Err(if value.is_finite() {
        WireError::OutOfRange {
            message: MESSAGE,
            array,
            index,
            value,
            low,
            high,
        }
    } else {
        WireError::NotFinite {
            message: MESSAGE,
            array,
            index,
            value,
        }
    })
}

/// Every value of `values` a whole number in `low..=high`, or the first that is not.
fn integers(array: &'static str, values: &[f32], low: u64, high: u64) -> Result<(), WireError> {
    let (lo, hi) = (low as f32, high as f32);
    let Some(index) = first_failing(values, |v| is_integer_in(v, lo, hi)) else {
        return Ok(());
    };
    Err(WireError::Integer {
        message: MESSAGE,
        array,
        index,
        value: values[index],
        low,
        high,
    })
}

/// Both flag arrays (of equal length) hold only 0 or 1; returns the number of steps where
/// either is set, i.e. of ended episodes.
fn flags(terminated: &[f32], truncated: &[f32]) -> Result<usize, WireError> {
    let is_flag = |v: f32| (v == 0.0) | (v == 1.0);
    let mut valid = true;
    let mut ended = 0usize;
    for (&a, &b) in terminated.iter().zip(truncated) {
        valid &= is_flag(a) & is_flag(b);
        ended += usize::from((a == 1.0) | (b == 1.0));
    }
    if valid {
        return Ok(ended);
    }
    for (array, values) in [("terminated", terminated), ("truncated", truncated)] {
        if let Some(index) = values.iter().position(|&v| !is_flag(v)) {
            return Err(WireError::Flag {
                message: MESSAGE,
                array,
                index,
                value: values[index],
            });
        }
    }
    Ok(ended)
}

fn is_integer_in(v: f32, low: f32, high: f32) -> bool {
    (v >= low) & (v <= high) & (v.trunc() == v)
}

/// The index of the first value for which `ok` is false; chunks are folded branch-free.
#[inline(always)]
fn first_failing(values: &[f32], ok: impl Fn(f32) -> bool) -> Option<usize> {
    for (c, chunk) in values.chunks(CHUNK).enumerate() {
        if !chunk.iter().fold(true, |all, &v| all & ok(v)) {
            let i = chunk.iter().position(|&v| !ok(v))?;
            return Some(c * CHUNK + i);
        }
    }
    None
}
