//! `RolloutBatch`: `T` steps of `E` envs from one actor, as one `#[repr(C)]` header and one
//! flat `f32` body in structure-of-arrays order (see [`RolloutLayout`]).
//!
//! The same layout travels over iceoryx2 (header as the user header, body as the loaned
//! `[f32]` slice) and over Zenoh (header bytes, then body bytes, little-endian).

use iceoryx2::prelude::ZeroCopySend;

use crate::weights::{Reader, Writer};
use crate::WireError;

/// Magic number of a rollout header: `"LLRB"` read as a little-endian `u32`.
pub const ROLLOUT_MAGIC: u32 = u32::from_le_bytes(*b"LLRB");
/// Format version of the rollout layout; bump it whenever the layout changes.
pub const ROLLOUT_FORMAT_VERSION: u32 = 2;

const MESSAGE: &str = "RolloutBatch";

/// Floats per finished-episode record: task return, length, return of the optimised reward.
pub const EPISODE_RECORD: usize = 3;

/// The fixed-size header in front of a rollout body.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("llpm::RolloutHeader")]
pub struct RolloutHeader {
    /// [`ROLLOUT_MAGIC`].
    pub magic: u32,
    /// [`ROLLOUT_FORMAT_VERSION`].
    pub format_version: u32,
    /// The training run this batch belongs to.
    pub run_id: u64,
    /// The policy weights version the actions were sampled with.
    pub policy_version: u64,
    /// Sequence number of this batch among the actor's batches (starts at 0).
    pub batch_seq: u64,
    /// The actor that collected the batch.
    pub actor_id: u32,
    /// `T`: steps per env.
    pub steps: u32,
    /// `E`: envs.
    pub envs: u32,
    /// Observation width.
    pub obs_dim: u32,
    /// Action width (1 for a discrete action index).
    pub act_dim: u32,
    /// Number of finished-episode records used in the body (at most `T·E`).
    pub episode_count: u32,
    /// How many times the actor's slot was restarted before this process (0 at first).
    pub incarnation: u32,
    /// Zero.
    pub reserved: u32,
}

/// Bytes of an encoded [`RolloutHeader`].
pub const ROLLOUT_HEADER_BYTES: usize = 4 + 4 + 8 + 8 + 8 + 4 * 8;

impl RolloutHeader {
    /// A header for a batch of `layout`'s shape, with no finished episodes yet.
    pub fn new(run_id: u64, actor_id: u32, policy_version: u64, layout: RolloutLayout) -> Self {
        Self {
            magic: ROLLOUT_MAGIC,
            format_version: ROLLOUT_FORMAT_VERSION,
            run_id,
            policy_version,
            batch_seq: 0,
            actor_id,
            steps: layout.steps as u32,
            envs: layout.envs as u32,
            obs_dim: layout.obs_dim as u32,
            act_dim: layout.act_dim as u32,
            episode_count: 0,
            incarnation: 0,
            reserved: 0,
        }
    }

    /// Little-endian encoding, for Zenoh.
    pub fn to_bytes(&self) -> [u8; ROLLOUT_HEADER_BYTES] {
        let mut out = [0u8; ROLLOUT_HEADER_BYTES];
        let mut w = Writer(&mut out, 0);
        w.u32(self.magic);
        w.u32(self.format_version);
        w.u64(self.run_id);
        w.u64(self.policy_version);
        w.u64(self.batch_seq);
        for v in [
            self.actor_id,
            self.steps,
            self.envs,
            self.obs_dim,
            self.act_dim,
            self.episode_count,
            self.incarnation,
            self.reserved,
        ] {
            w.u32(v);
        }
        out
    }

    /// Decodes [`Self::to_bytes`].
    ///
    /// # Errors
    /// [`WireError::Size`] if `bytes` is shorter than a header.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::header(bytes, ROLLOUT_HEADER_BYTES, MESSAGE)?;
        Ok(Self {
            magic: r.u32(),
            format_version: r.u32(),
            run_id: r.u64(),
            policy_version: r.u64(),
            batch_seq: r.u64(),
            actor_id: r.u32(),
            steps: r.u32(),
            envs: r.u32(),
            obs_dim: r.u32(),
            act_dim: r.u32(),
            episode_count: r.u32(),
            incarnation: r.u32(),
            reserved: r.u32(),
        })
    }

    /// The body layout the header describes.
    pub fn layout(&self) -> RolloutLayout {
        RolloutLayout {
            steps: self.steps as usize,
            envs: self.envs as usize,
            obs_dim: self.obs_dim as usize,
            act_dim: self.act_dim as usize,
        }
    }
}

