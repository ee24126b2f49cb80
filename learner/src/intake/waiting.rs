//! [`Waiting`]: batches that passed admission on receipt (checked in the order each sender sent
//! them) but are not trained on yet. An iteration takes from the sender it took fewest from in
//! this round first, and of those the oldest version first (then arrival order): in lag mode
//! the batch an actor collected ahead, during the update, is trained on before the one it
//! collected since, so that the next iteration again finds one waiting. A batch that falls out
//! of the lag window, or is more than its sender's share behind, goes stale.
//! An iceoryx2 subscriber hands out its first publisher's samples before any other's: taking
//! only what was read until an iteration was full let one actor's batches wait behind
//! another's until they went stale.
//!
//! An iteration's shares are capped ([`Shares`]): one sender gives it at most `per_sender`
//! batches, and remote senders it never trained on before (newcomers: a joining actor, or a
//! flood of made-up ids) are taken after the known ones and at most `newcomers` in all —
//! beyond that only once the iteration has held a known sender's batch for
//! [`NEWCOMER_GRACE`] without enough.

use std::collections::HashMap;
use std::time::Duration;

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

/// How long an iteration short of batches, once it holds a known sender's, waits for more
/// of them before it takes more newcomers than [`Shares::newcomers`].
pub const NEWCOMER_GRACE: Duration = Duration::from_secs(1);

/// Rounds after its last batch taken that a remote sender is still known.
const KNOWN_ROUNDS: u64 = 64;

/// What one iteration may take of one sender, and of the newcomers together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shares {
    /// Most batches of one sender.
    pub per_sender: usize,
    /// Most batches, all together, of remote senders not trained on in an earlier round
    /// (within the last 64).
    pub newcomers: usize,
    /// Most batches of such senders that wait at once (the oldest goes beyond).
    pub newcomers_waiting: usize,
}

impl Shares {
    /// No cap beyond `per_sender` (what tests of the order alone use).
    #[cfg(test)]
    pub fn per_sender(per_sender: usize) -> Self {
        Self {
            per_sender,
            newcomers: usize::MAX,
            newcomers_waiting: usize::MAX,
        }
    }
}

/// The admissible batches not trained on yet: at most `per_sender` of each sender (see
/// [`Waiting::new`]).
#[derive(Debug)]
pub struct Waiting {
    entries: Vec<Entry>,
    arrivals: u64,
    per_sender: usize,
    shares: Shares,
    /// Batches taken from each sender since [`Waiting::new_round`].
    taken: HashMap<Sender, usize>,
    /// Batches taken from newcomers since [`Waiting::new_round`].
    newcomers_taken: usize,
    /// Remote senders trained on, with the round they were last taken in.
    known: HashMap<Sender, u64>,
    round: u64,
}

impl Waiting {
    /// Keeps at most `per_sender` batches of each sender (at least 1): the newest; an
    /// iteration takes within `shares`.
    pub fn new(per_sender: usize, shares: Shares) -> Self {
        Self {
            entries: Vec::new(),
            arrivals: 0,
            per_sender: per_sender.max(1),
            shares,
            taken: HashMap::new(),
            newcomers_taken: 0,
            known: HashMap::new(),
            round: 0,
        }
    }

    /// Whether `sender` is a newcomer: remote, and not trained on in the last rounds.
    fn newcomer(&self, sender: Sender) -> bool {
        sender.1 && !self.known.contains_key(&sender)
    }

    /// Whether this round took a batch of a known sender (a local actor, or a remote one
    /// trained on before).
    pub fn took_known(&self) -> bool {
        self.taken.values().sum::<usize>() > self.newcomers_taken
    }

    /// Remote senders known now (for tests of its bound).
    #[cfg(test)]
    pub fn known_senders(&self) -> usize {
        self.known.len()
    }

