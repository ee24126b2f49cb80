//! `WeightsMsg`: one weights version from the learner to the actors — the resolved run
//! config (TOML), the policy and the reward model (both safetensors), with a SHA-256 over them
//! and the learner's ed25519 signature over the header ([`crate::signing`]).
//!
//! On iceoryx2 the [`WeightsHeader`] is the user header and the three parts, back to back, are
//! the `[u8]` payload; on Zenoh the same header is encoded in front of them ([`encode`]).

#[cfg(feature = "shm")]
use iceoryx2::prelude::ZeroCopySend;
use sha2::{Digest, Sha256};

use crate::signing::SIGNATURE_BYTES;
use crate::wire::{Preamble, Reader, Writer};
use crate::WireError;

/// Magic number of a weights header: `"LLWT"` read as a little-endian `u32`.
pub const WEIGHTS_MAGIC: u32 = u32::from_le_bytes(*b"LLWT");
/// Format version of the weights message (2: with a signature).
pub const WEIGHTS_FORMAT_VERSION: u32 = 2;
/// Upper bound on one weights message body, to reject absurd headers before allocating.
pub const MAX_WEIGHTS_BYTES: u64 = 1 << 30;

const MESSAGE: &str = "WeightsMsg";

/// What a weights message asks of the actors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum WeightsKind {
    /// Collect with these weights.
    Weights = 1,
    /// The run is over: finish and exit.
    Shutdown = 2,
    /// A policy for a robot car (`llpm push`): `run_id` is the car's id, `version` the policy's
    /// version, `request` bit 0 allows a rollback; the parts are the car descriptor (JSON), the
    /// policy (safetensors) and nothing. Actors refuse it.
    CarPolicy = 3,
}

/// The fixed-size header of a weights message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "shm",
    derive(ZeroCopySend),
    type_name("llpm::WeightsHeaderV2")
)]
pub struct WeightsHeader {
    /// [`WEIGHTS_MAGIC`].
    pub magic: u32,
    /// [`WEIGHTS_FORMAT_VERSION`].
    pub format_version: u32,
    /// The training run.
    pub run_id: u64,
    /// Policy version: PPO updates done so far.
    pub version: u64,
    /// Collection request number: the learner bumps it to ask for more batches of the same
    /// version (after an actor died, or when batches stop arriving).
    pub request: u64,
    /// [`WeightsKind`] as a number.
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
    /// Bytes of the run config TOML.
    pub config_len: u64,
    /// Bytes of the policy safetensors.
    pub policy_len: u64,
    /// Bytes of the reward-model safetensors.
    pub reward_len: u64,
    /// SHA-256 of the body (config, policy, reward).
    pub sha256: [u8; 32],
    /// ed25519 signature of the learner over the fields above (see [`crate::signing`]);
    /// zero until [`WeightsSigner::sign`](crate::signing::WeightsSigner::sign).
    pub signature: [u8; SIGNATURE_BYTES],
}

impl Default for WeightsHeader {
    fn default() -> Self {
        Self {
            magic: 0,
            format_version: 0,
            run_id: 0,
            version: 0,
            request: 0,
            kind: 0,
            reserved: 0,
            config_len: 0,
            policy_len: 0,
            reward_len: 0,
            sha256: [0; 32],
            signature: [0; SIGNATURE_BYTES],
        }
    }
}

/// Bytes of an encoded [`WeightsHeader`] up to its signature: what the signature covers.
pub const WEIGHTS_SIGNED_BYTES: usize = 4 + 4 + 8 + 8 + 8 + 4 + 4 + 8 + 8 + 8 + 32;
/// Bytes of an encoded [`WeightsHeader`].
pub const WEIGHTS_HEADER_BYTES: usize = WEIGHTS_SIGNED_BYTES + SIGNATURE_BYTES;

