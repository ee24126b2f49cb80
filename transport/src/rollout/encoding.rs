//! A rollout on Zenoh: one byte string, the header then the body's `f32`s, all little-endian.

use super::header::MESSAGE;
use super::{RolloutHeader, ROLLOUT_HEADER_BYTES};
use crate::WireError;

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
/// has to pass [`RolloutBatch::parse`](super::RolloutBatch::parse).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::fixtures::{filled, layout, EXPECT};
    use crate::rollout::RolloutBatch;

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
}