    /// How many wait.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Keeps an admissible batch from `sender`; returns the batch it pushed out: the
    /// sender's oldest when the sender already had `per_sender` waiting, or, for a newcomer
    /// when newcomers' batches fill their room ([`Shares::newcomers_waiting`]), the oldest
    /// newcomer's batch (so that a flood of made-up ids cannot fill the waiting room and shut
    /// out the known senders).
    pub fn push(&mut self, held: HeldBatch, sender: Sender) -> Option<HeldBatch> {
        self.entries.push(Entry {
            version: held.header().policy_version,
            arrival: self.arrivals,
            sender,
            held,
        });
        self.arrivals += 1;
        let of_sender = self.entries.iter().filter(|e| e.sender == sender).count();
        let oldest_where = |w: &Self, pick: &dyn Fn(&Entry) -> bool| {
            w.entries
                .iter()
                .enumerate()
                .filter(|(_, e)| pick(e))
                .min_by_key(|(_, e)| (e.version, e.arrival))
                .map(|(i, _)| i)
        };
        let out = if of_sender > self.per_sender {
            oldest_where(self, &|e| e.sender == sender)
        } else if self.newcomer(sender) {
            let newcomers = self.entries.iter().filter(|e| self.newcomer(e.sender));
            if newcomers.count() > self.shares.newcomers_waiting {
                oldest_where(self, &|e| self.newcomer(e.sender))
            } else {
                None
            }
        } else {
            None
        };
        out.map(|i| self.entries.swap_remove(i).held)
    }

    /// The next batch to train on, and its sender, within the round's [`Shares`]: known
    /// senders before newcomers, then of the senders taken fewest from in this round, the
    /// oldest version, then the first to arrive. With `grace_over` (the iteration waited
    /// [`NEWCOMER_GRACE`] and is still short), newcomers beyond their share too.
    pub fn pop_next(&mut self, grace_over: bool) -> Option<(HeldBatch, Sender)> {
        let newcomers_full = self.newcomers_taken >= self.shares.newcomers && !grace_over;
        let i = self
            .entries
            .iter()
            .enumerate()
            .filter_map(|(i, e)| {
                let n = self.taken.get(&e.sender).copied().unwrap_or(0);
                let newcomer = self.newcomer(e.sender);
                let allowed = n < self.shares.per_sender && !(newcomer && newcomers_full);
                allowed.then_some((i, (newcomer, n, e.version, e.arrival)))
            })
            .min_by_key(|&(_, key)| key)?
            .0;
        let e = self.entries.swap_remove(i);
        if self.newcomer(e.sender) {
            self.newcomers_taken += 1;
        }
        *self.taken.entry(e.sender).or_insert(0) += 1;
        Some((e.held, e.sender))
    }

    /// A new iteration: every sender's count of batches taken starts again at 0; the remote
    /// senders taken from in the round that ends are known from now on, and those not taken
    /// from for [`KNOWN_ROUNDS`] are forgotten.
    pub fn new_round(&mut self) {
        let round = self.round;
        for sender in self.taken.keys().filter(|s| s.1) {
            self.known.insert(*sender, round);
        }
        self.round += 1;
        self.known.retain(|_, &mut r| r + KNOWN_ROUNDS > round);
        self.taken.clear();
        self.newcomers_taken = 0;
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
        std::iter::from_fn(|| w.pop_next(false))
            .map(|(b, _)| (b.header().actor_id, b.header().policy_version))
            .collect()
    }

    #[test]
    fn one_batch_of_each_sender_at_a_time_the_oldest_version_first() {
        let mut w = Waiting::new(8, Shares::per_sender(8));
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
        let mut w = Waiting::new(8, Shares::per_sender(8));
        push(&mut w, 0, 6);
        push(&mut w, 0, 6);
        assert_eq!(drain(&mut w).len(), 2);
        // Actor 0 gave two batches this round: a third of its own goes after actor 1's.
        push(&mut w, 0, 6);
        push(&mut w, 1, 6);
        assert_eq!(w.pop_next(false).map(|(_, s)| s), Some((1, false)));
        w.new_round();
        push(&mut w, 1, 6);
        // A new round: actor 0's waiting batch is the first to have arrived.
        assert_eq!(drain(&mut w), [(0, 6), (1, 6)]);
        // The same id from a remote sender is another sender (here one trained on before,
        // so not a newcomer, which would come after the known senders).
        w.new_round();
        w.push(batch(0, 6), (0, true));
        assert!(w.pop_next(false).is_some());
        w.new_round();
        w.push(batch(0, 7), (0, false));
        w.push(batch(0, 7), (0, false));
        w.push(batch(0, 7), (0, true));
        let senders: Vec<Sender> = std::iter::from_fn(|| w.pop_next(false))
            .map(|(_, s)| s)
            .collect();
        assert_eq!(senders, [(0, false), (0, true), (0, false)]);
    }

