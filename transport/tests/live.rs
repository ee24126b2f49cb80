//! The live view: a recorder's channels over Foxglove's WebSocket protocol, read by a plain
//! client (tests/util/foxglove_client.rs), next to the MCAP file it still writes.

use std::io::Write;
use std::net::TcpStream;
use std::path::Path;
use std::time::{Duration, Instant};

use llpm_transport::record::{LiveServer, RecordError, Recorder};
use mcap::MessageStream;
use serde_json::{json, Value};

#[path = "../../tests/util/foxglove_client.rs"]
mod foxglove_client;
use foxglove_client::FoxgloveClient;

/// Bound of every wait on the network.
const WAIT: Duration = Duration::from_secs(10);

fn schema(kind: &str) -> Value {
    json!({"type": "object", "properties": {"x": {"type": kind}}})
}

fn start(name: &str) -> LiveServer {
    LiveServer::start("127.0.0.1", 0, name).expect("live server on a free port")
}

/// (topic, log time, JSON) of every message of a finished MCAP file.
fn read_mcap(path: &Path) -> Vec<(String, u64, Value)> {
    let bytes = std::fs::read(path).expect("read the MCAP file");
    MessageStream::new(&bytes)
        .expect("MCAP stream")
        .map(|m| {
            let m = m.expect("the finished file reads without error");
            let value = serde_json::from_slice(&m.data).expect("message is JSON");
            (m.channel.topic.clone(), m.log_time, value)
        })
        .collect()
}

#[test]
fn advertises_every_channel_and_streams_only_the_subscribed_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("live.mcap");
    let live = start("llpm-test");
    assert_ne!(live.port(), 0);
    assert_eq!(live.url(), format!("ws://127.0.0.1:{}", live.port()));

    let mut rec = Recorder::create(&path, "llpm-test").expect("recorder");
    let a = rec.channel("/a", "A", &schema("integer")).expect("/a");
    rec.serve_live(&live).expect("serve live");
    rec.serve_live(&live)
        .expect("serving twice on one server does nothing");
    // A channel made after serve_live is served too.
    let b = rec.channel("/b", "B", &schema("string")).expect("/b");
    rec.write(a, 1, &json!({"x": -1}))
        .expect("write before any client");

    let mut client = FoxgloveClient::connect(live.port(), WAIT);
    assert_eq!(client.server_name(), "llpm-test");
    let channels = client.wait_for_channels(&["/a", "/b"], WAIT);
    for (channel, (topic, name, kind)) in channels
        .iter()
        .zip([("/a", "A", "integer"), ("/b", "B", "string")])
    {
        assert_eq!(channel.topic, topic);
        assert_eq!(channel.schema_name, name, "{topic}");
        assert_eq!(channel.encoding, "json", "{topic}");
        assert_eq!(
            channel.schema_encoding.as_deref(),
            Some("jsonschema"),
            "{topic}"
        );
        let sent = serde_json::to_string(&schema(kind)).expect("schema text");
        assert_eq!(channel.schema, sent, "{topic}: the recorder's schema bytes");
    }
    assert_eq!(client.channels().len(), 2, "nothing else advertised");
    assert_eq!(live.client_count(), 1);

    client.subscribe("/a", WAIT);
    let t0 = 1_700_000_000_000_000_000u64;
    for i in 0..5u64 {
        rec.write(a, t0 + i, &json!({"x": i})).expect("write /a");
        let text = format!("{{\"x\":\"b{i}\"}}");
        rec.write_json(b, t0 + 100 + i, text.as_bytes())
            .expect("write /b");
    }
    let raw = br#"{"x": 99}"#;
    rec.write_json(a, t0 + 99, raw).expect("write_json /a");

    let got = client.messages(6, WAIT);
    for (i, m) in got.iter().take(5).enumerate() {
        assert_eq!(m.topic, "/a");
        assert_eq!(m.log_time, t0 + i as u64, "log time = time_ns");
        assert_eq!(m.json(), json!({"x": i}));
    }
    assert_eq!(got[5].log_time, t0 + 99);
    assert_eq!(got[5].payload, raw, "write_json's bytes as they are");
    let extra = client.try_next_message(Duration::from_millis(300));
    assert_eq!(
        extra, None,
        "nothing from /b (not subscribed), nothing twice"
    );

    // Finishing the recorder unadvertises its channels.
    rec.finish().expect("finish");
    client.barrier(WAIT);
    let deadline = Instant::now() + WAIT;
    while !client.channels().is_empty() {
        assert!(
            Instant::now() < deadline,
            "still advertised: {:?}",
            client.channels()
        );
        let _ = client.try_next_message(Duration::from_millis(50));
    }

    let messages = read_mcap(&path);
    assert_eq!(messages.len(), 12, "the file has every message");
    assert_eq!(messages[0], ("/a".to_owned(), 1, json!({"x": -1})));
    client.close(WAIT);
    live.stop();
}

