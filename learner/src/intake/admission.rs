//! [`Admission`]: which received rollout batches the learner may train on. A pure type: it
//! sees the header and whether the batch validated, decides, and counts; the collector does
//! the receiving, the logging and the holding.
//!
//! A batch is, on receipt and in this order: rejected if it failed validation (malformed,
//! another run, another shape) or carries a policy version ahead of the learner's; counted as
//! `lost` for every sequence number its sender skipped; stale if its version is more than
//! `max_lag` behind; rejected if the same (origin, actor, incarnation, sequence number) came
//! before; else admissible. An admissible batch is `accepted` when an iteration trains on it
//! ([`Admission::train_on`]; `lagged` when collected with an older version), or stale if it
//! leaves the lag window first ([`Admission::expired`]).
//!
//! Memory is bounded whatever the senders do: each sender's duplicates are judged on its last
//! [`SEQ_WINDOW`] sequence numbers (an older one counts as a duplicate), a remote sender
//! silent beyond the lag window is forgotten at the next version, and at most
//! [`MAX_REMOTE_SENDERS`] remote senders are remembered (the least recently heard of goes
//! first). A remote sender's first batch (or first after it was forgotten) starts its count of
//! sequence numbers; a local actor's count starts at 0.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use llpm_transport::RolloutHeader;

use super::counters::Counters;

/// Where a batch came from: this host's actors or a remote one. Actor ids of the two are
/// separate namespaces.
pub type Remote = bool;

/// Why a batch was not trained on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// It failed validation; the reason says how.
    Invalid(String),
    /// Its policy version is ahead of the learner's.
    Ahead {
        /// The batch's version.
        version: u64,
        /// The learner's.
        learner: u64,
    },
    /// Older than the accepted window (the surplus of an earlier version).
    Stale,
    /// The same batch was received before.
    Duplicate,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Invalid(reason) => f.write_str(reason),
            Refusal::Ahead { version, learner } => write!(
                f,
                "policy version {version} is ahead of the learner's {learner}"
            ),
            Refusal::Stale => f.write_str("older than the accepted versions"),
            Refusal::Duplicate => f.write_str("a duplicate (or older than its sender's last 256)"),
        }
    }
}

/// The decision on one batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verdict {
    /// `Ok(())` if it may be trained on, else why not.
    pub outcome: Result<(), Refusal>,
    /// Batches of the same sender that this one shows were never received.
    pub lost: u64,
}

/// The sequence numbers of each sender that duplicates are looked for among: its newest.
pub const SEQ_WINDOW: u64 = 256;

/// Most remote senders remembered at once.
pub const MAX_REMOTE_SENDERS: usize = 4096;

/// Versions beyond the lag window after which a silent remote sender is forgotten.
const FORGET_AFTER_VERSIONS: u64 = 2;

/// One sender: an actor incarnation of this host or a remote one.
type SenderKey = (Remote, u32, u32);

/// What admission remembers of one sender.
#[derive(Debug, Clone, Default)]
struct SenderState {
    /// The sequence number after the highest one received.
    next: u64,
    /// Sequence numbers received within the window below `next`.
    recent: BTreeSet<u64>,
    /// The learner's version when its last batch came.
    last_version: u64,
    /// When its last batch came, in batches received.
    last_arrival: u64,
}

/// The learner's admission state.
#[derive(Debug, Clone, Default)]
pub struct Admission {
    version: u64,
    max_lag: u64,
    senders: HashMap<SenderKey, SenderState>,
    /// The remote senders by their last arrival, least recent first.
    remote_by_arrival: BTreeMap<u64, SenderKey>,
    arrivals: u64,
}

impl Admission {
    /// Admission for a learner that accepts batches up to `max_lag` versions old.
    pub fn new(max_lag: u64) -> Self {
        Self {
            max_lag,
            ..Self::default()
        }
    }

