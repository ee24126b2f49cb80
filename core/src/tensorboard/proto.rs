//! The protobuf messages of an event file, encoded by hand into a caller's buffer
//! (`tensorflow/core/util/event.proto`, `tensorflow/core/framework/summary.proto`):
//!
//! ```text
//! Event   { double wall_time = 1; int64 step = 2; oneof what { string file_version = 3;
//!           Summary summary = 5; } }
//! Summary { repeated Value value = 1; }
//! Value   { string tag = 1; oneof value { float simple_value = 2; Image image = 4; } }
//! Image   { int32 height = 1; int32 width = 2; int32 colorspace = 3;
//!           bytes encoded_image_string = 4; }
//! ```
//!
//! A message nested in another is written as its field key, its length and its bytes, so a
//! summary's values are encoded first into a buffer of their own.

/// Protobuf wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;
const FIXED32: u8 = 5;

fn key(out: &mut Vec<u8>, field: u8, wire: u8) {
    out.push((field << 3) | wire);
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn bytes_field(out: &mut Vec<u8>, field: u8, data: &[u8]) {
    key(out, field, LEN);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// Appends one `Summary.Value { tag, simple_value }` (as field 1 of a `Summary`) to `summary`.
pub fn scalar_value(summary: &mut Vec<u8>, tag: &str, value: f32) {
    let len = 1 + varint_len(tag.len() as u64) + tag.len() + 1 + 4;
    key(summary, 1, LEN);
    varint(summary, len as u64);
    bytes_field(summary, 1, tag.as_bytes());
    key(summary, 2, FIXED32);
    summary.extend_from_slice(&value.to_le_bytes());
}

/// The picture of an image summary.
#[derive(Debug, Clone, Copy)]
pub struct Image<'a> {
    /// Height in pixels.
    pub height: u32,
    /// Width in pixels.
    pub width: u32,
    /// 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA.
    pub colorspace: u32,
    /// The encoded picture (PNG).
    pub encoded: &'a [u8],
}

/// Appends one `Summary.Value { tag, image }` to `summary`.
pub fn image_value(summary: &mut Vec<u8>, tag: &str, image: &Image<'_>) {
    let int_len = |v: u32| 1 + varint_len(u64::from(v));
    let image_len = int_len(image.height)
        + int_len(image.width)
        + int_len(image.colorspace)
        + 1
        + varint_len(image.encoded.len() as u64)
        + image.encoded.len();
    let len =
        1 + varint_len(tag.len() as u64) + tag.len() + 1 + varint_len(image_len as u64) + image_len;
    key(summary, 1, LEN);
    varint(summary, len as u64);
    bytes_field(summary, 1, tag.as_bytes());
    key(summary, 4, LEN);
    varint(summary, image_len as u64);
    for (field, v) in [(1, image.height), (2, image.width), (3, image.colorspace)] {
        key(summary, field, VARINT);
        varint(summary, u64::from(v));
    }
    bytes_field(summary, 4, image.encoded);
}

/// Writes into `out` (cleared first) an `Event` at `wall_time` (Unix seconds) and `step`
/// holding `summary` (a `Summary`'s bytes, as [`scalar_value`] and [`image_value`] make them).
pub fn summary_event(out: &mut Vec<u8>, wall_time: f64, step: i64, summary: &[u8]) {
    out.clear();
    event_header(out, wall_time, step);
    bytes_field(out, 5, summary);
}

/// Writes into `out` (cleared first) the event that opens every event file:
/// `file_version = "brain.Event:2"`.
pub fn file_version_event(out: &mut Vec<u8>, wall_time: f64) {
    out.clear();
    event_header(out, wall_time, 0);
    bytes_field(out, 3, b"brain.Event:2");
}

fn event_header(out: &mut Vec<u8>, wall_time: f64, step: i64) {
    key(out, 1, FIXED64);
    out.extend_from_slice(&wall_time.to_le_bytes());
    key(out, 2, VARINT);
    // int64 is encoded as the two's-complement u64 (negative steps take 10 bytes).
    varint(out, step as u64);
}

fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_take_seven_bits_a_byte() {
        for (v, bytes) in [
            (0u64, vec![0u8]),
            (1, vec![1]),
            (127, vec![127]),
            (128, vec![0x80, 1]),
            (300, vec![0xAC, 0x02]),
        ] {
            let mut out = Vec::new();
            varint(&mut out, v);
            assert_eq!(out, bytes, "{v}");
            assert_eq!(varint_len(v), bytes.len(), "{v}");
        }
        assert_eq!(varint_len(u64::MAX), 10);
    }

    #[test]
    fn a_scalar_event_has_the_bytes_protobuf_gives_it() {
        let mut summary = Vec::new();
        scalar_value(&mut summary, "lr", 0.5);
        // Value { tag: "lr", simple_value: 0.5 } inside Summary.value (field 1).
        assert_eq!(summary, [0x0A, 9, 0x0A, 2, b'l', b'r', 0x15, 0, 0, 0, 0x3F]);
        let mut event = Vec::new();
        summary_event(&mut event, 2.0, 300, &summary);
        let mut expected = vec![0x09];
        expected.extend_from_slice(&2.0f64.to_le_bytes());
        expected.extend_from_slice(&[0x10, 0xAC, 0x02, 0x2A, 11]);
        expected.extend_from_slice(&summary);
        assert_eq!(event, expected);
    }

    #[test]
    fn an_image_value_nests_its_lengths() {
        let mut summary = Vec::new();
        let image = Image {
            height: 2,
            width: 3,
            colorspace: 4,
            encoded: &[7; 200],
        };
        image_value(&mut summary, "a", &image);
        // Value: key, len; tag; image key, len (2 bytes: 209), 6 bytes of ints, bytes key,
        // len (2 bytes: 200), the picture.
        let image_len = 6 + 1 + 2 + 200;
        assert_eq!(summary[0], 0x0A);
        assert_eq!(summary.len(), 1 + 2 + 3 + 1 + 2 + image_len);
        assert_eq!(&summary[6..9], &[0x22, 0xD1, 0x01]);
        assert_eq!(&summary[9..15], &[0x08, 2, 0x10, 3, 0x18, 4]);
    }
}
