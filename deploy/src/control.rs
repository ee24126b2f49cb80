//! [`ControlMsg`]: an operator's signed e-stop or resume on `llpm/car/<id>/control`. A word
//! counts only when one of the car's trusted keys signed it, for this car, with a counter
//! higher than any the car took before (the counter is kept in the car's state directory, so
//! a captured word cannot be replayed, not even after a restart).
//!
//! Record (little-endian, 88 bytes): 0 `"LLCT"` · 4 u32 format = 1 · 8 u32 car id · 12 u32
//! word (1 estop, 2 resume) · 16 u64 counter · 24 ed25519 signature (64 bytes) over the
//! context `"llpm car control v1\0"` followed by bytes 0..24.

use llpm_transport::signing::{Trust, WeightsSigner, SIGNATURE_BYTES};

use crate::error::WireError;
use crate::wire::{Control, Put, Take, CAR_WIRE_FORMAT};

/// Magic of a control record: the bytes `"LLCT"`.
pub const CONTROL_MAGIC: [u8; 4] = *b"LLCT";
/// Bytes of an encoded [`ControlMsg`].
pub const CONTROL_BYTES: usize = SIGNED_BYTES + SIGNATURE_BYTES;
/// The signed part: magic, format, car, word, counter.
const SIGNED_BYTES: usize = 4 + 4 + 4 + 4 + 8;
/// What a control signature is over, before the record: never valid for a weights header.
const CONTEXT: &[u8] = b"llpm car control v1\0";

/// One signed control word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlMsg {
    /// The car it is for.
    pub car: u32,
    /// The word.
    pub word: Control,
    /// Higher than any counter the car took before (`llpm car-control`: ms since the epoch).
    pub counter: u64,
}

/// Why a control record was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlRejection {
    /// Not a control record (size, magic, format, word) — e.g. an unsigned plain word.
    #[error("{0} (a car takes only signed control records: `llpm car-control --key KEY`)")]
    Wire(#[from] WireError),
    /// No trusted key signed it.
    #[error("{0}")]
    Signature(llpm_transport::WireError),
    /// Signed for another car.
    #[error("control record for car {got}, this is car {expected}")]
    Car {
        /// The car it names.
        got: u32,
        /// This car.
        expected: u32,
    },
    /// Its counter is not higher than the last one taken: a replay.
    #[error("control counter {got} is not higher than {last}, the last one taken (a replay?)")]
    Replay {
        /// The record's counter.
        got: u64,
        /// The last counter the car took.
        last: u64,
    },
}

impl Control {
    fn code(self) -> u32 {
        match self {
            Control::EStop => 1,
            Control::Resume => 2,
        }
    }
}

impl ControlMsg {
    /// The signed record.
    pub fn sign(&self, signer: &WeightsSigner) -> [u8; CONTROL_BYTES] {
        let mut out = [0u8; CONTROL_BYTES];
        let mut w = Put(&mut out, 0);
        w.put(&CONTROL_MAGIC);
        w.put(&CAR_WIRE_FORMAT.to_le_bytes());
        w.put(&self.car.to_le_bytes());
        w.put(&self.word.code().to_le_bytes());
        w.put(&self.counter.to_le_bytes());
        let signature = signer.sign_record(CONTEXT, &out[..SIGNED_BYTES]);
        out[SIGNED_BYTES..].copy_from_slice(&signature);
        out
    }

    /// Checks a record for car `car` against `trust` — size, magic and format first, then the
    /// signature before any field is used, then the car and the word — and against `last`,
    /// the highest counter taken so far.
    ///
    /// # Errors
    /// The first [`ControlRejection`] met.
    pub fn verify(
        bytes: &[u8],
        car: u32,
        trust: &Trust,
        last: Option<u64>,
    ) -> Result<Self, ControlRejection> {
        let mut r = Take::new(bytes, CONTROL_BYTES, "control record", CONTROL_MAGIC)?;
        let mut signature = [0u8; SIGNATURE_BYTES];
        signature.copy_from_slice(&bytes[SIGNED_BYTES..]);
        trust
            .verify_record(
                "control record",
                CONTEXT,
                &bytes[..SIGNED_BYTES],
                &signature,
            )
            .map_err(ControlRejection::Signature)?;
        let got = r.u32();
        if got != car {
            return Err(ControlRejection::Car { got, expected: car });
        }
        let word = match r.u32() {
            1 => Control::EStop,
            2 => Control::Resume,
            other => {
                return Err(WireError::Control {
                    got: format!("word code {other}"),
                }
                .into())
            }
        };
        let counter = r.u64();
        if let Some(last) = last.filter(|&last| counter <= last) {
            return Err(ControlRejection::Replay { got: counter, last });
        }
        Ok(Self { car, word, counter })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn operator() -> WeightsSigner {
        WeightsSigner::from_seed([3; 32])
    }

    #[test]
    fn a_signed_word_verifies_once_for_its_car_and_anything_else_is_refused() {
        let key = operator();
        let trust = Trust::key(key.public());
        let msg = ControlMsg {
            car: 4,
            word: Control::Resume,
            counter: 10,
        };
        let bytes = msg.sign(&key);
        assert_eq!((bytes.len(), &bytes[..4]), (88, &b"LLCT"[..]));
        assert_eq!(ControlMsg::verify(&bytes, 4, &trust, Some(9)).unwrap(), msg);
        // The same record again (a replay), or an older one.
        let replay = ControlMsg::verify(&bytes, 4, &trust, Some(10)).unwrap_err();
        assert!(matches!(
            replay,
            ControlRejection::Replay { got: 10, last: 10 }
        ));
        // Another car.
        assert!(matches!(
            ControlMsg::verify(&bytes, 5, &trust, None).unwrap_err(),
            ControlRejection::Car {
                got: 4,
                expected: 5
            }
        ));
        // Another key, a changed word, a plain word.
        let other = Trust::key(WeightsSigner::from_seed([4; 32]).public());
        assert!(matches!(
            ControlMsg::verify(&bytes, 4, &other, None).unwrap_err(),
            ControlRejection::Signature(_)
        ));
        let mut flipped = bytes;
        flipped[12] = 1; // resume → estop, signature unchanged
        assert!(matches!(
            ControlMsg::verify(&flipped, 4, &trust, None).unwrap_err(),
            ControlRejection::Signature(_)
        ));
        let plain = ControlMsg::verify(b"resume", 4, &trust, None).unwrap_err();
        assert!(
            plain.to_string().contains("signed control records"),
            "{plain}"
        );
    }
}