    /// The learner now publishes `version`: remote senders silent since before the lag
    /// window (and [`FORGET_AFTER_VERSIONS`] more) are forgotten.
    pub fn set_version(&mut self, version: u64) {
        self.version = version;
        let horizon = self.max_lag.saturating_add(FORGET_AFTER_VERSIONS);
        let by_arrival = &mut self.remote_by_arrival;
        self.senders.retain(|&(remote, ..), s| {
            let keep = !remote || s.last_version.saturating_add(horizon) >= version;
            if !keep {
                by_arrival.remove(&s.last_arrival);
            }
            keep
        });
    }

    /// How many senders admission remembers now.
    pub fn tracked_senders(&self) -> usize {
        self.senders.len()
    }

    /// The state of sender `key`, whose batch with sequence number `seq` arrives now (made,
    /// and room made for it, on its first batch).
    fn sender(&mut self, key: SenderKey, seq: u64) -> &mut SenderState {
        let arrival = self.arrivals;
        self.arrivals += 1;
        let remote = key.0;
        if !self.senders.contains_key(&key) {
            if remote && self.remote_by_arrival.len() >= MAX_REMOTE_SENDERS {
                if let Some((_, oldest)) = self.remote_by_arrival.pop_first() {
                    self.senders.remove(&oldest);
                }
            }
            // A remote sender may join (or come back) at any sequence number.
            let next = if remote { seq } else { 0 };
            let state = SenderState {
                next,
                ..SenderState::default()
            };
            self.senders.insert(key, state);
        }
        let state = self.senders.get_mut(&key).expect("inserted above");
        if remote {
            self.remote_by_arrival.remove(&state.last_arrival);
            self.remote_by_arrival.insert(arrival, key);
        }
        state.last_arrival = arrival;
        state
    }

    /// Decides on a batch with header `h` from `remote`, whose validation gave `validation`,
    /// and counts it in `counters`.
    pub fn admit(
        &mut self,
        h: &RolloutHeader,
        remote: Remote,
        validation: Result<(), String>,
        counters: &mut Counters,
    ) -> Verdict {
        counters.received += 1;
        let refuse = |refusal: Refusal, lost: u64| Verdict {
            outcome: Err(refusal),
            lost,
        };
        if let Err(reason) = validation {
            counters.rejected += 1;
            return refuse(Refusal::Invalid(reason), 0);
        }
        if h.policy_version > self.version {
            counters.rejected += 1;
            return refuse(
                Refusal::Ahead {
                    version: h.policy_version,
                    learner: self.version,
                },
                0,
            );
        }
        let (version, max_lag) = (self.version, self.max_lag);
        let seq = h.batch_seq;
        let sender = self.sender((remote, h.actor_id, h.incarnation), seq);
        sender.last_version = version;
        // Gaps in a sender's sequence numbers are batches that never arrived.
        let lost = seq.saturating_sub(sender.next);
        counters.lost = counters.lost.saturating_add(lost);
        sender.next = sender.next.max(seq.saturating_add(1));
        if version - h.policy_version > max_lag {
            counters.stale += 1;
            return refuse(Refusal::Stale, lost);
        }
        let floor = sender.next.saturating_sub(SEQ_WINDOW);
        let fresh = seq >= floor && sender.recent.insert(seq);
        while sender.recent.first().is_some_and(|&s| s < floor) {
            sender.recent.pop_first();
        }
        if !fresh {
            counters.rejected += 1;
            return refuse(Refusal::Duplicate, lost);
        }
        Verdict {
            outcome: Ok(()),
            lost,
        }
    }

    /// The oldest version still within the lag window.
    pub fn oldest_admissible(&self) -> u64 {
        self.version.saturating_sub(self.max_lag)
    }

    /// An iteration trains on the admissible batch with header `h` from `remote`: counts it
    /// as accepted, and returns whether it is lagged (of an older version than the learner's).
    pub fn train_on(&self, h: &RolloutHeader, remote: Remote, counters: &mut Counters) -> bool {
        let lagged = h.policy_version < self.version;
        counters.accepted += 1;
        counters.accepted_remote += u64::from(remote);
        counters.accepted_lagged += u64::from(lagged);
        lagged
    }

