//! CDR, the byte encoding of ROS 2 messages (OMG XCDR version 1, "plain CDR", as rmw_zenoh
//! and every DDS middleware put it on the wire): a 4-byte encapsulation header (`00 01 00 00`
//! for little-endian, `00 00 00 00` for big-endian), then each field in declaration order,
//! every primitive aligned to its own size (at most 8) counted from the byte after the header;
//! a string is a `u32` length that counts its terminating zero, the bytes, and the zero.
//!
//! [`CdrReader`] reads untrusted bytes: every read checks the room left with checked
//! arithmetic, a string is bounded before it is looked at, and each error names the message
//! and the field. [`CdrWriter`] writes little-endian into a buffer it reuses.

use std::fmt;

/// Bytes of the encapsulation header.
pub const CDR_HEADER_BYTES: usize = 4;
/// Encapsulation of little-endian plain CDR (`CDR_LE`), as ROS 2 writes it.
const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Encapsulation of big-endian plain CDR (`CDR_BE`).
const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Padding a writer may leave after the last field (to the next multiple of 8).
const MAX_TRAILING_BYTES: usize = 7;

/// Why bytes are not the message expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Not one of the two plain-CDR encapsulations.
    #[error("{message}: encapsulation header {got:02x?}, expected 00 01 00 00 (CDR little-endian) or 00 00 00 00 (big-endian)")]
    Encapsulation {
        /// The message type.
        message: &'static str,
        /// The first bytes.
        got: Vec<u8>,
    },
    /// Longer than any message of the type can be (refused before it is read).
    #[error("{message}: {len} bytes, expected at most {max}")]
    TooLong {
        /// The message type.
        message: &'static str,
        /// Its length.
        len: usize,
        /// The bound.
        max: usize,
    },
    /// The field does not fit in what is left.
    #[error("{message}: `{field}` needs {needed} bytes at offset {at}, the message has {len}")]
    Truncated {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// Bytes the field takes (with its alignment).
        needed: usize,
        /// Where it starts (after the header).
        at: usize,
        /// Bytes after the header.
        len: usize,
    },
    /// A string longer than this reader takes.
    #[error("{message}: `{field}` is a string of {len} bytes, expected at most {max}")]
    StringLength {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// Its length (terminator included).
        len: u64,
        /// The bound.
        max: usize,
    },
    /// A string without its terminating zero, or with a zero inside.
    #[error("{message}: `{field}` is not a zero-terminated string")]
    StringTerminator {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
    },
    /// More bytes after the last field than alignment padding.
    #[error("{message}: {extra} bytes after the last field, expected at most {MAX_TRAILING_BYTES} of padding")]
    Trailing {
        /// The message type.
        message: &'static str,
        /// Bytes left.
        extra: usize,
    },
}

/// Reads one message out of untrusted bytes.
pub struct CdrReader<'a> {
    message: &'static str,
    body: &'a [u8],
    at: usize,
    little: bool,
}

impl fmt::Debug for CdrReader<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("CdrReader")
            .field("message", &self.message)
            .field("at", &self.at)
            .field("len", &self.body.len())
            .finish()
    }
}

impl<'a> CdrReader<'a> {
    /// A reader of `bytes`, a `message` (its type, for errors) after checking the header.
    ///
    /// # Errors
    /// [`CdrError::Encapsulation`] for a short or unknown header.
    pub fn new(message: &'static str, bytes: &'a [u8]) -> Result<Self, CdrError> {
        let header = bytes.get(..CDR_HEADER_BYTES);
        let little = match header.map(|h| [h[0], h[1]]) {
            Some(CDR_LE) => true,
            Some(CDR_BE) => false,
            _ => {
                return Err(CdrError::Encapsulation {
                    message,
                    got: bytes.iter().take(CDR_HEADER_BYTES).copied().collect(),
                })
            }
        };
        Ok(Self {
            message,
            body: &bytes[CDR_HEADER_BYTES..],
            at: 0,
            little,
        })
    }

