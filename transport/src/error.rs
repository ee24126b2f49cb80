//! Error types of llpm-transport: what a message on the wire can get wrong ([`WireError`]), and
//! what a medium can fail at, over all media ([`TransportError`], [`SendError`]).

use crate::net::NetError;
#[cfg(feature = "shm")]
use crate::shm::ShmError;

/// A message on the wire is malformed: it is counted, logged with this reason and dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// The magic number is not the one of this message kind.
    #[error("{message}: bad magic {got:#010x}, expected {expected:#010x}")]
    Magic {
        /// Message kind.
        message: &'static str,
        /// Magic found.
        got: u32,
        /// Magic expected.
        expected: u32,
    },
    /// The format version is not the one this build speaks.
    #[error("{message}: format version {got}, expected {expected}")]
    Version {
        /// Message kind.
        message: &'static str,
        /// Version found.
        got: u32,
        /// Version expected.
        expected: u32,
    },
    /// The message belongs to another run.
    #[error("{message}: run id {got:#x}, expected {expected:#x}")]
    RunId {
        /// Message kind.
        message: &'static str,
        /// Run id found.
        got: u64,
        /// Run id expected.
        expected: u64,
    },
    /// The header's sizes disagree with the payload or with the expected dimensions.
    #[error("{message}: {field} is {got}, expected {expected}")]
    Size {
        /// Message kind.
        message: &'static str,
        /// The header field or derived size at fault.
        field: &'static str,
        /// Value found.
        got: usize,
        /// Value expected.
        expected: usize,
    },
    /// A header size lies outside the range a receiver accepts (see the rollout limits).
    #[error("{message}: {field} is {got}, expected {low}..={high}")]
    Limit {
        /// Message kind.
        message: &'static str,
        /// The header field or derived size at fault.
        field: &'static str,
        /// Value found.
        got: u64,
        /// Least value accepted.
        low: u64,
        /// Greatest value accepted.
        high: u64,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{message}: `{array}` entry {index} is {value} (expected a finite value)")]
    NotFinite {
        /// Message kind.
        message: &'static str,
        /// The array holding it.
        array: &'static str,
        /// Flat index within the array.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A flag array holds a value other than 0 or 1.
    #[error("{message}: `{array}` entry {index} is {value} (expected 0 or 1)")]
    Flag {
        /// Message kind.
        message: &'static str,
        /// The array holding it.
        array: &'static str,
        /// Flat index within the array.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A finite value lies outside its documented bound.
    #[error(
        "{message}: `{array}` entry {index} is {value:e} (expected a value in [{low:e}, {high:e}])"
    )]
    OutOfRange {
        /// Message kind.
        message: &'static str,
        /// The array holding it.
        array: &'static str,
        /// Flat index within the array.
        index: usize,
        /// The value.
        value: f32,
        /// Least value accepted.
        low: f32,
        /// Greatest value accepted.
        high: f32,
    },
    /// A value that must be a whole number in a range (an action index, an episode length)
    /// is not one, or lies outside the range.
    #[error(
        "{message}: `{array}` entry {index} is {value} (expected an integer in {low}..={high})"
    )]
    Integer {
        /// Message kind.
        message: &'static str,
        /// The array holding it.
        array: &'static str,
        /// Flat index within the array.
        index: usize,
        /// The value.
        value: f32,
        /// Least value accepted.
        low: u64,
        /// Greatest value accepted.
        high: u64,
    },
    /// The SHA-256 of the body does not match the header's.
    #[error("{message}: SHA-256 of the body does not match the header")]
    Checksum {
        /// Message kind.
        message: &'static str,
    },
    /// No trusted key made the message's signature.
    #[error("{message}: the signature is not by the learner's key (checked against {trusted} trusted key(s))")]
    Signature {
        /// Message kind.
        message: &'static str,
        /// How many keys were tried.
        trusted: usize,
    },
    /// A text part is not UTF-8.
    #[error("{message}: `{field}` is not UTF-8")]
    Utf8 {
        /// Message kind.
        message: &'static str,
        /// The part at fault.
        field: &'static str,
    },
}

/// Why a medium failed, over all media: iceoryx2, Zenoh, or an in-process peer that is gone.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// An iceoryx2 service or port failed.
    #[cfg(feature = "shm")]
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The Zenoh layer failed.
    #[error(transparent)]
    Net(#[from] NetError),
    /// The other end of an in-process channel (or the zenoh subscriber feeding a source) is
    /// gone, and nothing it sent is left to read.
    #[error("transport: the {what} is gone")]
    Closed {
        /// The end that is gone, e.g. `rollout source`.
        what: &'static str,
    },
}

/// Why a rollout could not be sent.
#[derive(Debug, thiserror::Error)]
pub enum SendError<E> {
    /// The medium failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The function writing the body failed (the loaned body is released unsent).
    #[error("writing the rollout: {0}")]
    Write(E),
}

#[cfg(feature = "shm")]
impl<E> From<ShmError> for SendError<E> {
    fn from(err: ShmError) -> Self {
        Self::Transport(err.into())
    }
}

impl<E> From<NetError> for SendError<E> {
    fn from(err: NetError) -> Self {
        Self::Transport(err.into())
    }
}
