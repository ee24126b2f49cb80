//! Why a Zenoh link did not come up, in llpm's words. Zenoh logs a failed connection attempt
//! (at debug level) and a connection its TLS listener refused (at warn level, with a hint about
//! open-file limits that does not apply) where llpm's default log filter hides them;
//! [`RefusalLayer`] records each one here and, when asked to, prints it as one warning,
//! at most one a [`PRINT_EVERY`] per kind so that a peer retrying in a loop cannot flood the log.
//!
//! [`NetSession::link_status`](super::NetSession::link_status) reads the record: an actor that
//! got no weights says whether it reached a peer at all, and if not, what the last attempt
//! met (`invalid peer certificate: BadSignature`, `Connection refused`, …).

use std::collections::VecDeque;
use std::fmt::{self, Write as _};
use std::sync::{Mutex, PoisonError};
use std::time::{Duration, Instant};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Metadata, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::{FormatTime, SystemTime};
use tracing_subscriber::layer::{Context, Filter};
use tracing_subscriber::Layer;

/// At most one printed line per kind in this time; the others are counted.
pub const PRINT_EVERY: Duration = Duration::from_secs(5);
/// Refusals kept for [`recent`] (the oldest go first).
pub const KEPT: usize = 64;
/// The longest reason kept, in bytes (zenoh's messages are short; a peer's are not ours).
const MAX_REASON: usize = 300;

/// Zenoh's target and message of a failed connection attempt (`... configured peer EP! why`).
const CONNECT_TARGET: &str = "zenoh::net::runtime::orchestrator";
const CONNECT_PREFIX: &str = "Unable to connect to ";
/// Zenoh's target of its TLS link, and the hint it appends to an accept that failed.
const TLS_TARGET: &str = "zenoh_link_tls";
const ACCEPT_HINT: &str = ". Hint: increase the system open file limit.";

/// Which side a link failed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefusalKind {
    /// This session's attempt to connect to an endpoint failed (refused, unreachable, or the
    /// other end's certificate or handshake was not accepted).
    Connect,
    /// This session's TLS listener refused a connection (a certificate of another CA, an
    /// expired one, plain TCP on a TLS port).
    Accept,
}

/// One failed link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The side it failed on.
    pub kind: RefusalKind,
    /// The endpoint connected to (`tls/127.0.0.1:7447`); `None` for [`RefusalKind::Accept`].
    pub endpoint: Option<String>,
    /// What zenoh said, without its source location and retry note.
    pub reason: String,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.kind, &self.endpoint) {
            (RefusalKind::Connect, Some(ep)) => {
                write!(f, "could not connect to {ep}: {}", self.reason)
            }
            (RefusalKind::Connect, None) => write!(f, "could not connect: {}", self.reason),
            (RefusalKind::Accept, _) => {
                write!(f, "refused an incoming connection: {}", self.reason)
            }
        }
    }
}

struct Record {
    recent: VecDeque<Refusal>,
    counts: [u64; 2],
    last_print: [Option<Instant>; 2],
    unprinted: [u64; 2],
}

static RECORD: Mutex<Record> = Mutex::new(Record {
    recent: VecDeque::new(),
    counts: [0; 2],
    last_print: [None; 2],
    unprinted: [0; 2],
});

fn slot(kind: RefusalKind) -> usize {
    match kind {
        RefusalKind::Connect => 0,
        RefusalKind::Accept => 1,
    }
}

/// The refusals recorded so far in this process, oldest first (the last [`KEPT`]).
pub fn recent() -> Vec<Refusal> {
    let record = RECORD.lock().unwrap_or_else(PoisonError::into_inner);
    record.recent.iter().cloned().collect()
}

/// How many refusals of `kind` this process recorded.
pub fn count(kind: RefusalKind) -> u64 {
    RECORD.lock().unwrap_or_else(PoisonError::into_inner).counts[slot(kind)]
}