    /// The next `N` bytes after aligning to `N`, in the message's byte order as read.
    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let pad = (N - self.at % N) % N;
        let start = self.at.checked_add(pad);
        let end = start.and_then(|s| s.checked_add(N));
        match (start, end) {
            (Some(start), Some(end)) if end <= self.body.len() => {
                let mut out = [0u8; N];
                out.copy_from_slice(&self.body[start..end]);
                if !self.little {
                    out.reverse();
                }
                self.at = end;
                Ok(out)
            }
            _ => Err(CdrError::Truncated {
                message: self.message,
                field,
                needed: pad + N,
                at: self.at,
                len: self.body.len(),
            }),
        }
    }

    /// A `float64`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        self.take::<8>(field).map(f64::from_le_bytes)
    }

    /// A `float32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn f32(&mut self, field: &'static str) -> Result<f32, CdrError> {
        self.take::<4>(field).map(f32::from_le_bytes)
    }

    /// An `int32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.take::<4>(field).map(i32::from_le_bytes)
    }

    /// A `uint32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        self.take::<4>(field).map(u32::from_le_bytes)
    }

    /// A string of at most `max` bytes (terminator included), returned without its zero. A
    /// length of 0 (written by some encoders for "") is read as "".
    ///
    /// # Errors
    /// [`CdrError::StringLength`] beyond `max`, [`CdrError::Truncated`], or
    /// [`CdrError::StringTerminator`].
    pub fn string(&mut self, field: &'static str, max: usize) -> Result<&'a [u8], CdrError> {
        let len = self.u32(field)?;
        let len_usize = usize::try_from(len).unwrap_or(usize::MAX);
        if len_usize > max {
            return Err(CdrError::StringLength {
                message: self.message,
                field,
                len: u64::from(len),
                max,
            });
        }
        if len_usize == 0 {
            return Ok(&[]);
        }
        let end = self
            .at
            .checked_add(len_usize)
            .filter(|&e| e <= self.body.len());
        let Some(end) = end else {
            return Err(CdrError::Truncated {
                message: self.message,
                field,
                needed: len_usize,
                at: self.at,
                len: self.body.len(),
            });
        };
        let bytes = &self.body[self.at..end];
        let (text, zero) = bytes.split_at(len_usize - 1);
        if zero != [0] || text.contains(&0) {
            return Err(CdrError::StringTerminator {
                message: self.message,
                field,
            });
        }
        self.at = end;
        Ok(text)
    }

    /// Checks that nothing but padding is left.
    ///
    /// # Errors
    /// [`CdrError::Trailing`].
    pub fn finish(self) -> Result<(), CdrError> {
        let extra = self.body.len() - self.at;
        if extra > MAX_TRAILING_BYTES {
            return Err(CdrError::Trailing {
                message: self.message,
                extra,
            });
        }
        Ok(())
    }
}