    /// `n` admissible batches left the lag window (or their sender's share) untrained on.
    pub fn expired(&self, n: usize, counters: &mut Counters) {
        counters.stale = counters.stale.saturating_add(n as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_transport::RolloutLayout;

    fn header(actor: u32, incarnation: u32, seq: u64, version: u64) -> RolloutHeader {
        let layout = RolloutLayout {
            steps: 2,
            envs: 1,
            obs_dim: 1,
            act_dim: 1,
        };
        let mut h = RolloutHeader::new(7, actor, version, layout);
        h.incarnation = incarnation;
        h.batch_seq = seq;
        h
    }

    #[test]
    fn batches_count_as_accepted_when_trained_on_by_origin_and_lag() {
        let (mut a, mut c) = (Admission::new(1), Counters::default());
        a.set_version(4);
        let (local, remote) = (header(0, 0, 0, 4), header(0, 0, 0, 3));
        assert_eq!(a.admit(&local, false, Ok(()), &mut c).outcome, Ok(()));
        assert_eq!(a.admit(&remote, true, Ok(()), &mut c).outcome, Ok(()));
        assert_eq!((c.received, c.accepted), (2, 0));
        assert!(!a.train_on(&local, false, &mut c));
        assert!(a.train_on(&remote, true, &mut c));
        assert_eq!(
            (c.accepted, c.accepted_remote, c.accepted_lagged),
            (2, 1, 1)
        );
        // Lagged is judged at training time: a batch admitted fresh may be trained on later.
        a.set_version(5);
        assert!(a.train_on(&local, false, &mut c));
        assert_eq!((c.rejected, c.stale, c.lost), (0, 0, 0));
    }

    #[test]
    fn invalid_future_and_duplicate_batches_are_rejected() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        a.set_version(3);
        let bad = a.admit(&header(1, 0, 0, 3), false, Err("NaN in obs".into()), &mut c);
        assert_eq!(bad.outcome, Err(Refusal::Invalid("NaN in obs".into())));
        let ahead = a.admit(&header(1, 0, 0, 4), false, Ok(()), &mut c);
        assert_eq!(
            ahead.outcome,
            Err(Refusal::Ahead {
                version: 4,
                learner: 3
            })
        );
        assert!(a
            .admit(&header(1, 0, 0, 3), false, Ok(()), &mut c)
            .outcome
            .is_ok());
        let again = a.admit(&header(1, 0, 0, 3), false, Ok(()), &mut c);
        assert_eq!(again.outcome, Err(Refusal::Duplicate));
        assert_eq!((c.received, c.rejected), (4, 3));
        // Another incarnation of the same actor is another sender.
        assert!(a
            .admit(&header(1, 1, 0, 3), false, Ok(()), &mut c)
            .outcome
            .is_ok());
    }

    #[test]
    fn old_versions_are_stale_beyond_the_lag_on_receipt_or_when_they_expire() {
        let (mut a, mut c) = (Admission::new(1), Counters::default());
        a.set_version(5);
        assert_eq!(a.oldest_admissible(), 4);
        assert!(a
            .admit(&header(0, 0, 0, 4), false, Ok(()), &mut c)
            .outcome
            .is_ok());
        let old = a.admit(&header(0, 0, 1, 3), false, Ok(()), &mut c);
        assert_eq!(old.outcome, Err(Refusal::Stale));
        assert_eq!(c.stale, 1);
        a.expired(2, &mut c);
        assert_eq!((c.accepted, c.stale), (0, 3));
        assert_eq!(Admission::new(9).oldest_admissible(), 0);
    }

    #[test]
    fn skipped_sequence_numbers_count_as_lost_once_and_a_huge_gap_saturates() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        assert_eq!(a.admit(&header(2, 0, 0, 0), false, Ok(()), &mut c).lost, 0);
        assert_eq!(a.admit(&header(2, 0, 3, 0), false, Ok(()), &mut c).lost, 2);
        // A late arrival of a skipped one is no new loss.
        assert_eq!(a.admit(&header(2, 0, 1, 0), false, Ok(()), &mut c).lost, 0);
        assert_eq!(c.lost, 2);
        // A forged sequence number far ahead, twice (another sender each time).
        a.admit(&header(3, 0, u64::MAX, 0), false, Ok(()), &mut c);
        a.admit(&header(4, 0, u64::MAX, 0), false, Ok(()), &mut c);
        assert_eq!(c.lost, u64::MAX);
    }