impl WeightsHeader {
    /// The header of a message with these parts, unsigned; the hash is computed here.
    pub fn new(
        run_id: u64,
        version: u64,
        request: u64,
        kind: WeightsKind,
        parts: [&[u8]; 3],
    ) -> Self {
        let mut hash = Sha256::new();
        for part in parts {
            hash.update(part);
        }
        Self {
            magic: WEIGHTS_MAGIC,
            format_version: WEIGHTS_FORMAT_VERSION,
            run_id,
            version,
            request,
            kind: kind as u32,
            reserved: 0,
            config_len: parts[0].len() as u64,
            policy_len: parts[1].len() as u64,
            reward_len: parts[2].len() as u64,
            sha256: hash.finalize().into(),
            signature: [0; SIGNATURE_BYTES],
        }
    }

    /// Bytes of the body the header describes.
    pub fn body_len(&self) -> u64 {
        self.config_len
            .saturating_add(self.policy_len)
            .saturating_add(self.reward_len)
    }

    /// Little-endian encoding, for Zenoh.
    pub fn to_bytes(&self) -> [u8; WEIGHTS_HEADER_BYTES] {
        let mut out = [0u8; WEIGHTS_HEADER_BYTES];
        let mut w = Writer(&mut out, 0);
        w.u32(self.magic);
        w.u32(self.format_version);
        w.u64(self.run_id);
        w.u64(self.version);
        w.u64(self.request);
        w.u32(self.kind);
        w.u32(self.reserved);
        w.u64(self.config_len);
        w.u64(self.policy_len);
        w.u64(self.reward_len);
        w.bytes(&self.sha256);
        w.bytes(&self.signature);
        out
    }

    /// Decodes [`Self::to_bytes`].
    ///
    /// # Errors
    /// [`WireError::Size`] if `bytes` is shorter than a header.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::header(bytes, WEIGHTS_HEADER_BYTES, MESSAGE)?;
        Ok(Self {
            magic: r.u32(),
            format_version: r.u32(),
            run_id: r.u64(),
            version: r.u64(),
            request: r.u64(),
            kind: r.u32(),
            reserved: r.u32(),
            config_len: r.u64(),
            policy_len: r.u64(),
            reward_len: r.u64(),
            sha256: r.bytes(),
            signature: r.bytes(),
        })
    }
}

/// A received weights message, validated, borrowing its body.
#[derive(Debug, Clone, Copy)]
pub struct WeightsMsg<'a> {
    /// The header.
    pub header: WeightsHeader,
    /// What the message asks.
    pub kind: WeightsKind,
    /// The resolved run config, TOML.
    pub config: &'a str,
    /// The policy, safetensors.
    pub policy: &'a [u8],
    /// The reward model, safetensors.
    pub reward: &'a [u8],
}

impl<'a> WeightsMsg<'a> {
    /// Validates magic, version, run id (when `run_id` is given), kind, part lengths against
    /// the body, the SHA-256 and the config's UTF-8. The signature is the receiver's to check
    /// first, with [`Trust::verify`](crate::signing::Trust::verify).
    ///
    /// # Errors
    /// A [`WireError`] naming the field at fault.
    pub fn parse(
        header: WeightsHeader,
        body: &'a [u8],
        run_id: Option<u64>,
    ) -> Result<Self, WireError> {
        let preamble = Preamble {
            magic: header.magic,
            format_version: header.format_version,
            run_id: header.run_id,
        };
        preamble.check(MESSAGE, WEIGHTS_MAGIC, WEIGHTS_FORMAT_VERSION, run_id)?;
        let kind = match header.kind {
            1 => WeightsKind::Weights,
            2 => WeightsKind::Shutdown,
            3 => WeightsKind::CarPolicy,
            got => {
                return Err(WireError::Size {
                    message: MESSAGE,
                    field: "kind (1 weights, 2 shutdown, 3 car policy)",
                    got: got as usize,
                    expected: 1,
                })
            }
        };
        let len = header.body_len();
        if len > MAX_WEIGHTS_BYTES || len != body.len() as u64 {
            return Err(WireError::Size {
                message: MESSAGE,
                field: "body length (config + policy + reward)",
                got: body.len(),
                expected: len.min(usize::MAX as u64) as usize,
            });
        }
        let digest: [u8; 32] = Sha256::digest(body).into();
        if digest != header.sha256 {
            return Err(WireError::Checksum { message: MESSAGE });
        }
        let (config, rest) = body.split_at(header.config_len as usize);
        let (policy, reward) = rest.split_at(header.policy_len as usize);
        let config = std::str::from_utf8(config).map_err(|_| WireError::Utf8 {
            message: MESSAGE,
            field: "config",
        })?;
        Ok(Self {
            header,
            kind,
            config,
            policy,
            reward,
        })
    }