/// Encodes a rollout as one byte string for Zenoh: header, then the body's `f32`s, all
/// little-endian.
pub fn encode_rollout(header: &RolloutHeader, body: &[f32], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(ROLLOUT_HEADER_BYTES + body.len() * 4);
    out.extend_from_slice(&header.to_bytes());
    for v in body {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decodes [`encode_rollout`]'s bytes into a header and `body` (resized); the result still
/// has to pass [`RolloutBatch::parse`].
///
/// # Errors
/// [`WireError::Size`] for a message shorter than a header or a body that is not whole `f32`s.
pub fn decode_rollout(bytes: &[u8], body: &mut Vec<f32>) -> Result<RolloutHeader, WireError> {
    let header = RolloutHeader::from_bytes(bytes)?;
    let rest = &bytes[ROLLOUT_HEADER_BYTES..];
    if !rest.len().is_multiple_of(4) {
        return Err(WireError::Size {
            message: MESSAGE,
            field: "body bytes (a multiple of 4)",
            got: rest.len(),
            expected: rest.len() / 4 * 4,
        });
    }
    body.clear();
    body.extend(
        rest.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
    );
    Ok(header)
}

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
    fn lengths(&self) -> [usize; 9] {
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
        if header.magic != ROLLOUT_MAGIC {
            return Err(WireError::Magic {
                message: MESSAGE,
                got: header.magic,
                expected: ROLLOUT_MAGIC,
            });
        }
        if header.format_version != ROLLOUT_FORMAT_VERSION {
            return Err(WireError::Version {
                message: MESSAGE,
                got: header.format_version,
                expected: ROLLOUT_FORMAT_VERSION,
            });
        }
        if header.run_id != expect.run_id {
            return Err(WireError::RunId {
                message: MESSAGE,
                got: header.run_id,
                expected: expect.run_id,
            });
        }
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

    fn layout() -> RolloutLayout {
        RolloutLayout {
            steps: 3,
            envs: 2,
            obs_dim: 4,
            act_dim: 1,
        }
    }

    fn filled(layout: &RolloutLayout) -> (RolloutHeader, Vec<f32>) {
        let mut body = vec![0.0; layout.body_len()];
        let arrays = RolloutBatchMut::new(&mut body, layout);
        for (i, v) in arrays.obs.iter_mut().enumerate() {
            *v = i as f32;
        }
        arrays.terminated[5] = 1.0;
        arrays.episodes[..3].copy_from_slice(&[-7.5, 4.0, 1.5]);
        let mut header = RolloutHeader::new(9, 1, 3, *layout);
        header.episode_count = 1;
        (header, body)
    }

    const EXPECT: RolloutExpect = RolloutExpect {
        run_id: 9,
        obs_dim: 4,
        act_dim: 1,
    };

    #[test]
    fn zenoh_encoding_round_trips_and_truncation_is_refused() {
        let layout = layout();
        let (mut header, body) = filled(&layout);
        header.incarnation = 2;
        header.batch_seq = 11;
        let mut bytes = Vec::new();
        encode_rollout(&header, &body, &mut bytes);
        assert_eq!(bytes.len(), ROLLOUT_HEADER_BYTES + 4 * body.len());
        let mut back = Vec::new();
        assert_eq!(decode_rollout(&bytes, &mut back).unwrap(), header);
        assert_eq!(back, body);
        assert!(RolloutBatch::parse(header, &back, &EXPECT).is_ok());
        // A cut inside the header or mid-float is a size error; a cut at a float boundary
        // decodes but fails the body length check.
        for cut in [0, ROLLOUT_HEADER_BYTES - 1, bytes.len() - 2] {
            assert!(matches!(
                decode_rollout(&bytes[..cut], &mut back),
                Err(WireError::Size { .. })
            ));
        }
        let h = decode_rollout(&bytes[..bytes.len() - 4], &mut back).unwrap();
        let err = RolloutBatch::parse(h, &back, &EXPECT).unwrap_err();
        assert!(err.to_string().contains("body length"), "{err}");
    }

    #[test]
    fn body_length_adds_every_array() {
        // obs 4·2·4 + act 3·2 + five T·E arrays + final_obs 3·2·4 + episodes 3·2·3
        assert_eq!(layout().body_len(), 32 + 6 + 5 * 6 + 24 + 18);
    }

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
