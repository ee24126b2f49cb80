//! The errors of the car runtime: malformed car records ([`WireError`]), why a policy update
//! was refused ([`Rejection`]), and what stops the runtime itself ([`CarError`]).

use std::path::PathBuf;

/// A sensor reading, command or control word that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// Not the record's size.
    #[error("{message}: {got} bytes, expected exactly {expected}")]
    Size {
        /// Record kind.
        message: &'static str,
        /// Bytes received.
        got: usize,
        /// Bytes of the record.
        expected: usize,
    },
    /// Not the record's magic.
    #[error("{message}: magic {got:?}, expected {expected:?}")]
    Magic {
        /// Record kind.
        message: &'static str,
        /// The first four bytes.
        got: [u8; 4],
        /// The record's magic.
        expected: [u8; 4],
    },
    /// Another format version.
    #[error("{message}: format {got}, expected {expected}")]
    Format {
        /// Record kind.
        message: &'static str,
        /// Version received.
        got: u32,
        /// This build's version.
        expected: u32,
    },
    /// A value out of range.
    #[error("{message}: {field} = {value}, expected {expected}")]
    Value {
        /// Record kind.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// Not `estop` or `resume`.
    #[error("control message {got:?}: expected `estop` or `resume`")]
    Control {
        /// What arrived (cut to 64 bytes).
        got: String,
    },
}

/// Why a policy update was refused; the policy driving stays.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// The message cannot be read as a weights message, or its signature is not one of a
    /// trusted key's, or its hash or lengths are wrong.
    #[error("{0}")]
    Wire(#[from] llpm_transport::WireError),
    /// Signed and intact, but not a car policy.
    #[error("a weights message of kind {kind}, expected a car policy (kind 3)")]
    Kind {
        /// The kind received.
        kind: u32,
    },
    /// The descriptor does not describe this car.
    #[error("policy is for another car: {0}")]
    Mismatch(String),
    /// The policy file inside is malformed or out of bounds.
    #[error("policy: {0}")]
    Policy(String),
    /// Not newer than every version the car accepted, and not a rollback.
    #[error("version {got} is not newer than version {highest}, the highest this car accepted (to go back, push a rollback: --rollback-of VERSION_DRIVING)")]
    Stale {
        /// The version offered.
        got: u64,
        /// The highest version the car accepted.
        highest: u64,
    },
    /// A rollback the car cannot take.
    #[error("rollback refused: {0}")]
    Rollback(String),
}

/// What ends or prevents a car run.
#[derive(Debug, thiserror::Error)]
pub enum CarError {
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// The config is not usable.
    #[error("car config: {0}")]
    Config(String),
    /// The vehicle backend failed.
    #[error("vehicle: {0}")]
    Vehicle(String),
    /// Zenoh failed.
    #[error(transparent)]
    Net(#[from] llpm_transport::net::NetError),
    /// The MCAP log failed.
    #[error(transparent)]
    Record(#[from] llpm_transport::record::RecordError),
}