#[test]
fn the_sdk_speaks_foxglove_sdk_v1_not_the_old_websocket_v1() {
    let live = start("llpm-test");
    let old = FoxgloveClient::connect_with(live.port(), "foxglove.websocket.v1", WAIT);
    let err = old.err().expect("the old subprotocol alone is refused");
    assert!(err.contains("400"), "{err}");
    let both =
        FoxgloveClient::connect_with(live.port(), "foxglove.websocket.v1, foxglove.sdk.v1", WAIT);
    assert!(both.is_ok(), "offered with the new one it connects");
}

#[test]
fn two_servers_run_side_by_side_and_a_taken_port_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (one, two) = (start("one"), start("two"));
    assert_ne!(one.port(), two.port());

    let taken = LiveServer::start("127.0.0.1", one.port(), "three");
    let addr = format!("127.0.0.1:{}", one.port());
    match taken {
        Err(err @ RecordError::LiveListen { .. }) => {
            let text = err.to_string();
            assert!(text.contains(&addr), "names the address: {text}");
        }
        other => panic!("listening on a taken port: {other:?}"),
    }

    let mut rec1 = Recorder::create(dir.path().join("1.mcap"), "t").expect("rec 1");
    let mut rec2 = Recorder::create(dir.path().join("2.mcap"), "t").expect("rec 2");
    let c1 = rec1.channel("/one", "N", &schema("integer")).expect("/one");
    let c2 = rec2.channel("/two", "N", &schema("integer")).expect("/two");
    rec1.serve_live(&one).expect("serve one");
    rec2.serve_live(&two).expect("serve two");
    // rec2 is served on both: each server gets it, each has only what is served on it.
    rec2.serve_live(&one).expect("serve two on one");

    let mut on_one = FoxgloveClient::connect(one.port(), WAIT);
    let mut on_two = FoxgloveClient::connect(two.port(), WAIT);
    assert_eq!((on_one.server_name(), on_two.server_name()), ("one", "two"));
    on_one.wait_for_channels(&["/one", "/two"], WAIT);
    on_two.wait_for_channels(&["/two"], WAIT);
    on_two.barrier(WAIT);
    assert_eq!(on_two.channel("/one"), None, "servers share no channels");
    on_one.subscribe("/one", WAIT);
    on_one.subscribe("/two", WAIT);
    on_two.subscribe("/two", WAIT);

    rec1.write(c1, 10, &json!({"x": 1})).expect("write 1");
    rec2.write(c2, 20, &json!({"x": 2})).expect("write 2");
    let mut got_one: Vec<_> = on_one
        .messages(2, WAIT)
        .into_iter()
        .map(|m| (m.topic.clone(), m.log_time, m.json()))
        .collect();
    got_one.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(
        got_one,
        vec![
            ("/one".to_owned(), 10, json!({"x": 1})),
            ("/two".to_owned(), 20, json!({"x": 2}))
        ]
    );
    let m = on_two.next_message(WAIT);
    assert_eq!(
        (m.topic.as_str(), m.log_time, m.json()),
        ("/two", 20, json!({"x": 2}))
    );
    assert_eq!(on_two.try_next_message(Duration::from_millis(200)), None);

    // Stopping one leaves the other serving, and the recorder goes on.
    one.stop();
    assert!(on_one.closed_by_server(WAIT), "stop closes the connections");
    rec2.write(c2, 21, &json!({"x": 3}))
        .expect("write after one stopped");
    assert_eq!(on_two.next_message(WAIT).log_time, 21);
    rec1.write(c1, 11, &json!({"x": 4}))
        .expect("rec 1 writes on");
    rec1.finish().expect("finish 1");
    rec2.finish().expect("finish 2");
    assert_eq!(read_mcap(&dir.path().join("1.mcap")).len(), 2);
    assert_eq!(read_mcap(&dir.path().join("2.mcap")).len(), 2);
}

