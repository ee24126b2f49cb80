//! The recorder against mcap's own reader: contents, schemas, sequences, crashes and cuts.

use super::*;
use mcap::read::Options;
use mcap::{Message, MessageStream, Summary};
use serde_json::json;

/// A fresh path in the temp dir, unique to this process and test.
fn temp_path(name: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("llpm-record-{}-{name}.mcap", std::process::id()));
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
    for m in MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into()).expect("s") {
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
    for (topic, name, kind, base) in [("/a", "A", "integer", 1_000), ("/b", "B", "string", 2_000)] {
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
