//! Errors of the MCAP recorder.

use std::path::PathBuf;

use foxglove::FoxgloveError;
use mcap::McapError;

/// Error of the recorder, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating, writing or syncing the file failed.
    #[error("MCAP recording {}: {source}", .path.display())]
    Io {
        /// The recording.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer failed (after a failure it refuses further writes).
    #[error("MCAP recording {}: {source}", .path.display())]
    Mcap {
        /// The recording.
        path: PathBuf,
        /// The writer's error.
        source: McapError,
    },
    /// A value or schema could not be serialised to JSON.
    #[error("MCAP recording {}: JSON: {source}", .path.display())]
    Json {
        /// The recording.
        path: PathBuf,
        /// The serialisation error.
        source: serde_json::Error,
    },
    /// A topic was opened again with another schema.
    #[error("MCAP recording {}: topic {topic} already has another schema", .path.display())]
    ChannelConflict {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// The channel id was not made by this recorder.
    #[error("MCAP recording {}: unknown channel id {id}", .path.display())]
    UnknownChannel {
        /// The recording.
        path: PathBuf,
        /// The id.
        id: u16,
    },
    /// The Foxglove live view could not start (the port is in use, the host is not local...).
    #[error("Foxglove live view on {addr}: cannot listen: {source}")]
    LiveListen {
        /// `host:port` as asked for.
        addr: String,
        /// The SDK's error, or the socket's.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A channel could not be served on a live view.
    #[error("MCAP recording {}: live view {url}: channel {topic}: {source}", .path.display())]
    LiveChannel {
        /// The recording.
        path: PathBuf,
        /// The live view, `ws://HOST:PORT`.
        url: String,
        /// The topic.
        topic: String,
        /// The SDK's error.
        source: FoxgloveError,
    },
}
