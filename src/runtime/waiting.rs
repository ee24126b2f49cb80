//! [`Waiting`]: batches taken off the sources but not judged yet, handed to admission oldest
//! policy version first (in arrival order within a version). An iceoryx2 subscriber hands
//! out the first publisher's samples before any other's, so reading only until an iteration
//! is full let one actor's batches wait behind another's until they went stale; reading all
//! that waits and taking the oldest first uses each batch while it is within `max_lag`.

use llpm_transport::roles::HeldBatch;

use super::admission::Remote;

/// One batch waiting for judgement.
#[derive(Debug)]
struct Entry {
    /// The version its header claims (any value: admission judges it).
    version: u64,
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
        self.entries.push(Entry {
            version: held.header().policy_version,
            arrival: self.arrivals,
            held,
            remote,
        });
        self.arrivals += 1;
    }

    /// The waiting batch of the oldest version, the first to arrive of those.
    pub fn pop_oldest(&mut self) -> Option<(HeldBatch, Remote)> {
        let i = self
            .entries
            .iter()
            .enumerate()
            .min_by_key(|(_, e)| (e.version, e.arrival))?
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
        std::iter::from_fn(|| w.pop_oldest())
            .map(|(b, _)| (b.header().actor_id, b.header().policy_version))
            .collect()
    }

    #[test]
    fn the_oldest_version_goes_first_and_arrival_order_breaks_ties() {
        let mut w = Waiting::default();
        // What iceoryx2 hands over: all of the first publisher's samples, then the second's.
        for (actor, version) in [(1, 4), (1, 5), (1, 5), (0, 4), (0, 3), (2, 5)] {
            w.push(batch(actor, version), false);
        }
        assert_eq!(w.len(), 6);
        assert_eq!(
            drain(&mut w),
            [(0, 3), (1, 4), (0, 4), (1, 5), (1, 5), (2, 5)]
        );
        assert_eq!(w.len(), 0);
    }

    #[test]
    fn room_counts_down_to_zero_and_later_pushes_keep_their_place() {
        let mut w = Waiting::default();
        w.push(batch(0, 7), true);
        w.push(batch(1, 7), false);
        assert_eq!((w.room(3), w.room(2), w.room(1)), (1, 0, 0));
        let (first, remote) = w.pop_oldest().unwrap();
        assert_eq!((first.header().actor_id, remote), (0, true));
        w.push(batch(2, 7), false);
        w.push(batch(3, 6), false);
        assert_eq!(drain(&mut w), [(3, 6), (1, 7), (2, 7)]);
        w.push(batch(4, 1), false);
        w.clear();
        assert!(w.pop_oldest().is_none());
    }
}
