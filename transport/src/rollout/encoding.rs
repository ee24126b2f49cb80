//! A rollout on Zenoh: one byte string, the header then the body's `f32`s, all little-endian.

use super::header::{MESSAGE, ROLLOUT_FORMAT_VERSION, ROLLOUT_MAGIC};
use super::{RolloutHeader, ROLLOUT_HEADER_BYTES};
use crate::wire::Preamble;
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
/// Before `body` is touched, the header's magic and format version are checked, its sizes
/// are held to the [limits](super::limits) and the message must be exactly as long as
/// they say, so nothing is allocated that the header's checked sizes and the bytes
/// received do not both justify.
///
/// # Errors
/// [`WireError::Size`] for a message shorter than a header or whose body is not the length
/// the header gives, [`WireError::Magic`] or [`WireError::Version`] for another message
/// kind, [`WireError::Limit`] for header sizes out of range.
pub fn decode_rollout(bytes: &[u8], body: &mut Vec<f32>) -> Result<RolloutHeader, WireError> {
    let header = RolloutHeader::from_bytes(bytes)?;
    let preamble = Preamble {
        magic: header.magic,
        format_version: header.format_version,
        run_id: header.run_id,
    };
    preamble.check(MESSAGE, ROLLOUT_MAGIC, ROLLOUT_FORMAT_VERSION, None)?;
    let body_len = header.layout().check()?;
    let rest = &bytes[ROLLOUT_HEADER_BYTES..];
    // `check` bounds `body_len` by MAX_BODY_BYTES / 4, so the product cannot overflow.
    if rest.len() != body_len * 4 {
        return Err(WireError::Size {
            message: MESSAGE,
            field: "body bytes",
            got: rest.len(),
            expected: body_len * 4,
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
        // A cut anywhere, or one byte more, is a size error.
        for len in [
            0,
            ROLLOUT_HEADER_BYTES - 1,
            ROLLOUT_HEADER_BYTES,
            bytes.len() - 4,
        ] {
            let err = decode_rollout(&bytes[..len], &mut back).unwrap_err();
            assert!(matches!(err, WireError::Size { .. }), "{err}");
        }
        bytes.push(0);
        let err = decode_rollout(&bytes, &mut back).unwrap_err();
        assert!(err.to_string().contains("body bytes is"), "{err}");
    }
}
