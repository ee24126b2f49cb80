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

use std::collections::{HashMap, HashSet};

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
            Refusal::Duplicate => f.write_str("a duplicate"),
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

/// The learner's admission state.
#[derive(Debug, Clone, Default)]
pub struct Admission {
    version: u64,
    max_lag: u64,
    seen: HashSet<(Remote, u32, u32, u64)>,
    next_seq: HashMap<(Remote, u32, u32), u64>,
}

impl Admission {
    /// Admission for a learner that accepts batches up to `max_lag` versions old.
    pub fn new(max_lag: u64) -> Self {
        Self {
            max_lag,
            ..Self::default()
        }
    }

    /// The learner now publishes `version`.
    pub fn set_version(&mut self, version: u64) {
        self.version = version;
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
        // Gaps in a sender's sequence numbers are batches that never arrived.
        let next = self
            .next_seq
            .entry((remote, h.actor_id, h.incarnation))
            .or_insert(0);
        let lost = h.batch_seq.saturating_sub(*next);
        counters.lost = counters.lost.saturating_add(lost);
        *next = (*next).max(h.batch_seq.saturating_add(1));
        if self.version - h.policy_version > self.max_lag {
            counters.stale += 1;
            return refuse(Refusal::Stale, lost);
        }
        if !self
            .seen
            .insert((remote, h.actor_id, h.incarnation, h.batch_seq))
        {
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
        a.admit(&header(3, 0, u64::MAX, 0), true, Ok(()), &mut c);
        a.admit(&header(4, 0, u64::MAX, 0), true, Ok(()), &mut c);
        assert_eq!(c.lost, u64::MAX);
    }
}
