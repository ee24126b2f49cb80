//! [`WeightsInbox`]: which of the weights messages an actor received it acts on. A pure type:
//! every drained message is validated (run id, checksum, part lengths) and the newest valid
//! one — by (version, request) — is kept; a shutdown, once seen, wins over everything else.

use llpm_transport::roles::DrainedWeights;
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};

/// The messages an actor has received since it last took one.
#[derive(Debug, Clone, Default)]
pub struct WeightsInbox {
    run_id: u64,
    newest: Option<WeightsHeader>,
    body: Vec<u8>,
    shutdown: bool,
    rejected: u64,
}

/// The message to act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    /// The run is over.
    Shutdown,
    /// Weights of this (validated) header; the body is [`WeightsInbox::body`].
    Weights(WeightsHeader),
}

impl WeightsInbox {
    /// An inbox for the messages of run `run_id`.
    pub fn new(run_id: u64) -> Self {
        Self {
            run_id,
            ..Self::default()
        }
    }

    /// Validates one drained message and keeps it if it is the newest so far.
    ///
    /// # Errors
    /// Why the message was dropped (it is counted in [`WeightsInbox::rejected`]).
    pub fn offer(&mut self, drained: DrainedWeights<'_>) -> Result<(), String> {
        let checked = drained.and_then(|(header, body)| {
            WeightsMsg::parse(header, body, Some(self.run_id)).map(|msg| (msg.kind, header, body))
        });
        let (kind, header, body) = match checked {
            Ok(valid) => valid,
            Err(err) => {
                self.rejected += 1;
                return Err(err.to_string());
            }
        };
        if kind == WeightsKind::Shutdown {
            self.shutdown = true;
            return Ok(());
        }
        let key = |h: &WeightsHeader| (h.version, h.request);
        if self.newest.is_none_or(|n| key(&header) > key(&n)) {
            self.newest = Some(header);
            self.body.clear();
            self.body.extend_from_slice(body);
        }
        Ok(())
    }

    /// The message to act on, if any arrived since the last call.
    pub fn take(&mut self) -> Option<Taken> {
        if self.shutdown {
            return Some(Taken::Shutdown);
        }
        self.newest.take().map(Taken::Weights)
    }

    /// The body of the weights last taken.
    pub fn body(&self) -> &[u8] {
        &self.body
    }

    /// Messages dropped as invalid so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_transport::WireError;

    const RUN: u64 = 0xabc;

    fn message(version: u64, request: u64, kind: WeightsKind) -> (WeightsHeader, Vec<u8>) {
        let parts: [&[u8]; 3] = [b"seed = 1\n", b"policy", b"reward"];
        let header = WeightsHeader::new(RUN, version, request, kind, parts);
        (header, parts.concat())
    }

    #[test]
    fn the_newest_valid_message_is_kept_whatever_the_order_of_arrival() {
        let mut inbox = WeightsInbox::new(RUN);
        let (h2, b2) = message(2, 0, WeightsKind::Weights);
        let (h1, b1) = message(1, 3, WeightsKind::Weights);
        inbox.offer(Ok((h2, &b2))).unwrap();
        inbox.offer(Ok((h1, &b1))).unwrap();
        assert_eq!(inbox.take(), Some(Taken::Weights(h2)));
        assert_eq!(inbox.body(), &b2[..]);
        assert_eq!(inbox.take(), None);
        let (h2r, b2r) = message(2, 1, WeightsKind::Weights);
        inbox.offer(Ok((h2r, &b2r))).unwrap();
        assert_eq!(inbox.take(), Some(Taken::Weights(h2r)));
    }

    #[test]
    fn invalid_messages_are_counted_and_never_kept() {
        let mut inbox = WeightsInbox::new(RUN);
        let (h, mut b) = message(1, 0, WeightsKind::Weights);
        b[3] ^= 1;
        let err = inbox.offer(Ok((h, &b))).unwrap_err();
        assert!(err.contains("SHA-256"), "{err}");
        let other_run = WeightsHeader { run_id: 7, ..h };
        assert!(inbox.offer(Ok((other_run, &b))).is_err());
        let undecodable = Err(WireError::Size {
            message: "WeightsMsg",
            field: "message length",
            got: 3,
            expected: 144,
        });
        assert!(inbox.offer(undecodable).is_err());
        assert_eq!(inbox.rejected(), 3);
        assert_eq!(inbox.take(), None);
    }

    #[test]
    fn a_shutdown_wins_over_later_weights() {
        let mut inbox = WeightsInbox::new(RUN);
        let (hs, bs) = message(3, 0, WeightsKind::Shutdown);
        let (h4, b4) = message(4, 0, WeightsKind::Weights);
        inbox.offer(Ok((hs, &bs))).unwrap();
        inbox.offer(Ok((h4, &b4))).unwrap();
        assert_eq!(inbox.take(), Some(Taken::Shutdown));
        assert_eq!(inbox.take(), Some(Taken::Shutdown));
    }
}