#[test]
fn hostile_slow_and_vanishing_clients_do_not_disturb_the_recorder() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("hostile.mcap");
    let live = start("llpm-test");
    let mut rec = Recorder::create(&path, "llpm-test").expect("recorder");
    let a = rec.channel("/a", "A", &schema("string")).expect("/a");
    rec.serve_live(&live).expect("serve live");

    // Garbage on the bare TCP port, and a connection that never finishes its handshake.
    let mut raw = TcpStream::connect(("127.0.0.1", live.port())).expect("raw connect");
    raw.write_all(b"\x16\x03\x01 not HTTP at all \r\n\r\n\x00\xff")
        .expect("garbage");
    let _silent = TcpStream::connect(("127.0.0.1", live.port())).expect("silent connect");
    // Garbage frames after a proper handshake.
    let mut rude = FoxgloveClient::connect(live.port(), WAIT);
    rude.send_text("{not json");
    rude.send_text(r#"{"op":"subscribe","subscriptions":"no"}"#);
    rude.send_binary(&[0xff; 64]);
    rude.send_binary(&[]);
    rude.barrier(WAIT);
    let invalid = rude
        .statuses
        .iter()
        .filter(|(_, m)| m.contains("Invalid message"));
    assert!(
        invalid.count() >= 2,
        "garbage gets error statuses: {:?}",
        rude.statuses
    );
    // One that subscribes then vanishes without a close frame.
    let mut gone = FoxgloveClient::connect(live.port(), WAIT);
    gone.wait_for_channels(&["/a"], WAIT);
    gone.subscribe("/a", WAIT);
    drop(gone);
    // One that subscribes and never reads again: its socket and queue fill up.
    let mut slow = FoxgloveClient::connect(live.port(), WAIT);
    slow.wait_for_channels(&["/a"], WAIT);
    slow.subscribe("/a", WAIT);
    // And a healthy one.
    let mut good = FoxgloveClient::connect(live.port(), WAIT);
    good.wait_for_channels(&["/a"], WAIT);
    good.subscribe("/a", WAIT);

    let payload = "x".repeat(4096);
    let n = 20_000u64;
    let mut slowest = Duration::ZERO;
    let started = Instant::now();
    for i in 0..n {
        let t = Instant::now();
        rec.write(a, i, &json!({"x": payload}))
            .expect("write keeps succeeding");
        slowest = slowest.max(t.elapsed());
    }
    let total = started.elapsed();
    eprintln!("{n} writes past a stalled client: {total:?}, slowest {slowest:?}");
    // 80 MB past a client that reads nothing: the SDK drops its oldest messages, never waits.
    assert!(total < Duration::from_secs(20), "{n} writes took {total:?}");
    assert!(
        slowest < Duration::from_millis(500),
        "slowest write {slowest:?}"
    );

    // The healthy client still gets what is written now.
    good.barrier(WAIT);
    let marker = br#"{"x":"marker"}"#;
    rec.write_json(a, n + 1, marker).expect("marker");
    let deadline = Instant::now() + WAIT;
    loop {
        let m = good.next_message(WAIT);
        if m.log_time == n + 1 {
            assert_eq!(m.payload, marker);
            break;
        }
        assert!(Instant::now() < deadline, "no marker within {WAIT:?}");
    }
    rec.finish().expect("finish");
    assert_eq!(
        read_mcap(&path).len() as u64,
        n + 1,
        "the file has every message"
    );
    // Stopping does not hang on the client that never reads nor on the unfinished handshake.
    let stopping = Instant::now();
    let (done, stopped) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        live.stop();
        let _ = done.send(());
    });
    let waited = stopped.recv_timeout(Duration::from_secs(5));
    assert!(waited.is_ok(), "stop still waits on its clients after 5 s");
    eprintln!(
        "stop with a stalled client and an unfinished handshake: {:?}",
        stopping.elapsed()
    );
    drop((slow, raw, rude, good));
}