    #[test]
    fn a_remote_sender_starts_its_count_at_its_first_batch() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        assert_eq!(a.admit(&header(9, 0, 40, 0), true, Ok(()), &mut c).lost, 0);
        assert_eq!(a.admit(&header(9, 0, 42, 0), true, Ok(()), &mut c).lost, 1);
        // A local actor's count starts at 0.
        assert_eq!(a.admit(&header(9, 0, 3, 0), false, Ok(()), &mut c).lost, 3);
    }

    #[test]
    fn duplicates_are_judged_on_each_senders_newest_sequence_numbers() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        for seq in 0..SEQ_WINDOW + 10 {
            assert!(a
                .admit(&header(1, 0, seq, 0), false, Ok(()), &mut c)
                .outcome
                .is_ok());
        }
        let again = |a: &mut Admission, c: &mut Counters, seq| {
            a.admit(&header(1, 0, seq, 0), false, Ok(()), c).outcome
        };
        assert_eq!(
            again(&mut a, &mut c, SEQ_WINDOW + 9),
            Err(Refusal::Duplicate)
        );
        // Below the window: refused as well, though no longer remembered one by one.
        assert_eq!(again(&mut a, &mut c, 3), Err(Refusal::Duplicate));
        let s = &a.senders[&(false, 1, 0)];
        assert!(s.recent.len() as u64 <= SEQ_WINDOW, "{}", s.recent.len());
    }

    #[test]
    fn admission_memory_stays_bounded_under_a_flood_of_sender_ids() {
        let (mut a, mut c) = (Admission::new(1), Counters::default());
        a.set_version(3);
        // Two honest actors: a local one and a remote one.
        a.admit(&header(0, 0, 0, 3), false, Ok(()), &mut c);
        a.admit(&header(7, 0, 0, 3), true, Ok(()), &mut c);
        // A flood of 100 000 fake remote ids within one version: at most the cap remembered.
        // The honest remote actor goes on delivering meanwhile, so it stays.
        let mut seq = 0;
        for id in 1000..101_000 {
            a.admit(&header(id, 0, id.into(), 3), true, Ok(()), &mut c);
            assert!(a.tracked_senders() <= MAX_REMOTE_SENDERS + 1);
            if id % 1000 == 0 {
                seq += 1;
                a.admit(&header(7, 0, seq, 3), true, Ok(()), &mut c);
            }
        }
        assert_eq!(a.tracked_senders(), MAX_REMOTE_SENDERS + 1);
        assert_eq!(c.lost, 0, "a fake id's first batch starts its count");
        // Beyond the lag window (1) and two more versions, the silent remote ids are
        // forgotten; the honest remote actor that goes on delivering is kept, and so is the
        // local actor.
        for version in 4..=7 {
            a.set_version(version);
            seq += 1;
            a.admit(&header(7, 0, seq, version), true, Ok(()), &mut c);
        }
        assert_eq!(a.tracked_senders(), 2);
        assert!(a.senders.contains_key(&(true, 7, 0)) && a.senders.contains_key(&(false, 0, 0)));
        assert_eq!(a.remote_by_arrival.len(), 1);
        assert_eq!(c.lost, 0, "actor 7's sequence numbers are all there");
        a.admit(&header(7, 0, seq + 3, 7), true, Ok(()), &mut c);
        assert_eq!(c.lost, 2);
    }
}
