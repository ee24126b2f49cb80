//! MCAP recorder: JSON messages on JSON-Schema channels in zstd chunks, indexed on finish or drop.
//! Chunks are built in memory and written whole on each flush (at least every second), so a kill
//! leaves whole chunks and at most one cut-off record: mcap's `MessageStream` (`IgnoreEndMagic`)
//! and Python's `StreamReader` read all flushed messages (tools/mcap_check.py); `make_reader` not.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mcap::records::MessageHeader;
use mcap::{McapError, WriteOptions, Writer};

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
}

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
        })
    }

    /// Sets the longest time between automatic flushes, checked on each write (default 1 s).
    pub fn set_flush_interval(&mut self, interval: Duration) {
        self.flush_interval = interval;
    }

    /// A JSON channel on `topic` whose schema is the JSON Schema `schema` (schema encoding
    /// "jsonschema", message encoding "json") named `schema_name`. Same topic twice returns the
    /// same id; with another schema it is an error.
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
        self.topics.insert(topic.to_owned(), id);
        self.channels.insert(
            id,
            ChannelState {
                topic: topic.to_owned(),
                schema_name: schema_name.to_owned(),
                schema: data,
                next_sequence: 0,
                count: 0,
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

/// Nanoseconds since the UNIX epoch, now (0 before 1970, `u64::MAX` after 2554).
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::read::Options;
    use mcap::{Message, MessageStream, Summary};
    use serde_json::json;

    /// A fresh path in the temp dir, unique to this process and test.
    fn temp_path(name: &str) -> PathBuf {
        let path =
            std::env::temp_dir().join(format!("llpm-record-{}-{name}.mcap", std::process::id()));
        let _ = std::fs::remove_file(&path);
        path
    }

    /// Messages of a finished file; fails on any reader error.
    fn read_finished(bytes: &[u8]) -> Vec<Message<'static>> {
        MessageStream::new(bytes)
            .expect("stream")
            .collect::<Result<_, _>>()
            .expect("finished file reads without error")
    }

    /// Messages of a possibly unfinished file up to the first error, and whether one came.
    fn read_linear(bytes: &[u8]) -> (Vec<Message<'static>>, bool) {
        let mut messages = Vec::new();
        for m in MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into()).expect("s")
        {
            match m {
                Ok(m) => messages.push(m),
                Err(_) => return (messages, true),
            }
        }
        (messages, false)
    }

    fn schema(kind: &str) -> serde_json::Value {
        json!({"type": "object", "properties": {"x": {"type": kind}}})
    }

    #[test]
    fn two_channels_read_back_with_schemas_contents_and_sequences() {
        let path = temp_path("two-channels");
        let mut rec = Recorder::create(&path, "llpm-test").expect("create");
        let a = rec.channel("/a", "A", &schema("integer")).expect("a");
        let b = rec.channel("/b", "B", &schema("string")).expect("b");
        assert_ne!(a, b);
        assert_eq!(
            rec.channel("/a", "A", &schema("integer")).expect("a again"),
            a
        );
        for i in 0..3u64 {
            rec.write(a, 1_000 + i, &json!({"x": i})).expect("write a");
            if i < 2 {
                let text = format!("{{\"x\":\"s{i}\"}}");
                rec.write_json(b, 2_000 + i, text.as_bytes())
                    .expect("write b");
            }
        }
        assert_eq!(rec.counts(), vec![("/a".into(), 3), ("/b".into(), 2)]);
        rec.finish().expect("finish");

        let bytes = std::fs::read(&path).expect("read");
        let messages = read_finished(&bytes);
        assert_eq!(messages.len(), 5);
        for (topic, name, kind, base) in
            [("/a", "A", "integer", 1_000), ("/b", "B", "string", 2_000)]
        {
            let on: Vec<_> = messages
                .iter()
                .filter(|m| m.channel.topic == topic)
                .collect();
            assert_eq!(on.len(), if topic == "/a" { 3 } else { 2 }, "{topic}");
            for (i, m) in on.iter().enumerate() {
                let s = m.channel.schema.as_ref().expect("schema");
                assert_eq!((s.name.as_str(), s.encoding.as_str()), (name, "jsonschema"));
                let data: serde_json::Value = serde_json::from_slice(&s.data).expect("schema json");
                assert_eq!(data, schema(kind));
                assert_eq!(m.channel.message_encoding, "json");
                assert_eq!(m.sequence, i as u32, "{topic} sequence");
                assert_eq!(
                    (m.log_time, m.publish_time),
                    (base + i as u64, base + i as u64)
                );
                let value: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
                let want = if topic == "/a" {
                    json!({"x": i})
                } else {
                    json!({"x": format!("s{i}")})
                };
                assert_eq!(value, want);
            }
        }
        let summary = Summary::read(&bytes).expect("summary").expect("indexed");
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.message_count, 5);
        assert_eq!(
            (stats.message_start_time, stats.message_end_time),
            (1_000, 2_001)
        );
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn same_topic_with_another_schema_is_an_error() {
        let path = temp_path("conflict");
        let mut rec = Recorder::create(&path, "").expect("create");
        rec.channel("/a", "A", &schema("integer")).expect("a");
        let err = rec
            .channel("/a", "A", &schema("string"))
            .expect_err("conflict");
        assert!(matches!(err, RecordError::ChannelConflict { ref topic, .. } if topic == "/a"));
        let err = rec
            .channel("/a", "A2", &schema("integer"))
            .expect_err("conflict");
        assert!(err.to_string().contains("/a"), "{err}");
        let err = rec
            .write_json(ChannelId(77), 0, b"{}")
            .expect_err("unknown");
        assert!(
            matches!(err, RecordError::UnknownChannel { id: 77, .. }),
            "{err}"
        );
        drop(rec);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn missing_directory_error_names_the_path() {
        let path = std::env::temp_dir().join("llpm-no-such-dir-4711/run.mcap");
        let err = Recorder::create(&path, "")
            .err()
            .expect("missing dir must fail");
        assert!(matches!(err, RecordError::Io { .. }), "{err:?}");
        assert!(
            err.to_string().contains(&path.display().to_string()),
            "{err}"
        );
    }

    #[test]
    fn drop_finishes_the_file() {
        let path = temp_path("drop");
        let mut rec = Recorder::create(&path, "").expect("create");
        let a = rec.channel("/a", "A", &schema("integer")).expect("a");
        for i in 0..4u64 {
            rec.write(a, i, &json!({"x": i})).expect("write");
        }
        drop(rec);
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(read_finished(&bytes).len(), 4);
        assert!(Summary::read(&bytes).expect("summary").is_some());
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn crash_keeps_flushed_messages_only() {
        let path = temp_path("crash");
        let mut rec = Recorder::create(&path, "").expect("create");
        rec.set_flush_interval(Duration::from_secs(3600));
        let a = rec.channel("/a", "A", &schema("integer")).expect("a");
        let b = rec.channel("/b", "B", &schema("integer")).expect("b");
        for i in 0..4u64 {
            rec.write(a, i, &json!({"x": i})).expect("write a");
        }
        rec.write(b, 9, &json!({"x": 9})).expect("write b");
        rec.flush().expect("flush");
        // More than the file's write buffer of barely compressible data: were the open chunk
        // written to the file as it grows, its start would be there, under a placeholder header.
        let mut noise = 0x9e37_79b9_7f4a_7c15u64;
        for t in 10..110u64 {
            let text: String = (0..64)
                .map(|_| {
                    noise ^= noise << 13;
                    noise ^= noise >> 7;
                    noise ^= noise << 17;
                    format!("{noise:016x}")
                })
                .collect();
            rec.write(a, t, &json!({"x": text})).expect("unflushed");
        }
        std::mem::forget(rec); // a crash: no finish, no drop

        let bytes = std::fs::read(&path).expect("read");
        let strict: Result<Vec<_>, _> = MessageStream::new(&bytes).expect("stream").collect();
        assert!(strict.is_err(), "an unfinished file has no end magic");
        assert!(
            Summary::read(&bytes).is_err(),
            "an unfinished file has no footer"
        );
        let (messages, error) = read_linear(&bytes);
        assert!(!error, "the file ends on a record boundary");
        let topics: Vec<_> = messages.iter().map(|m| m.channel.topic.as_str()).collect();
        assert_eq!(topics, ["/a", "/a", "/a", "/a", "/b"]);
        let seqs: Vec<_> = messages.iter().map(|m| m.sequence).collect();
        assert_eq!(seqs, [0, 1, 2, 3, 0]);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn writes_flush_by_themselves_after_the_interval() {
        for (interval, kept) in [(Duration::ZERO, 3), (Duration::from_secs(3600), 0)] {
            let path = temp_path("auto-flush");
            let mut rec = Recorder::create(&path, "").expect("create");
            rec.set_flush_interval(interval);
            let a = rec.channel("/a", "A", &schema("integer")).expect("a");
            for i in 0..3u64 {
                rec.write(a, i, &json!({"x": i})).expect("write");
            }
            std::mem::forget(rec);
            let bytes = std::fs::read(&path).expect("read");
            assert!(
                bytes.starts_with(b"\x89MCAP0\r\n"),
                "the header is written at once"
            );
            let (messages, error) = read_linear(&bytes);
            assert_eq!(
                (messages.len(), error),
                (kept, false),
                "interval {interval:?}"
            );
            let _ = std::fs::remove_file(&path);
        }
    }

    /// Cut the file at every byte, as a kill in the middle of a write would: a linear reader
    /// still gets exactly the messages of the chunks that are whole.
    #[test]
    fn every_truncation_keeps_the_whole_chunks() {
        let path = temp_path("truncate");
        let mut rec = Recorder::create(&path, "").expect("create");
        let a = rec.channel("/a", "A", &schema("integer")).expect("a");
        let per_chunk = [3usize, 5, 2];
        let mut t = 0u64;
        for n in per_chunk {
            for _ in 0..n {
                rec.write(a, t, &json!({"x": t})).expect("write");
                t += 1;
            }
            rec.flush().expect("flush");
        }
        rec.finish().expect("finish");
        let bytes = std::fs::read(&path).expect("read");
        let summary = Summary::read(&bytes).expect("summary").expect("indexed");
        let ends: Vec<u64> = summary
            .chunk_indexes
            .iter()
            .map(|c| c.chunk_start_offset + c.chunk_length)
            .collect();
        assert_eq!(ends.len(), per_chunk.len(), "one chunk per flush");
        for len in 0..=bytes.len() {
            let whole: usize = (ends.iter().zip(per_chunk))
                .filter(|(end, _)| **end as usize <= len)
                .map(|(_, n)| n)
                .sum();
            let (messages, _) = read_linear(&bytes[..len]);
            assert_eq!(
                messages.len(),
                whole,
                "file cut at {len} of {}",
                bytes.len()
            );
            let times: Vec<u64> = messages.iter().map(|m| m.log_time).collect();
            assert_eq!(times, (0..whole as u64).collect::<Vec<_>>());
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn now_is_after_2020() {
        assert!(now_ns() > 1_577_836_800_000_000_000);
    }
}