#[test]
fn a_stopped_server_leaves_the_recorder_writing_and_its_port_free() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("stopped.mcap");
    let live = start("llpm-test");
    let port = live.port();
    let mut rec = Recorder::create(&path, "llpm-test").expect("recorder");
    let a = rec.channel("/a", "A", &schema("integer")).expect("/a");
    rec.serve_live(&live).expect("serve live");
    let mut client = FoxgloveClient::connect(port, WAIT);
    client.wait_for_channels(&["/a"], WAIT);
    client.subscribe("/a", WAIT);
    rec.write(a, 1, &json!({"x": 1})).expect("write");
    assert_eq!(client.next_message(WAIT).log_time, 1);

    drop(live);
    assert!(client.closed_by_server(WAIT), "drop closes the connections");
    let b = rec
        .channel("/b", "B", &schema("integer"))
        .expect("a channel after the stop");
    rec.write(a, 2, &json!({"x": 2}))
        .expect("write after the stop");
    rec.write(b, 3, &json!({"x": 3}))
        .expect("write on the new channel");
    // The port is released (the listener closes on the SDK's runtime, just after the stop).
    let deadline = Instant::now() + WAIT;
    let again = loop {
        match LiveServer::start("127.0.0.1", port, "again") {
            Ok(server) => break server,
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Err(err) => panic!("port {port} not free after the stop: {err}"),
        }
    };
    rec.serve_live(&again).expect("serve on the new server");
    let mut client = FoxgloveClient::connect(port, WAIT);
    client.wait_for_channels(&["/a", "/b"], WAIT);
    rec.finish().expect("finish");
    assert_eq!(read_mcap(&path).len(), 3);
}

#[test]
fn the_live_view_refuses_clients_beyond_its_cap_and_drops_a_silent_handshake() {
    let limits = llpm_transport::record::LiveLimits {
        max_clients: 2,
        handshake_timeout: Duration::from_millis(500),
    };
    let live = LiveServer::start_with("127.0.0.1", 0, "capped", limits).expect("live server");
    let port = live.port();
    let mut first = FoxgloveClient::connect(port, WAIT);
    let mut second = FoxgloveClient::connect(port, WAIT);
    first.barrier(WAIT);
    second.barrier(WAIT);
    assert_eq!(live.client_count(), 2);
    // A third is answered 503 and closed, before any handshake.
    let third = FoxgloveClient::connect_with(port, "foxglove.sdk.v1", WAIT);
    let err = third.err().expect("a client beyond the cap is refused");
    assert!(err.contains("503"), "{err}");
    // Once one leaves, a new client gets in.
    first.close(WAIT);
    let deadline = Instant::now() + WAIT;
    while live.open_connections() > 1 {
        assert!(Instant::now() < deadline, "the closed client still counts");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut again = FoxgloveClient::connect(port, WAIT);
    again.barrier(WAIT);
    // A connection that never sends its handshake is closed after the timeout and frees its
    // place.
    drop(again);
    let deadline = Instant::now() + WAIT;
    while live.open_connections() > 1 {
        assert!(Instant::now() < deadline, "the dropped client still counts");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut silent = TcpStream::connect(("127.0.0.1", port)).expect("silent connect");
    silent.set_read_timeout(Some(WAIT)).expect("read timeout");
    let started = Instant::now();
    let mut buf = [0u8; 64];
    let read = std::io::Read::read(&mut silent, &mut buf);
    let waited = started.elapsed();
    assert!(
        matches!(read, Ok(0) | Err(_)) && waited >= Duration::from_millis(400),
        "{read:?} after {waited:?}"
    );
    assert!(waited < Duration::from_secs(5), "closed after {waited:?}");
    let deadline = Instant::now() + WAIT;
    while live.open_connections() > 1 {
        assert!(
            Instant::now() < deadline,
            "the silent connection still counts"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    second.barrier(WAIT);
}
