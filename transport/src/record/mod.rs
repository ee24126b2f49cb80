//! MCAP recorder: JSON messages on JSON-Schema channels in zstd chunks, indexed on finish or drop.
//! Chunks are built in memory and written whole on each flush (at least every second), so a kill
//! leaves whole chunks and at most one cut-off record: mcap's `MessageStream` (`IgnoreEndMagic`)
//! and Python's `StreamReader` read all flushed messages (tools/mcap_check.py); `make_reader` not.
//! [`Recorder::serve_live`] also sends the channels live to Foxglove over a [`LiveServer`].

mod clock;
mod error;
mod live;
mod live_gate;
mod paths;
mod recorder;

pub use clock::now_ns;
pub use error::RecordError;
pub use live::LiveServer;
pub use live_gate::LiveLimits;
pub use paths::fresh_path;
pub use recorder::{ChannelId, Recorder};
