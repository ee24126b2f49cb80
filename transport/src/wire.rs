//! What every decoder shares: little-endian field readers and writers, and the checks of the
//! fields each message starts with.

use crate::WireError;

pub(crate) struct Writer<'a>(pub &'a mut [u8], pub usize);

impl Writer<'_> {
    pub fn bytes(&mut self, b: &[u8]) {
        self.0[self.1..self.1 + b.len()].copy_from_slice(b);
        self.1 += b.len();
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
}

pub(crate) struct Reader<'a>(pub &'a [u8], pub usize);

impl<'a> Reader<'a> {
    /// A reader of a header of `len` bytes at the start of `bytes`, or a size error naming
    /// `message` if `bytes` is shorter.
    pub fn header(bytes: &'a [u8], len: usize, message: &'static str) -> Result<Self, WireError> {
        if bytes.len() < len {
            return Err(WireError::Size {
                message,
                field: "message length",
                got: bytes.len(),
                expected: len,
            });
        }
        Ok(Reader(bytes, 0))
    }

    pub fn bytes<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.0[self.1..self.1 + N]);
        self.1 += N;
        out
    }
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.bytes())
    }
}

/// The fields every llpm message starts with, as a header holds them.
pub(crate) struct Preamble {
    pub magic: u32,
    pub format_version: u32,
    pub run_id: u64,
}

impl Preamble {
    /// Checks, in this order, the magic, the format version and (when `run_id` is given) the
    /// run id of a `message` against what this build expects.
    pub fn check(
        &self,
        message: &'static str,
        magic: u32,
        format_version: u32,
        run_id: Option<u64>,
    ) -> Result<(), WireError> {
        if self.magic != magic {
            return Err(WireError::Magic {
                message,
                got: self.magic,
                expected: magic,
            });
        }
        if self.format_version != format_version {
            return Err(WireError::Version {
                message,
                got: self.format_version,
                expected: format_version,
            });
        }
        match run_id {
            Some(expected) if self.run_id != expected => Err(WireError::RunId {
                message,
                got: self.run_id,
                expected,
            }),
            _ => Ok(()),
        }
    }
}
