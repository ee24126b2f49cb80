//! [`Admission`]: which received rollout batches the learner trains on. A pure type: it sees
//! the header and whether the batch validated, decides, and counts; the collector does the
//! receiving, the logging and the holding.
//!
//! A batch is, in this order: rejected if it failed validation (malformed, another run,
//! another shape) or carries a policy version ahead of the learner's; counted as `lost` for
//! every sequence number its sender skipped; stale if its version is more than `max_lag`
//! behind; rejected if the same (origin, actor, incarnation, sequence number) came before;
//! else accepted (`lagged` when collected with an older version).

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
    /// `Ok(lagged)` to train on it, else why not.
    pub outcome: Result<bool, Refusal>,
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
        counters.lost += lost;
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
        let lagged = h.policy_version < self.version;
        counters.accepted += 1;
        counters.accepted_remote += u64::from(remote);
        counters.accepted_lagged += u64::from(lagged);
        Verdict {
            outcome: Ok(lagged),
            lost,
        }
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
    fn fresh_batches_are_accepted_and_counted_by_origin() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        assert_eq!(
            a.admit(&header(0, 0, 0, 0), false, Ok(()), &mut c).outcome,
            Ok(false)
        );
        assert_eq!(
            a.admit(&header(0, 0, 0, 0), true, Ok(()), &mut c).outcome,
            Ok(false)
        );
        assert_eq!((c.received, c.accepted, c.accepted_remote), (2, 2, 1));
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
        assert_eq!((c.received, c.accepted, c.rejected), (4, 1, 3));
        // Another incarnation of the same actor is another sender.
        assert!(a
            .admit(&header(1, 1, 0, 3), false, Ok(()), &mut c)
            .outcome
            .is_ok());
    }

    #[test]
    fn old_versions_are_stale_beyond_the_lag_and_lagged_within_it() {
        let (mut a, mut c) = (Admission::new(1), Counters::default());
        a.set_version(5);
        assert_eq!(
            a.admit(&header(0, 0, 0, 4), false, Ok(()), &mut c).outcome,
            Ok(true)
        );
        let old = a.admit(&header(0, 0, 1, 3), false, Ok(()), &mut c);
        assert_eq!(old.outcome, Err(Refusal::Stale));
        assert_eq!((c.accepted, c.accepted_lagged, c.stale), (1, 1, 1));
    }

    #[test]
    fn skipped_sequence_numbers_count_as_lost_once() {
        let (mut a, mut c) = (Admission::new(0), Counters::default());
        assert_eq!(a.admit(&header(2, 0, 0, 0), false, Ok(()), &mut c).lost, 0);
        assert_eq!(a.admit(&header(2, 0, 3, 0), false, Ok(()), &mut c).lost, 2);
        // A late arrival of a skipped one is no new loss.
        assert_eq!(a.admit(&header(2, 0, 1, 0), false, Ok(()), &mut c).lost, 0);
        assert_eq!(c.lost, 2);
        assert_eq!(c.accepted, 3);
    }
}
