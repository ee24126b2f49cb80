//! [`Payload`]: a received zenoh message as the callbacks see it.

use std::fmt;

use zenoh::bytes::ZBytes;

/// A received payload, possibly in fragments.
#[derive(Clone, Copy)]
pub struct Payload<'a> {
    bytes: &'a ZBytes,
}

impl fmt::Debug for Payload<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Payload")
            .field("len", &self.len())
            .field("slices", &self.slices().count())
            .finish()
    }
}

impl<'a> Payload<'a> {
    pub(super) fn new(bytes: &'a ZBytes) -> Self {
        Self { bytes }
    }

    /// Total length in bytes.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether the payload is empty.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Copies the payload into `out` (resized to len), reading fragment by fragment.
    pub fn copy_into(&self, out: &mut Vec<u8>) {
        out.clear();
        out.reserve(self.len());
        for slice in self.slices() {
            out.extend_from_slice(slice);
        }
    }

    /// The payload's fragments, in order.
    pub fn slices(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        self.bytes.slices()
    }

    /// The payload as a new vector.
    pub fn to_vec(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.copy_into(&mut out);
        out
    }
}