/// Writes one little-endian message into a buffer reused from message to message.
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// Starts a message: clears the buffer and writes the `CDR_LE` header.
    pub fn begin(&mut self) -> &mut Self {
        self.buf.clear();
        self.buf.extend_from_slice(&[CDR_LE[0], CDR_LE[1], 0, 0]);
        self
    }

    fn align(&mut self, n: usize) {
        let at = self.buf.len() - CDR_HEADER_BYTES;
        let pad = (n - at % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// A `float64`.
    pub fn f64(&mut self, value: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// A `float32`.
    pub fn f32(&mut self, value: f32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, value: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// A `uint32`.
    pub fn u32(&mut self, value: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// A string (its length counts the terminating zero, which is written too).
    ///
    /// # Panics
    /// If `text` is 4 GiB or more, or holds a zero byte (programmer error: the writer's
    /// strings are the car's own names).
    pub fn string(&mut self, text: &str) -> &mut Self {
        assert!(!text.as_bytes().contains(&0), "a CDR string holds no zero");
        let len = u32::try_from(text.len() + 1).expect("a CDR string under 4 GiB");
        self.u32(len);
        self.buf.extend_from_slice(text.as_bytes());
        self.buf.push(0);
        self
    }

    /// The message written so far, header included.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_aligned_from_the_byte_after_the_header() {
        let mut w = CdrWriter::default();
        w.begin().u32(1).string("ab").f64(2.5).f32(-1.0);
        // u32 at 0, string length at 4, "ab\0" at 8..11, pad to 16, f64 at 16, f32 at 24.
        let b = w.bytes();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(b.len(), 4 + 28);
        assert_eq!(&b[4 + 4..4 + 8], &3u32.to_le_bytes());
        assert_eq!(&b[4 + 8..4 + 11], b"ab\0");
        assert_eq!(&b[4 + 16..4 + 24], &2.5f64.to_le_bytes());
        let mut r = CdrReader::new("T", b).unwrap();
        assert_eq!(r.u32("a").unwrap(), 1);
        assert_eq!(r.string("s", 16).unwrap(), b"ab");
        assert_eq!(r.f64("x").unwrap(), 2.5);
        assert_eq!(r.f32("y").unwrap(), -1.0);
        r.finish().unwrap();
    }

    #[test]
    fn big_endian_is_read_too() {
        let mut b = vec![0, 0, 0, 0];
        b.extend_from_slice(&7u32.to_be_bytes());
        b.extend_from_slice(&[0; 4]);
        b.extend_from_slice(&1.5f64.to_be_bytes());
        let mut r = CdrReader::new("T", &b).unwrap();
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("x").unwrap(), 1.5);
    }

    #[test]
    fn hostile_bytes_get_errors_naming_the_field() {
        assert!(matches!(
            CdrReader::new("T", &[0, 7, 0, 0]),
            Err(CdrError::Encapsulation { .. })
        ));
        assert!(CdrReader::new("T", &[0, 1]).is_err());
        let mut w = CdrWriter::default();
        w.begin().u32(u32::MAX);
        // A string claiming 4 GiB is refused before its bytes are looked at.
        let e = CdrReader::new("T", w.bytes())
            .unwrap()
            .string("header.frame_id", 256)
            .unwrap_err();
        assert!(e.to_string().contains("header.frame_id"), "{e}");
        assert!(matches!(e, CdrError::StringLength { .. }));
        // A string longer than the message.
        w.begin().u32(10);
        let e = CdrReader::new("T", w.bytes())
            .unwrap()
            .string("child_frame_id", 256)
            .unwrap_err();
        assert!(matches!(
            e,
            CdrError::Truncated {
                field: "child_frame_id",
                ..
            }
        ));
        // No terminator.
        let mut b = w.begin().u32(2).bytes().to_vec();
        b.extend_from_slice(b"ab");
        let e = CdrReader::new("T", &b)
            .unwrap()
            .string("s", 16)
            .unwrap_err();
        assert!(matches!(e, CdrError::StringTerminator { .. }));
        // A float past the end, and trailing bytes.
        let e = CdrReader::new("T", w.begin().u32(1).bytes())
            .unwrap()
            .f64("pose.x")
            .unwrap_err();
        assert!(
            e.to_string().contains("`pose.x` needs 8 bytes at offset 0"),
            "{e}"
        );
        let r = CdrReader::new("T", w.begin().f64(1.0).f64(2.0).bytes()).unwrap();
        assert!(matches!(
            r.finish(),
            Err(CdrError::Trailing { extra: 16, .. })
        ));
    }

    #[test]
    fn any_bytes_give_a_result_never_a_panic() {
        // Every prefix and every single-byte corruption of a valid message.
        let mut w = CdrWriter::default();
        w.begin().i32(3).u32(9).string("odom").f64(1.0).f64(2.0);
        let good = w.bytes().to_vec();
        let read = |b: &[u8]| -> Result<(), CdrError> {
            let mut r = CdrReader::new("T", b)?;
            r.i32("a")?;
            r.u32("b")?;
            r.string("s", 64)?;
            r.f64("x")?;
            r.f64("y")?;
            r.finish()
        };
        read(&good).unwrap();
        for n in 0..good.len() {
            assert!(read(&good[..n]).is_err(), "prefix {n}");
        }
        for i in 0..good.len() {
            for v in [0u8, 1, 0x7f, 0x80, 0xff] {
                let mut b = good.clone();
                b[i] = v;
                let _ = read(&b);
            }
        }
    }
}