/// The last failed attempt to connect to one of `endpoints` (zenoh's spelling,
/// `tls/host:port`).
pub fn last_connect_failure(endpoints: &[String]) -> Option<Refusal> {
    let record = RECORD.lock().unwrap_or_else(PoisonError::into_inner);
    record
        .recent
        .iter()
        .rev()
        .find(|r| {
            r.kind == RefusalKind::Connect
                && r.endpoint.as_ref().is_some_and(|ep| endpoints.contains(ep))
        })
        .cloned()
}

/// Records `refusal`; returns the line to print (with how many went unprinted before it)
/// when `print` and the kind's last line is [`PRINT_EVERY`] old.
fn note(refusal: Refusal, print: bool, now: Instant) -> Option<String> {
    let mut record = RECORD.lock().unwrap_or_else(PoisonError::into_inner);
    let i = slot(refusal.kind);
    record.counts[i] += 1;
    let line = if print && record.last_print[i].is_none_or(|t| now - t >= PRINT_EVERY) {
        record.last_print[i] = Some(now);
        let unprinted = std::mem::take(&mut record.unprinted[i]);
        Some(match unprinted {
            0 => refusal.to_string(),
            n => format!("{refusal} (and {n} more like it since the last report)"),
        })
    } else {
        record.unprinted[i] += 1;
        None
    };
    if record.recent.len() == KEPT {
        record.recent.pop_front();
    }
    record.recent.push_back(refusal);
    line
}

/// The refusal an event of zenoh's describes, if it describes one.
fn parse(target: &str, level: Level, message: &str) -> Option<Refusal> {
    if target.starts_with(CONNECT_TARGET) {
        let rest = message.strip_prefix(CONNECT_PREFIX)?;
        let rest = rest.strip_prefix("configured peer ").unwrap_or(rest);
        let (endpoint, reason) = rest.split_once('!')?;
        return Some(Refusal {
            kind: RefusalKind::Connect,
            endpoint: Some(endpoint.trim().to_owned()),
            reason: clean(reason),
        });
    }
    if target.starts_with(TLS_TARGET) && level == Level::WARN {
        let reason = message.strip_suffix(ACCEPT_HINT)?;
        return Some(Refusal {
            kind: RefusalKind::Accept,
            endpoint: None,
            reason: clean(reason),
        });
    }
    None
}

/// Zenoh's reason without its retry note and source location, at most [`MAX_REASON`] bytes.
fn clean(reason: &str) -> String {
    let mut reason = reason.trim();
    if let Some(i) = reason.find(". Retry in ") {
        reason = &reason[..i];
    }
    if let Some(i) = reason.find(" at /") {
        reason = &reason[..i];
    }
    let mut end = reason.len().min(MAX_REASON);
    while !reason.is_char_boundary(end) {
        end -= 1;
    }
    reason[..end].trim_end_matches('.').to_owned()
}

/// Lets through only the events [`parse`] may read: zenoh's connection attempts (debug) and
/// its TLS link's warnings.
struct ZenohLinks;

impl<S> Filter<S> for ZenohLinks {
    fn enabled(&self, meta: &Metadata<'_>, _: &Context<'_, S>) -> bool {
        let target = meta.target();
        (target.starts_with(CONNECT_TARGET) && *meta.level() <= Level::DEBUG)
            || (target.starts_with(TLS_TARGET) && *meta.level() <= Level::WARN)
    }
}

/// The `tracing` layer that records (and with `print`, prints) zenoh's failed links; install
/// it beside the log's formatter (`registry().with(fmt).with(RefusalLayer::new(true).filtered())`).
#[derive(Debug, Clone, Copy)]
pub struct RefusalLayer {
    print: bool,
}

impl RefusalLayer {
    /// A layer that prints a warning per refusal (rate-limited) when `print`.
    pub fn new(print: bool) -> Self {
        Self { print }
    }

