//! [`Waiting`]: batches taken off the sources but not judged yet, handed to admission newest
//! policy version first and, within a version, one of each sender before a second of any
//! (then in arrival order). An iceoryx2 subscriber hands out the first publisher's samples
//! before any other's, so reading only until an iteration was full let one actor's batches
//! wait behind another's until they went stale; now every waiting batch is seen, the
//! freshest are trained on, and every actor gets its turn.

use llpm_transport::roles::HeldBatch;

use super::admission::Remote;

/// One batch waiting for judgement.
#[derive(Debug)]
struct Entry {
    /// The version its header claims (any value: admission judges it).
    version: u64,
    /// Earlier arrivals of the same sender and version still waiting.
    rank: usize,
    arrival: u64,
    held: HeldBatch,
    remote: Remote,
}

/// The waiting batches; at most `limit` of them (see [`Waiting::room`]).
#[derive(Debug, Default)]
pub struct Waiting {
    entries: Vec<Entry>,
    arrivals: u64,
}

impl Waiting {
    /// How many more may be read off the sources when at most `limit` may wait.
    pub fn room(&self, limit: usize) -> usize {
        limit.saturating_sub(self.entries.len())
    }

    /// Keeps a batch read off a source.
    pub fn push(&mut self, held: HeldBatch, remote: Remote) {
        let h = held.header();
        let rank = self
            .entries
            .iter()
            .filter(|e| {
                let o = e.held.header();
                e.remote == remote && o.actor_id == h.actor_id && e.version == h.policy_version
            })
            .count();
        self.entries.push(Entry {
            version: h.policy_version,
            rank,
            arrival: self.arrivals,
            held,
            remote,
        });
        self.arrivals += 1;
    }

    /// The next batch to judge: of the newest version, the sender's earliest waiting one, the
    /// sender with the fewest batches of that version ahead of it first, then by arrival.
    pub fn pop_next(&mut self) -> Option<(HeldBatch, Remote)> {
        let i = self
            .entries
            .iter()
            .enumerate()
            .min_by_key(|(_, e)| (std::cmp::Reverse(e.version), e.rank, e.arrival))?
            .0;
        let e = self.entries.swap_remove(i);
        Some((e.held, e.remote))
    }

    /// Drops every waiting batch (releasing shared memory).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// How many wait.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_transport::{RolloutHeader, RolloutLayout};

    fn batch(actor: u32, version: u64) -> HeldBatch {
        let layout = RolloutLayout {
            steps: 1,
            envs: 1,
            obs_dim: 1,
            act_dim: 1,
        };
        HeldBatch::Owned {
            header: RolloutHeader::new(1, actor, version, layout),
            body: Vec::new(),
        }
    }

    fn drain(w: &mut Waiting) -> Vec<(u32, u64)> {
        std::iter::from_fn(|| w.pop_next())
            .map(|(b, _)| (b.header().actor_id, b.header().policy_version))
            .collect()
    }

    #[test]
    fn the_newest_version_goes_first_one_batch_of_each_sender_at_a_time() {
        let mut w = Waiting::default();
        // What iceoryx2 hands over: all of the first publisher's samples, then the second's.
        for (actor, version) in [(1, 4), (1, 5), (1, 5), (0, 4), (0, 5), (0, 3), (2, 5)] {
            w.push(batch(actor, version), false);
        }
        assert_eq!(w.len(), 7);
        assert_eq!(
            drain(&mut w),
            [(1, 5), (0, 5), (2, 5), (1, 5), (1, 4), (0, 4), (0, 3)]
        );
        assert_eq!(w.len(), 0);
    }

    #[test]
    fn a_remote_sender_is_not_the_local_actor_of_the_same_id() {
        let mut w = Waiting::default();
        w.push(batch(0, 7), false);
        w.push(batch(0, 7), false);
        w.push(batch(0, 7), true);
        assert_eq!((w.room(4), w.room(3), w.room(1)), (1, 0, 0));
        let order: Vec<bool> = std::iter::from_fn(|| w.pop_next())
            .map(|(_, r)| r)
            .collect();
        assert_eq!(order, [false, true, false]);
    }

    #[test]
    fn later_arrivals_take_their_place_among_those_still_waiting() {
        let mut w = Waiting::default();
        w.push(batch(0, 6), false);
        w.push(batch(1, 6), false);
        let (first, _) = w.pop_next().unwrap();
        assert_eq!(first.header().actor_id, 0);
        w.push(batch(0, 6), false);
        w.push(batch(3, 7), false);
        assert_eq!(drain(&mut w), [(3, 7), (1, 6), (0, 6)]);
        w.push(batch(4, 1), false);
        w.clear();
        assert!(w.pop_next().is_none());
    }
}