    #[test]
    fn a_sender_beyond_its_share_pushes_out_its_own_oldest_batch() {
        let mut w = Waiting::new(2, Shares::per_sender(2));
        assert_eq!(push(&mut w, 0, 5), None);
        assert_eq!(push(&mut w, 1, 3), None);
        assert_eq!(push(&mut w, 0, 4), None);
        assert_eq!(push(&mut w, 0, 6), Some((0, 4)));
        assert_eq!(push(&mut w, 0, 6), Some((0, 5)));
        assert_eq!(drain(&mut w), [(1, 3), (0, 6), (0, 6)]);
    }

    #[test]
    fn batches_below_the_window_expire_and_clear_drops_the_rest() {
        let mut w = Waiting::new(8, Shares::per_sender(8));
        for (actor, version) in [(0, 3), (1, 4), (0, 5), (1, 2)] {
            push(&mut w, actor, version);
        }
        assert_eq!(w.expire_below(4), 2);
        assert_eq!(w.expire_below(4), 0);
        assert_eq!(drain(&mut w), [(1, 4), (0, 5)]);
        push(&mut w, 2, 9);
        w.clear();
        assert!(w.pop_next(false).is_none());
    }

    #[test]
    fn a_flood_of_fake_sender_ids_takes_no_more_than_the_newcomers_share_of_an_iteration() {
        let shares = Shares {
            per_sender: 4,
            newcomers: 2,
            newcomers_waiting: 2000,
        };
        let mut w = Waiting::new(4, shares);
        let remote = |w: &mut Waiting, actor: u32, version: u64| {
            w.push(batch(actor, version), (actor, true));
        };
        // Round 0: two honest remote actors join, each with a batch: both newcomers, both
        // within the newcomers' share.
        remote(&mut w, 1, 0);
        remote(&mut w, 2, 0);
        assert_eq!(drain(&mut w).len(), 2);
        w.new_round();
        // Round 1: a flood of 1000 made-up ids, one batch each, before the honest actors' and
        // the local actor's batches. An iteration of 8 takes the known ones first and at most
        // two of the flood.
        for fake in 1000..2000 {
            remote(&mut w, fake, 1);
        }
        remote(&mut w, 1, 1);
        remote(&mut w, 2, 1);
        w.push(batch(0, 1), (0, false));
        let taken: Vec<Sender> = (0..8)
            .filter_map(|_| w.pop_next(false))
            .map(|(_, s)| s)
            .collect();
        let fakes = taken.iter().filter(|s| s.0 >= 1000).count();
        let mut first = taken[..3].to_vec();
        first.sort();
        assert_eq!(first, [(0, false), (1, true), (2, true)], "{taken:?}");
        assert_eq!(fakes, 2, "{taken:?}");
        assert_eq!(taken.len(), 5);
        // An iteration still short after the grace takes newcomers beyond their share.
        assert!(w.pop_next(true).is_some_and(|(_, s)| s.0 >= 1000));
        // The fakes taken are known from the next round on; those never taken never are, and
        // what is known is forgotten after 64 rounds without a batch taken.
        w.new_round();
        assert_eq!(w.known_senders(), 5);
        for _ in 0..64 {
            w.new_round();
        }
        assert_eq!(w.known_senders(), 0);
    }

    #[test]
    fn one_sender_gives_an_iteration_at_most_its_share() {
        let mut w = Waiting::new(8, Shares::per_sender(3));
        for _ in 0..8 {
            push(&mut w, 5, 2);
        }
        push(&mut w, 6, 2);
        assert_eq!(drain(&mut w), [(5, 2), (6, 2), (5, 2), (5, 2)]);
        w.new_round();
        assert_eq!(drain(&mut w).len(), 3);
    }

    #[test]
    fn newcomers_batches_wait_in_a_room_of_their_own() {
        let shares = Shares {
            per_sender: 4,
            newcomers: 1,
            newcomers_waiting: 3,
        };
        let mut w = Waiting::new(4, shares);
        for fake in 100..110 {
            let out = w.push(batch(fake, 0), (fake, true));
            assert_eq!(out.is_some(), fake >= 103, "fake {fake}");
        }
        assert_eq!(w.len(), 3);
        // A local actor's batch always finds room.
        assert!(w.push(batch(0, 0), (0, false)).is_none());
        assert_eq!(w.len(), 4);
    }
}
