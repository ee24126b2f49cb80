//! [`Waiting`]: batches that passed admission on receipt (checked in the order each sender sent
//! them) but are not trained on yet. An iteration takes from the sender it took fewest from in
//! this round first, and of those the oldest version first (then arrival order): in lag mode
//! the batch an actor collected ahead, during the update, is trained on before the one it
//! collected since, so that the next iteration again finds one waiting. A batch that falls out
//! of the lag window, or is more than its sender's share behind, goes stale.
//! An iceoryx2 subscriber hands out its first publisher's samples before any other's: taking
//! only what was read until an iteration was full let one actor's batches wait behind
//! another's until they went stale.

use std::collections::HashMap;

use llpm_transport::roles::HeldBatch;

use super::admission::Remote;

/// Who sent a batch, for fairness: an actor of this host or a remote one.
pub type Sender = (u32, Remote);

/// One admissible batch.
#[derive(Debug)]
struct Entry {
    version: u64,
    arrival: u64,
    sender: Sender,
    held: HeldBatch,
}

/// The admissible batches not trained on yet: at most `per_sender` of each sender (see
/// [`Waiting::new`]).
#[derive(Debug)]
pub struct Waiting {
    entries: Vec<Entry>,
    arrivals: u64,
    per_sender: usize,
    /// Batches taken from each sender since [`Waiting::new_round`].
    taken: HashMap<Sender, usize>,
}

impl Waiting {
    /// Keeps at most `per_sender` batches of each sender (at least 1): the newest.
    pub fn new(per_sender: usize) -> Self {
        Self {
            entries: Vec::new(),
            arrivals: 0,
            per_sender: per_sender.max(1),
            taken: HashMap::new(),
        }
    }

    /// How many wait.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Keeps an admissible batch from `sender`; returns the batch it pushed out (the sender's
    /// oldest) when the sender already had `per_sender` waiting.
    pub fn push(&mut self, held: HeldBatch, sender: Sender) -> Option<HeldBatch> {
        self.entries.push(Entry {
            version: held.header().policy_version,
            arrival: self.arrivals,
            sender,
            held,
        });
        self.arrivals += 1;
        let of_sender = self.entries.iter().filter(|e| e.sender == sender).count();
        if of_sender <= self.per_sender {
            return None;
        }
        let oldest = self
            .entries
            .iter()
            .enumerate()
            .filter(|(_, e)| e.sender == sender)
            .min_by_key(|(_, e)| (e.version, e.arrival))
            .map(|(i, _)| i)?;
        Some(self.entries.swap_remove(oldest).held)
    }

    /// The next batch to train on, and its sender: of the senders taken fewest from in this
    /// round, the oldest version, then the first to arrive.
    pub fn pop_next(&mut self) -> Option<(HeldBatch, Sender)> {
        let taken = &self.taken;
        let i = self
            .entries
            .iter()
            .enumerate()
            .min_by_key(|(_, e)| {
                let n = taken.get(&e.sender).copied().unwrap_or(0);
                (n, e.version, e.arrival)
            })?
            .0;
        let e = self.entries.swap_remove(i);
        *self.taken.entry(e.sender).or_insert(0) += 1;
        Some((e.held, e.sender))
    }

    /// A new iteration: every sender's count of batches taken starts again at 0.
    pub fn new_round(&mut self) {
        self.taken.clear();
    }

    /// Removes the batches of versions below `oldest` (out of the lag window); returns how
    /// many.
    pub fn expire_below(&mut self, oldest: u64) -> usize {
        let before = self.entries.len();
        self.entries.retain(|e| e.version >= oldest);
        before - self.entries.len()
    }

    /// Drops every waiting batch (releasing shared memory).
    pub fn clear(&mut self) {
        self.entries.clear();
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

    fn push(w: &mut Waiting, actor: u32, version: u64) -> Option<(u32, u64)> {
        w.push(batch(actor, version), (actor, false))
            .map(|b| (b.header().actor_id, b.header().policy_version))
    }

    fn drain(w: &mut Waiting) -> Vec<(u32, u64)> {
        std::iter::from_fn(|| w.pop_next())
            .map(|(b, _)| (b.header().actor_id, b.header().policy_version))
            .collect()
    }

    #[test]
    fn one_batch_of_each_sender_at_a_time_the_oldest_version_first() {
        let mut w = Waiting::new(8);
        // What iceoryx2 hands over: all of the first publisher's samples, then the second's.
        for (actor, version) in [(1, 4), (1, 5), (1, 5), (0, 4), (0, 5), (0, 3), (2, 5)] {
            assert_eq!(push(&mut w, actor, version), None);
        }
        assert_eq!(w.len(), 7);
        assert_eq!(
            drain(&mut w),
            [(0, 3), (1, 4), (2, 5), (0, 4), (1, 5), (1, 5), (0, 5)]
        );
        assert_eq!(w.len(), 0);
    }

    #[test]
    fn a_sender_taken_from_in_this_round_waits_for_the_others_until_the_next_round() {
        let mut w = Waiting::new(8);
        push(&mut w, 0, 6);
        push(&mut w, 0, 6);
        assert_eq!(drain(&mut w).len(), 2);
        // Actor 0 gave two batches this round: a third of its own goes after actor 1's.
        push(&mut w, 0, 6);
        push(&mut w, 1, 6);
        assert_eq!(w.pop_next().map(|(_, s)| s), Some((1, false)));
        w.new_round();
        push(&mut w, 1, 6);
        // A new round: actor 0's waiting batch is the first to have arrived.
        assert_eq!(drain(&mut w), [(0, 6), (1, 6)]);
        // The same id from a remote sender is another sender.
        w.new_round();
        w.push(batch(0, 7), (0, false));
        w.push(batch(0, 7), (0, false));
        w.push(batch(0, 7), (0, true));
        let senders: Vec<Sender> = std::iter::from_fn(|| w.pop_next())
            .map(|(_, s)| s)
            .collect();
        assert_eq!(senders, [(0, false), (0, true), (0, false)]);
    }

    #[test]
    fn a_sender_beyond_its_share_pushes_out_its_own_oldest_batch() {
        let mut w = Waiting::new(2);
        assert_eq!(push(&mut w, 0, 5), None);
        assert_eq!(push(&mut w, 1, 3), None);
        assert_eq!(push(&mut w, 0, 4), None);
        assert_eq!(push(&mut w, 0, 6), Some((0, 4)));
        assert_eq!(push(&mut w, 0, 6), Some((0, 5)));
        assert_eq!(drain(&mut w), [(1, 3), (0, 6), (0, 6)]);
    }

    #[test]
    fn batches_below_the_window_expire_and_clear_drops_the_rest() {
        let mut w = Waiting::new(8);
        for (actor, version) in [(0, 3), (1, 4), (0, 5), (1, 2)] {
            push(&mut w, actor, version);
        }
        assert_eq!(w.expire_below(4), 2);
        assert_eq!(w.expire_below(4), 0);
        assert_eq!(drain(&mut w), [(1, 4), (0, 5)]);
        push(&mut w, 2, 9);
        w.clear();
        assert!(w.pop_next().is_none());
    }
}
