//! [`Recorder`]: writes one MCAP file of JSON channels, flushing whole chunks.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::MessageHeader;
use mcap::{McapError, WriteOptions, Writer};

use super::live::{LiveChannel, LiveLink, LiveServer};
use super::RecordError;

/// A channel of one [`Recorder`], as returned by [`Recorder::channel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChannelId(u16);

/// What the recorder keeps of a channel.
struct ChannelState {
    topic: String,
    schema_name: String,
    schema: Vec<u8>,
    next_sequence: u32,
    count: u64,
    /// The channel on each live server it is served on.
    live: Vec<LiveChannel>,
}

/// Writes one MCAP file; finishes it on [`Recorder::finish`] or on drop.
pub struct Recorder {
    path: PathBuf,
    /// `None` once finished.
    writer: Option<Writer<BufWriter<File>>>,
    channels: BTreeMap<u16, ChannelState>,
    topics: HashMap<String, u16>,
    flush_interval: Duration,
    last_flush: Instant,
    /// The live servers its channels are served on ([`Recorder::serve_live`]).
    live: Vec<LiveLink>,
}

impl Recorder {
    /// Creates `path` (parent dirs must exist) and writes the MCAP header; chunks zstd-compressed.
    pub fn create(path: impl AsRef<Path>, profile: &str) -> Result<Self, RecordError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        // Without seeking, the writer builds each chunk in memory and writes it whole when it
        // ends: the file never holds a chunk whose header is a placeholder.
        let mut writer = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile(profile)
            .disable_seeking(true)
            .create(BufWriter::new(file))
            .map_err(|source| RecordError::Mcap {
                path: path.clone(),
                source,
            })?;
        // The header goes out now: even a crash before the first flush leaves an MCAP file.
        writer.flush().map_err(|source| RecordError::Mcap {
            path: path.clone(),
            source,
        })?;
        Ok(Self {
            path,
            writer: Some(writer),
            channels: BTreeMap::new(),
            topics: HashMap::new(),
            flush_interval: Duration::from_secs(1),
            last_flush: Instant::now(),
            live: Vec::new(),
        })
    }

    /// Sets the longest time between automatic flushes, checked on each write (default 1 s).
    pub fn set_flush_interval(&mut self, interval: Duration) {
        self.flush_interval = interval;
    }

    /// Serves every channel of this recorder, made before or after, on `live` (same topic,
    /// schema name, schema and encodings), and sends it each message written from now on with
    /// log time `time_ns`. Never waits on a client (see [`LiveServer`]); once the server is
    /// stopped the recorder stops sending. Serving on the same server twice does nothing; on
    /// several servers, each gets everything. The channels are unadvertised when the recorder
    /// finishes (a topic two recorders serve on one server then goes for both).
    pub fn serve_live(&mut self, live: &LiveServer) -> Result<(), RecordError> {
        self.live.retain(LiveLink::alive);
        if self.live.iter().any(|link| live.is(link)) {
            return Ok(());
        }
        let mut made = Vec::with_capacity(self.channels.len());
        for state in self.channels.values() {
            match live.channel(&state.topic, &state.schema_name, &state.schema) {
                Ok(channel) => made.push(channel),
                Err(source) => {
                    made.iter().for_each(LiveChannel::close);
                    return Err(RecordError::LiveChannel {
                        path: self.path.clone(),
                        url: live.url(),
                        topic: state.topic.clone(),
                        source,
                    });
                }
            }
        }
        for (state, channel) in self.channels.values_mut().zip(made) {
            state.live.push(channel);
        }
        self.live.push(live.link());
        Ok(())
    }

    /// A JSON channel on `topic` whose schema is the JSON Schema `schema` (schema encoding
    /// "jsonschema", message encoding "json") named `schema_name`. Same topic twice returns the
    /// same id; with another schema it is an error. Also served on the live servers of
    /// [`Recorder::serve_live`] (a live server that cannot take it is warned about, not an
    /// error: the file is the record).
    pub fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &serde_json::Value,
    ) -> Result<ChannelId, RecordError> {
        let data = serde_json::to_vec(schema).map_err(|source| self.json_err(source))?;
        if let Some(&id) = self.topics.get(topic) {
            let known = self.channels.get(&id);
            return match known {
                Some(c) if c.schema_name == schema_name && c.schema == data => Ok(ChannelId(id)),
                _ => Err(RecordError::ChannelConflict {
                    path: self.path.clone(),
                    topic: topic.to_owned(),
                }),
            };
        }
        let writer = self.writer_mut()?;
        let id = writer
            .add_schema(schema_name, "jsonschema", &data)
            .and_then(|schema_id| writer.add_channel(schema_id, topic, "json", &BTreeMap::new()));
        let id = id.map_err(|source| self.mcap_err(source))?;
        self.live.retain(LiveLink::alive);
        let live = self
            .live
            .iter()
            .filter_map(|link| link.channel(topic, schema_name, &data))
            .collect();
        self.topics.insert(topic.to_owned(), id);
        self.channels.insert(
            id,
            ChannelState {
                topic: topic.to_owned(),
                schema_name: schema_name.to_owned(),
                schema: data,
                next_sequence: 0,
                count: 0,
                live,
            },
        );
        Ok(ChannelId(id))
    }

    /// Writes one message: `value` serialised to JSON, log_time = publish_time = `time_ns`
    /// (nanoseconds since the UNIX epoch); sequence numbers count from 0 per channel.
    pub fn write<T: serde::Serialize>(
        &mut self,
        channel: ChannelId,
        time_ns: u64,
        value: &T,
    ) -> Result<(), RecordError> {
        let json = serde_json::to_vec(value).map_err(|source| self.json_err(source))?;
        self.write_json(channel, time_ns, &json)
    }

    /// Same as [`Recorder::write`] with already serialised JSON bytes (not checked).
    pub fn write_json(
        &mut self,
        channel: ChannelId,
        time_ns: u64,
        json: &[u8],
    ) -> Result<(), RecordError> {
        let Some(state) = self.channels.get(&channel.0) else {
            return Err(RecordError::UnknownChannel {
                path: self.path.clone(),
                id: channel.0,
            });
        };
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: state.next_sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let written = self.writer_mut()?.write_to_known_channel(&header, json);
        written.map_err(|source| self.mcap_err(source))?;
        if let Some(state) = self.channels.get_mut(&channel.0) {
            state.next_sequence = state.next_sequence.wrapping_add(1);
            state.count += 1;
            state.live.retain(LiveChannel::alive);
            for live in &state.live {
                live.log(time_ns, json);
            }
        }
        if self.last_flush.elapsed() >= self.flush_interval {
            self.flush()?;
        }
        Ok(())
    }

    /// Ends the current chunk and flushes it to the OS, so that a crash after this loses nothing
    /// written before (a power loss may: only [`Recorder::finish`] fsyncs). Called automatically
    /// when at least `flush_interval` passed since the last flush, checked on each write.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let flushed = self.writer_mut()?.flush();
        flushed.map_err(|source| self.mcap_err(source))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Writes the summary and footer (the file is then complete and indexed) and fsyncs.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.finish_mut()
    }

    /// Messages written per topic so far, in the order the channels were made.
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.channels
            .values()
            .map(|c| (c.topic.clone(), c.count))
            .collect()
    }

    /// Finishes the file once; later calls do nothing.
    fn finish_mut(&mut self) -> Result<(), RecordError> {
        for state in self.channels.values_mut() {
            for live in state.live.drain(..) {
                live.close();
            }
        }
        self.live.clear();
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|source| self.mcap_err(source))?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| self.io_err(e.into_error()))?;
        file.sync_all().map_err(|source| self.io_err(source))
    }

    fn writer_mut(&mut self) -> Result<&mut Writer<BufWriter<File>>, RecordError> {
        match &mut self.writer {
            Some(writer) => Ok(writer),
            None => Err(RecordError::Mcap {
                path: self.path.clone(),
                source: McapError::AttemptedWriteAfterFailure,
            }),
        }
    }

    fn io_err(&self, source: std::io::Error) -> RecordError {
        RecordError::Io {
            path: self.path.clone(),
            source,
        }
    }

    fn mcap_err(&self, source: McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn json_err(&self, source: serde_json::Error) -> RecordError {
        RecordError::Json {
            path: self.path.clone(),
            source,
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Err(err) = self.finish_mut() {
            tracing::warn!("dropping an unfinished recorder: {err}");
        }
    }
}

#[cfg(test)]
mod tests;