    /// This layer with its own filter: it sees zenoh's link events whatever the log's level.
    pub fn filtered<S>(self) -> impl Layer<S>
    where
        S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
    {
        self.with_filter(ZenohLinks)
    }
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for RefusalLayer {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let meta = event.metadata();
        let mut message = Message(String::new());
        event.record(&mut message);
        let Some(refusal) = parse(meta.target(), *meta.level(), &message.0) else {
            return;
        };
        if let Some(line) = note(refusal, self.print, Instant::now()) {
            let mut stamp = String::new();
            let _ = SystemTime.format_time(&mut Writer::new(&mut stamp));
            eprintln!("{stamp}  WARN zenoh: {line}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenohs_messages_are_read_into_endpoint_and_reason() {
        let connect = parse(
            "zenoh::net::runtime::orchestrator",
            Level::DEBUG,
            "Unable to connect to configured peer tls/127.0.0.1:17535! Can not create a new TLS \
             link bound to IpAddress(V4(Ipv4Addr([127, 0, 0, 1]))): invalid peer certificate: \
             BadSignature at /root/.cargo/registry/src/x/zenoh-link-tls-1.10.2/src/unicast.rs:381. \
             Retry in 1s.",
        )
        .unwrap();
        assert_eq!(connect.kind, RefusalKind::Connect);
        assert_eq!(connect.endpoint.as_deref(), Some("tls/127.0.0.1:17535"));
        assert!(
            connect
                .reason
                .ends_with("invalid peer certificate: BadSignature"),
            "{}",
            connect.reason
        );
        let accept = parse(
            "zenoh_link_tls::unicast",
            Level::WARN,
            "invalid peer certificate: UnknownIssuer. Hint: increase the system open file limit.",
        )
        .unwrap();
        assert_eq!(
            accept.to_string(),
            "refused an incoming connection: invalid peer certificate: UnknownIssuer"
        );
        // Other events of the same targets are no refusals.
        assert_eq!(
            parse(
                "zenoh::net::runtime::orchestrator",
                Level::DEBUG,
                "Try to connect: x"
            ),
            None
        );
        assert_eq!(
            parse(
                "zenoh_link_tls::unicast",
                Level::WARN,
                "Error getting client cert common name"
            ),
            None
        );
        assert_eq!(
            parse("llpm", Level::DEBUG, "Unable to connect to a! b"),
            None
        );
    }

    #[test]
    fn a_long_reason_is_cut_on_a_character_boundary() {
        let reason = "é".repeat(400);
        let cut = clean(&reason);
        assert!(cut.len() <= MAX_REASON && cut.chars().all(|c| c == 'é'));
    }

    #[test]
    fn a_flood_prints_one_line_per_period_and_counts_the_rest() {
        let t0 = Instant::now();
        let refused = |n: u32| Refusal {
            kind: RefusalKind::Accept,
            endpoint: None,
            reason: format!("test flood {n}"),
        };
        let before = count(RefusalKind::Accept);
        // Other tests of this binary may print in the same period: only this one notes
        // accepts after the first line below, at instants of its own.
        let first = note(refused(0), true, t0 + Duration::from_secs(1_000_000));
        assert!(first.is_some());
        let printed: Vec<_> = (1..=100)
            .filter_map(|n| {
                note(
                    refused(n),
                    true,
                    t0 + Duration::from_secs(1_000_000) + Duration::from_millis(n.into()),
                )
            })
            .collect();
        assert!(printed.is_empty(), "{printed:?}");
        let later = note(refused(101), true, t0 + Duration::from_secs(1_000_006)).unwrap();
        assert!(
            later.ends_with("(and 100 more like it since the last report)"),
            "{later}"
        );
        assert_eq!(count(RefusalKind::Accept) - before, 102);
        let kept = recent();
        assert_eq!(kept.len(), KEPT, "the record is bounded");
        assert_eq!(kept.last().unwrap().reason, "test flood 101");
        // Without `print`, nothing is printed.
        assert_eq!(
            note(refused(102), false, t0 + Duration::from_secs(2_000_000)),
            None
        );
    }
}
