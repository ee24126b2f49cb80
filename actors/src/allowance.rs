//! [`Allowance`]: how many batches an actor may send before it hears from the learner again.
//! Synchronous (`max_lag = 0`): one per (version, request). Lagged with `take = "fixed"`: one
//! per version seen plus one collected ahead, while the learner updates, so that the next
//! iteration finds it waiting; more would only go stale, and on a small machine take CPU
//! from the update. Lagged with `take = "all"`: `max_lag + 1` per version, all trained on.
//! Each request of the learner (an actor died, a slot retired, a stall, a lagged iteration
//! that took two batches of one actor or is short) grants one more, within those bounds.

use crate::Take;

/// An actor's permission to collect, updated by each weights message it takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Allowance {
    /// Batches that may be sent now.
    left: u64,
    /// Most batches the allowance may hold (fixed take), or grant per version (take all).
    most: u64,
    /// `take = "all"`: every version grants `most` afresh.
    per_version: bool,
    /// (version, request) of the last weights message.
    last: Option<(u64, u64)>,
}

impl Allowance {
    /// The allowance of an actor of a run with `max_lag` and `take`, before any weights.
    pub fn new(max_lag: u64, take: Take) -> Self {
        let (most, per_version) = match (max_lag, take) {
            (0, _) => (1, false),
            (_, Take::Fixed) => (2, false),
            (lag, Take::All) => (lag.saturating_add(1), true),
        };
        Self {
            left: 0,
            most,
            per_version,
            last: None,
        }
    }

    /// The actor took weights `(version, request)`; returns whether they are newer than the
    /// last. A learner's keys only grow (a resumed run has a new run id), so an older or the
    /// same message again (a replay) grants nothing.
    pub fn heard(&mut self, version: u64, request: u64) -> bool {
        let key = (version, request);
        match self.last {
            Some(last) if key <= last => return false,
            None => self.left = self.most,
            Some((v, _)) if version > v => {
                self.left = if self.per_version {
                    self.most
                } else {
                    self.left.saturating_add(version - v).min(self.most)
                };
            }
            // A request of the version at hand: one more batch.
            Some(_) => self.left = self.left.saturating_add(1).min(self.most),
        }
        self.last = Some(key);
        true
    }

    /// Whether a batch may be collected now.
    pub fn may_send(&self) -> bool {
        self.left > 0
    }

    /// A batch was sent.
    pub fn sent(&mut self) {
        self.left = self.left.saturating_sub(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Batches sent, sending whenever allowed, after each message of `messages`.
    fn sends(mut a: Allowance, messages: &[(u64, u64)]) -> Vec<u64> {
        messages
            .iter()
            .map(|&(v, r)| {
                a.heard(v, r);
                let mut n = 0;
                while a.may_send() {
                    a.sent();
                    n += 1;
                }
                n
            })
            .collect()
    }

    #[test]
    fn synchronous_actors_send_one_batch_per_version_and_request() {
        let a = Allowance::new(0, Take::Fixed);
        assert_eq!(
            sends(a, &[(0, 0), (0, 0), (0, 1), (1, 0), (3, 0), (3, 2)]),
            [1, 0, 1, 1, 1, 1]
        );
        assert!(!Allowance::new(0, Take::All).may_send());
    }

    #[test]
    fn lagged_actors_with_a_fixed_take_keep_one_batch_ahead() {
        let a = Allowance::new(5, Take::Fixed);
        // Two at the start (one ahead), then one per version: the learner takes one per
        // actor and iteration. A jump over versions gives two, as at the start, not seven.
        assert_eq!(sends(a, &[(0, 0), (1, 0), (2, 0), (9, 0)]), [2, 1, 1, 2]);
        // An actor still busy when versions pass keeps at most two to send.
        let mut a = Allowance::new(1, Take::Fixed);
        a.heard(0, 0);
        a.sent();
        a.heard(1, 0);
        a.heard(2, 0);
        let mut n = 0;
        while a.may_send() {
            a.sent();
            n += 1;
        }
        assert_eq!(n, 2);
        // A request grants one more, also to an idle actor.
        assert_eq!(sends(a, &[(2, 1), (2, 1), (2, 2)]), [1, 0, 1]);
    }

    #[test]
    fn lagged_actors_taking_all_send_max_lag_plus_one_per_version() {
        let a = Allowance::new(2, Take::All);
        assert_eq!(sends(a, &[(0, 0), (1, 0), (1, 1), (4, 0)]), [3, 3, 1, 3]);
    }

    #[test]
    fn the_same_or_an_older_message_again_grants_nothing() {
        let mut a = Allowance::new(1, Take::Fixed);
        assert!(a.heard(3, 1));
        a.sent();
        a.sent();
        assert!(!a.heard(3, 1));
        assert!(!a.heard(3, 0));
        assert!(!a.heard(2, 7));
        assert!(!a.may_send());
        assert_eq!(sends(a, &[(2, 0), (3, 2)]), [0, 1]);
    }
}
