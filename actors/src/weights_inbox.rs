//! [`WeightsInbox`]: which of the weights messages an actor received it acts on. A pure type:
//! every drained message is validated — the learner's signature first, then run id,
//! checksum and part lengths — and the newest valid one, by (version, request), is kept; a
//! shutdown, once seen, wins over everything else.

use llpm_transport::roles::DrainedWeights;
use llpm_transport::signing::Trust;
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};

/// The messages an actor has received since it last took one.
#[derive(Debug, Clone)]
pub struct WeightsInbox {
    run_id: u64,
    trust: Trust,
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
    /// An inbox for the messages of run `run_id` signed by a key of `trust`.
    pub fn new(run_id: u64, trust: Trust) -> Self {
        Self {
            run_id,
            trust,
            newest: None,
            body: Vec::new(),
            shutdown: false,
            rejected: 0,
        }
    }

    /// Validates one drained message and keeps it if it is the newest so far.
    ///
    /// # Errors
    /// Why the message was dropped (it is counted in [`WeightsInbox::rejected`]).
    pub fn offer(&mut self, drained: DrainedWeights<'_>) -> Result<(), String> {
        let checked = drained.and_then(|(header, body)| {
            // Nothing the header describes is read before its signature is checked.
            self.trust.verify(&header)?;
            WeightsMsg::parse(header, body, Some(self.run_id)).map(|msg| (msg.kind, header, body))
        });
        let (kind, header, body) = match checked {
            Ok(valid) => valid,
            Err(err) => {
                self.rejected += 1;
                return Err(err.to_string());
            }
        };
        match kind {
            WeightsKind::Weights => {}
            WeightsKind::Shutdown => {
                self.shutdown = true;
                return Ok(());
            }
            WeightsKind::CarPolicy => {
                self.rejected += 1;
                return Err("a car policy (kind 3) is not weights for an actor".into());
            }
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
    use llpm_transport::signing::WeightsSigner;
    use llpm_transport::WireError;

    const RUN: u64 = 0xabc;

    fn learner() -> WeightsSigner {
        WeightsSigner::from_seed([5; 32])
    }

    fn inbox() -> WeightsInbox {
        WeightsInbox::new(RUN, Trust::key(learner().public()))
    }

    fn signed_by(
        signer: &WeightsSigner,
        version: u64,
        request: u64,
        kind: WeightsKind,
    ) -> (WeightsHeader, Vec<u8>) {
        let parts: [&[u8]; 3] = [b"seed = 1\n", b"policy", b"reward"];
        let mut header = WeightsHeader::new(RUN, version, request, kind, parts);
        signer.sign(&mut header);
        (header, parts.concat())
    }

    fn message(version: u64, request: u64, kind: WeightsKind) -> (WeightsHeader, Vec<u8>) {
        signed_by(&learner(), version, request, kind)
    }

    #[test]
    fn the_newest_valid_message_is_kept_whatever_the_order_of_arrival() {
        let mut inbox = inbox();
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
        let mut inbox = inbox();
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
    fn only_the_learners_signature_is_accepted_and_a_forged_shutdown_is_ignored() {
        let mut inbox = inbox();
        let intruder = WeightsSigner::from_seed([6; 32]);
        // A well-formed message with a valid SHA-256, signed by another key or not at all.
        let (forged, body) = signed_by(&intruder, 9, 0, WeightsKind::Weights);
        let err = inbox.offer(Ok((forged, &body))).unwrap_err();
        assert!(err.contains("signature"), "{err}");
        let unsigned = WeightsHeader {
            signature: [0; 64],
            ..forged
        };
        assert!(inbox.offer(Ok((unsigned, &body))).is_err());
        let (shutdown, body) = signed_by(&intruder, 9, 0, WeightsKind::Shutdown);
        assert!(inbox.offer(Ok((shutdown, &body))).is_err());
        assert_eq!((inbox.rejected(), inbox.take()), (3, None));
        // The learner's own message still goes through; trusting anyone takes the forgery.
        let (h, b) = message(1, 0, WeightsKind::Weights);
        inbox.offer(Ok((h, &b))).unwrap();
        assert_eq!(inbox.take(), Some(Taken::Weights(h)));
        let mut open = WeightsInbox::new(RUN, Trust::Anyone);
        open.offer(Ok((forged, &body))).unwrap();
    }

    #[test]
    fn a_shutdown_wins_over_later_weights() {
        let mut inbox = inbox();
        let (hs, bs) = message(3, 0, WeightsKind::Shutdown);
        let (h4, b4) = message(4, 0, WeightsKind::Weights);
        inbox.offer(Ok((hs, &bs))).unwrap();
        inbox.offer(Ok((h4, &b4))).unwrap();
        assert_eq!(inbox.take(), Some(Taken::Shutdown));
        assert_eq!(inbox.take(), Some(Taken::Shutdown));
    }

    #[test]
    fn a_signed_car_policy_is_not_taken_as_weights() {
        let mut inbox = inbox();
        let (h, b) = message(5, 0, WeightsKind::CarPolicy);
        let err = inbox.offer(Ok((h, &b))).unwrap_err();
        assert!(err.contains("car policy"), "{err}");
        assert_eq!((inbox.rejected(), inbox.take()), (1, None));
    }
}
