//! A small synchronous client of Foxglove's WebSocket protocol, for tests: connects with the
//! `foxglove.sdk.v1` subprotocol (channels advertised with their schemas inline), reads
//! `serverInfo` and `advertise`, subscribes by topic and decodes binary `messageData` frames
//! (opcode 0x01, u32 LE subscription id, u64 LE log time, payload).
//!
//! Include it with `#[path = ".../tests/util/foxglove_client.rs"] mod foxglove_client;`; it uses
//! std, `tungstenite` and `serde_json` only. Every wait is bounded by a TCP read timeout; a
//! timeout, a closed connection or a frame the protocol does not allow is a panic naming what
//! was awaited and what came, i.e. a clear test failure.
#![allow(dead_code)]

use std::collections::{HashMap, VecDeque};
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// The subprotocol this client offers: inline schemas in `advertise`.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Opcode of a binary `messageData` frame from the server.
const OP_MESSAGE_DATA: u8 = 0x01;

/// A channel as the server advertised it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// Server-side channel id.
    pub id: u64,
    /// Topic.
    pub topic: String,
    /// Message encoding (`json`).
    pub encoding: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`), if given.
    pub schema_encoding: Option<String>,
    /// Schema text.
    pub schema: String,
}

/// One decoded `messageData` frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageData {
    /// Topic of the subscription it came on.
    pub topic: String,
    /// Log time, nanoseconds.
    pub log_time: u64,
    /// Message bytes.
    pub payload: Vec<u8>,
}

impl MessageData {
    /// The payload parsed as JSON; panics naming the topic if it is not.
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.payload).unwrap_or_else(|e| {
            panic!(
                "foxglove client: message on {} is not JSON ({e}): {:?}",
                self.topic,
                String::from_utf8_lossy(&self.payload)
            )
        })
    }
}

/// A connected client.
pub struct FoxgloveClient {
    ws: WebSocket<TcpStream>,
    /// The `serverInfo` message.
    pub server_info: Value,
    /// Channels advertised and not unadvertised, by id.
    channels: HashMap<u64, Channel>,
    /// Topic of each subscription id.
    subscriptions: HashMap<u32, String>,
    next_subscription: u32,
    /// `status` messages received (level, message).
    pub statuses: Vec<(u64, String)>,
    /// Messages read while waiting for something else.
    pending: VecDeque<MessageData>,
    next_barrier: u64,
}

/// What one frame was.
enum Event {
    Message(MessageData),
    Status(u64, String),
    Other,
}

impl FoxgloveClient {
    /// Connects to `ws://127.0.0.1:PORT` offering [`SUBPROTOCOL`] and reads `serverInfo`;
    /// panics if that takes longer than `timeout` or fails.
    pub fn connect(port: u16, timeout: Duration) -> Self {
        Self::connect_with(port, SUBPROTOCOL, timeout)
            .unwrap_or_else(|e| panic!("foxglove client: {e}"))
    }

    /// Same as [`FoxgloveClient::connect`], offering `subprotocols` (comma-separated); an
    /// error (refused, rejected handshake, timeout) is returned, not a panic.
    pub fn connect_with(port: u16, subprotocols: &str, timeout: Duration) -> Result<Self, String> {
        let deadline = Instant::now() + timeout;
        let addr = SocketAddr::from(([127, 0, 0, 1], port));
        let stream = TcpStream::connect_timeout(&addr, timeout)
            .map_err(|e| format!("connecting to {addr}: {e}"))?;
        stream
            .set_read_timeout(Some(timeout))
            .and_then(|()| stream.set_write_timeout(Some(timeout)))
            .map_err(|e| format!("setting timeouts: {e}"))?;
        let mut request = format!("ws://{addr}")
            .into_client_request()
            .map_err(|e| format!("request: {e}"))?;
        let offered = HeaderValue::from_str(subprotocols).map_err(|e| format!("header: {e}"))?;
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", offered);
        let (ws, response) = tungstenite::client::client(request, stream)
            .map_err(|e| format!("WebSocket handshake with {addr} offering {subprotocols}: {e}"))?;
        let chosen = response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        if !subprotocols.split(',').any(|p| p.trim() == chosen) {
            return Err(format!(
                "server chose subprotocol {chosen:?}, offered {subprotocols}"
            ));
        }
        let mut client = Self {
            ws,
            server_info: Value::Null,
            channels: HashMap::new(),
            subscriptions: HashMap::new(),
            next_subscription: 1,
            statuses: Vec::new(),
            pending: VecDeque::new(),
            next_barrier: 0,
        };
        // The server sends `serverInfo` first.
        let info = client.read_text(deadline, "serverInfo")?;
        if info["op"] != "serverInfo" {
            return Err(format!("first message is not serverInfo: {info}"));
        }
        client.server_info = info;
        Ok(client)
    }

    /// The server name from `serverInfo`.
    pub fn server_name(&self) -> &str {
        self.server_info["name"].as_str().unwrap_or("")
    }

    /// Channels advertised so far, sorted by topic.
    pub fn channels(&self) -> Vec<Channel> {
        let mut channels: Vec<_> = self.channels.values().cloned().collect();
        channels.sort_by(|a, b| a.topic.cmp(&b.topic));
        channels
    }

    /// Reads until every topic in `topics` is advertised (panics after `timeout`); returns them
    /// in that order.
    pub fn wait_for_channels(&mut self, topics: &[&str], timeout: Duration) -> Vec<Channel> {
        let deadline = Instant::now() + timeout;
        loop {
            let found: Vec<_> = topics.iter().filter_map(|t| self.channel(t)).collect();
            if found.len() == topics.len() {
                return found;
            }
            let what = format!("advertise of {topics:?} (have {:?})", self.topics());
            self.next_event(deadline, &what)
                .unwrap_or_else(|e| panic!("foxglove client: {e}"));
        }
    }

    /// The advertised channel on `topic`, if any.
    pub fn channel(&self, topic: &str) -> Option<Channel> {
        self.channels.values().find(|c| c.topic == topic).cloned()
    }

    /// Subscribes to the advertised `topic` (panics if it is not advertised) and waits until the
    /// server has taken the subscription: messages logged after this returns reach the client.
    pub fn subscribe(&mut self, topic: &str, timeout: Duration) {
        let Some(channel) = self.channel(topic) else {
            panic!(
                "foxglove client: subscribe to {topic}: not advertised (have {:?})",
                self.topics()
            );
        };
        let id = self.next_subscription;
        self.next_subscription += 1;
        self.subscriptions.insert(id, topic.to_owned());
        self.send_json(serde_json::json!({
            "op": "subscribe",
            "subscriptions": [{"id": id, "channelId": channel.id}],
        }));
        self.barrier(timeout);
    }

    /// Waits until the server has handled every request sent before: it handles a client's
    /// requests in order, and answers a subscription to an unknown channel id with an error
    /// status naming that id.
    pub fn barrier(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        let bogus = u64::MAX - self.next_barrier;
        self.next_barrier += 1;
        let id = self.next_subscription;
        self.next_subscription += 1;
        self.send_json(serde_json::json!({
            "op": "subscribe",
            "subscriptions": [{"id": id, "channelId": bogus}],
        }));
        let expected = format!("Unknown channel ID: {bogus}");
        loop {
            let what = format!("status {expected:?}");
            match self.next_event(deadline, &what) {
                Ok(Event::Status(_, message)) if message.contains(&expected) => return,
                Ok(Event::Message(m)) => self.pending.push_back(m),
                Ok(_) => {}
                Err(e) => panic!("foxglove client: {e}"),
            }
        }
    }

    /// The next message on a subscription; panics after `timeout`.
    pub fn next_message(&mut self, timeout: Duration) -> MessageData {
        self.try_next_message(timeout)
            .unwrap_or_else(|| panic!("foxglove client: no messageData within {timeout:?}"))
    }

    /// `n` messages; panics naming how many came if they do not all come within `timeout`.
    pub fn messages(&mut self, n: usize, timeout: Duration) -> Vec<MessageData> {
        let deadline = Instant::now() + timeout;
        let mut got = Vec::with_capacity(n);
        while got.len() < n {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.try_next_message(left) {
                Some(m) => got.push(m),
                None => panic!(
                    "foxglove client: {} of {n} messages within {timeout:?}: {got:?}",
                    got.len()
                ),
            }
        }
        got
    }

    /// The next message on a subscription, or `None` if none comes within `timeout`.
    pub fn try_next_message(&mut self, timeout: Duration) -> Option<MessageData> {
        if let Some(m) = self.pending.pop_front() {
            return Some(m);
        }
        let deadline = Instant::now() + timeout;
        loop {
            match self.next_event(deadline, "messageData") {
                Ok(Event::Message(m)) => return Some(m),
                Ok(_) => {}
                Err(e) if e.starts_with("timed out") => return None,
                Err(e) => panic!("foxglove client: {e}"),
            }
        }
    }

    /// Sends a text frame as is (for tests of what the server does with garbage).
    pub fn send_text(&mut self, text: &str) {
        self.ws
            .send(Message::text(text.to_owned()))
            .unwrap_or_else(|e| panic!("foxglove client: sending text: {e}"));
    }

    /// Sends a binary frame as is.
    pub fn send_binary(&mut self, bytes: &[u8]) {
        self.ws
            .send(Message::binary(bytes.to_vec()))
            .unwrap_or_else(|e| panic!("foxglove client: sending binary: {e}"));
    }

    /// Closes the connection politely (close frame, then waits up to `timeout` for the reply).
    pub fn close(mut self, timeout: Duration) {
        let _ = self.ws.get_ref().set_read_timeout(Some(timeout));
        let _ = self.ws.close(None);
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.ws.read().is_err() {
                return;
            }
        }
    }

    /// Whether the server ended the connection within `timeout` (close frame or EOF); messages
    /// that come first are skipped.
    pub fn closed_by_server(&mut self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            let _ = self.ws.get_ref().set_read_timeout(Some(left));
            match self.ws.read() {
                Ok(Message::Close(_)) => return true,
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
                {
                    return false
                }
                Err(_) => return true,
            }
        }
    }

    fn topics(&self) -> Vec<String> {
        self.channels().into_iter().map(|c| c.topic).collect()
    }

    fn send_json(&mut self, value: Value) {
        self.send_text(&value.to_string());
    }

    /// Reads text frames until one comes (skipping pings); returns it parsed.
    fn read_text(&mut self, deadline: Instant, what: &str) -> Result<Value, String> {
        loop {
            match self.read_frame(deadline, what)? {
                Message::Text(text) => {
                    return serde_json::from_str(text.as_str())
                        .map_err(|e| format!("{what}: text frame is not JSON ({e}): {text}"))
                }
                Message::Binary(b) => return Err(format!("{what}: got a binary frame {b:?}")),
                _ => {}
            }
        }
    }

    /// Reads one frame and takes it in: advertise, unadvertise, status, messageData.
    fn next_event(&mut self, deadline: Instant, what: &str) -> Result<Event, String> {
        match self.read_frame(deadline, what)? {
            Message::Text(text) => {
                let value: Value = serde_json::from_str(text.as_str()).map_err(|e| {
                    format!("awaiting {what}: text frame is not JSON ({e}): {text}")
                })?;
                self.take_text(&value, what)
            }
            Message::Binary(bytes) => self.take_binary(&bytes, what).map(Event::Message),
            _ => Ok(Event::Other),
        }
    }

    fn take_text(&mut self, value: &Value, what: &str) -> Result<Event, String> {
        match value["op"].as_str() {
            Some("advertise") => {
                let Some(channels) = value["channels"].as_array() else {
                    return Err(format!(
                        "awaiting {what}: advertise without channels: {value}"
                    ));
                };
                for c in channels {
                    let channel = parse_channel(c)
                        .ok_or_else(|| format!("awaiting {what}: bad advertised channel: {c}"))?;
                    self.channels.insert(channel.id, channel);
                }
                Ok(Event::Other)
            }
            Some("unadvertise") => {
                for id in value["channelIds"].as_array().into_iter().flatten() {
                    if let Some(id) = id.as_u64() {
                        self.channels.remove(&id);
                    }
                }
                Ok(Event::Other)
            }
            Some("status") => {
                let level = value["level"].as_u64().unwrap_or(u64::MAX);
                let message = value["message"].as_str().unwrap_or("").to_owned();
                self.statuses.push((level, message.clone()));
                Ok(Event::Status(level, message))
            }
            Some(_) => Ok(Event::Other),
            None => Err(format!("awaiting {what}: text frame without op: {value}")),
        }
    }

    fn take_binary(&mut self, bytes: &[u8], what: &str) -> Result<MessageData, String> {
        let Some((&op, rest)) = bytes.split_first() else {
            return Err(format!("awaiting {what}: empty binary frame"));
        };
        if op != OP_MESSAGE_DATA {
            return Err(format!(
                "awaiting {what}: binary frame with opcode {op:#04x}, expected 0x01"
            ));
        }
        if rest.len() < 12 {
            return Err(format!(
                "awaiting {what}: messageData of {} bytes, at least 13",
                bytes.len()
            ));
        }
        let (sub, rest) = rest.split_at(4);
        let (time, payload) = rest.split_at(8);
        let sub = u32::from_le_bytes(sub.try_into().expect("4 bytes"));
        let log_time = u64::from_le_bytes(time.try_into().expect("8 bytes"));
        let Some(topic) = self.subscriptions.get(&sub) else {
            return Err(format!(
                "awaiting {what}: messageData on unknown subscription {sub}"
            ));
        };
        Ok(MessageData {
            topic: topic.clone(),
            log_time,
            payload: payload.to_vec(),
        })
    }

    /// Reads one frame before `deadline`; a timeout is an error starting with "timed out".
    fn read_frame(&mut self, deadline: Instant, what: &str) -> Result<Message, String> {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(format!("timed out awaiting {what}"));
        }
        self.ws
            .get_ref()
            .set_read_timeout(Some(left))
            .map_err(|e| format!("setting the read timeout: {e}"))?;
        match self.ws.read() {
            Ok(Message::Close(frame)) => Err(format!(
                "server closed the connection ({frame:?}) awaiting {what}"
            )),
            Ok(message) => Ok(message),
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                Err(format!("timed out awaiting {what}"))
            }
            Err(e) => Err(format!("reading, awaiting {what}: {e}")),
        }
    }
}

fn parse_channel(c: &Value) -> Option<Channel> {
    Some(Channel {
        id: c["id"].as_u64()?,
        topic: c["topic"].as_str()?.to_owned(),
        encoding: c["encoding"].as_str()?.to_owned(),
        schema_name: c["schemaName"].as_str()?.to_owned(),
        schema_encoding: c["schemaEncoding"].as_str().map(str::to_owned),
        schema: c["schema"].as_str()?.to_owned(),
    })
}