    /// Splits an encoded message ([`encode`]) into header and body, then validates it.
    ///
    /// # Errors
    /// As [`Self::parse`], or [`WireError::Size`] for a message shorter than a header.
    pub fn decode(bytes: &'a [u8], run_id: Option<u64>) -> Result<Self, WireError> {
        let header = WeightsHeader::from_bytes(bytes)?;
        Self::parse(header, &bytes[WEIGHTS_HEADER_BYTES..], run_id)
    }
}

/// Encodes a weights message as one byte string: header, config, policy, reward.
pub fn encode(header: &WeightsHeader, parts: [&[u8]; 3], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&header.to_bytes());
    for part in parts {
        out.extend_from_slice(part);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message() -> Vec<u8> {
        let parts: [&[u8]; 3] = [b"seed = 3\n", &[1, 2, 3, 4, 5], &[9; 40]];
        let header = WeightsHeader::new(0xab, 7, 2, WeightsKind::Weights, parts);
        let mut out = Vec::new();
        encode(&header, parts, &mut out);
        out
    }

    #[test]
    fn round_trip_keeps_every_part() {
        let bytes = message();
        let msg = WeightsMsg::decode(&bytes, Some(0xab)).unwrap();
        assert_eq!(msg.kind, WeightsKind::Weights);
        assert_eq!((msg.header.version, msg.header.request), (7, 2));
        assert_eq!(msg.config, "seed = 3\n");
        assert_eq!(msg.policy, &[1, 2, 3, 4, 5]);
        assert_eq!(msg.reward, &[9; 40]);
    }

    #[test]
    fn every_flipped_body_byte_fails_the_checksum() {
        let good = message();
        for i in WEIGHTS_HEADER_BYTES..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            assert_eq!(
                WeightsMsg::decode(&bad, Some(0xab)).unwrap_err(),
                WireError::Checksum { message: MESSAGE },
                "byte {i}"
            );
        }
    }

    #[test]
    fn truncation_wrong_run_and_bad_magic_are_named() {
        let good = message();
        for cut in [0, 10, WEIGHTS_HEADER_BYTES, good.len() - 1] {
            let err = WeightsMsg::decode(&good[..cut], Some(0xab)).unwrap_err();
            assert!(matches!(err, WireError::Size { .. }), "{cut}: {err}");
        }
        let err = WeightsMsg::decode(&good, Some(0xac)).unwrap_err();
        assert!(err.to_string().contains("run id"), "{err}");
        let mut bad = good.clone();
        bad[0] = b'X';
        assert!(matches!(
            WeightsMsg::decode(&bad, None).unwrap_err(),
            WireError::Magic { .. }
        ));
        // A length that overflows the body is refused, not sliced.
        let mut header = WeightsHeader::from_bytes(&good).unwrap();
        header.policy_len = u64::MAX;
        assert!(matches!(
            WeightsMsg::parse(header, &good[WEIGHTS_HEADER_BYTES..], None).unwrap_err(),
            WireError::Size { .. }
        ));
    }
}
