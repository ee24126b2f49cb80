//! [`TakeRule`]: which batches an iteration trains on (`[actors] take`). `fixed`: the first
//! `actors`. `all`: every batch the fleet delivers — the iteration waits, up to
//! `elastic_wait_s` once it has `actors`, for every live actor (one that delivered a batch,
//! taken or stale, within the last [`LIVE_VERSIONS`] versions). Without the wait a lagged
//! iteration would end with the first batch, the versions would race ahead of the slower
//! actors and their batches would go stale.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use llpm_transport::schedule::Take;

use super::config::IntakeConfig;

/// An actor silent for this many versions is no longer waited for.
pub const LIVE_VERSIONS: u64 = 2;
/// With `take = "all"`, an iteration holds at most this many times `actors` batches, and at
/// least [`MIN_TAKE_CAP`] (the remote queue holds 64 at least).
const MAX_TAKE_FACTOR: usize = 8;
const MIN_TAKE_CAP: usize = 64;

/// An actor: its id, and whether it is remote.
type ActorKey = (u32, bool);

/// The rule and what it remembers of the fleet.
#[derive(Debug, Clone)]
pub struct TakeRule {
    take: Take,
    elastic_wait: Duration,
    /// The learner's version when each actor's last batch (taken or stale) came.
    seen: BTreeMap<ActorKey, u64>,
    /// The actors of the batches held for the current iteration.
    round: Vec<ActorKey>,
}

impl TakeRule {
    /// The rule of `config`.
    pub fn new(config: &IntakeConfig) -> Self {
        Self {
            take: config.take,
            elastic_wait: Duration::from_secs_f64(config.elastic_wait_s),
            seen: BTreeMap::new(),
            round: Vec::new(),
        }
    }

    /// The most batches an iteration that needs `need` may hold.
    pub fn cap(&self, need: usize) -> usize {
        match self.take {
            Take::Fixed => need,
            Take::All => need.saturating_mul(MAX_TAKE_FACTOR).max(MIN_TAKE_CAP),
        }
    }

    /// A new iteration of `version` begins: nothing is held, and actors silent for longer
    /// than [`LIVE_VERSIONS`] are forgotten (a flood of made-up ids leaves nothing behind).
    pub fn new_round(&mut self, version: u64) {
        self.round.clear();
        self.seen
            .retain(|_, v| v.saturating_add(LIVE_VERSIONS) >= version);
    }

    /// A batch of `actor` came (admissible or stale) while the learner was at `version`.
    pub fn arrived(&mut self, actor: ActorKey, version: u64) {
        self.seen.insert(actor, version);
    }

    /// The iteration holds a batch of `actor` (which arrived before).
    pub fn taken(&mut self, actor: ActorKey) {
        self.round.push(actor);
    }

    /// Whether the iteration holds more than one batch of some actor.
    pub fn took_two_of_one(&self) -> bool {
        let r = &self.round;
        (1..r.len()).any(|i| r[..i].contains(&r[i]))
    }

    /// With the iteration's `need` batches held since `full_since`, at `version`: whether it
    /// is complete.
    pub fn complete(&self, version: u64, full_since: Instant) -> bool {
        if self.take == Take::Fixed || full_since.elapsed() >= self.elastic_wait {
            return true;
        }
        self.seen
            .iter()
            .filter(|(_, &v)| v + LIVE_VERSIONS >= version)
            .all(|(actor, _)| self.round.contains(actor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(take: Take, wait_s: f64) -> TakeRule {
        TakeRule::new(&IntakeConfig {
            take,
            elastic_wait_s: wait_s,
            ..IntakeConfig::default()
        })
    }

    #[test]
    fn fixed_takes_the_first_batches_and_all_up_to_eight_times_them_or_64() {
        assert_eq!(rule(Take::Fixed, 0.5).cap(3), 3);
        assert_eq!(rule(Take::All, 0.5).cap(3), 64);
        assert_eq!(rule(Take::All, 0.5).cap(10), 80);
        assert!(rule(Take::Fixed, 60.0).complete(5, Instant::now()));
    }

    #[test]
    fn all_waits_for_every_actor_live_within_two_versions() {
        let mut r = rule(Take::All, 60.0);
        let now = Instant::now();
        r.arrived((0, false), 4);
        r.taken((0, false));
        r.arrived((7, true), 4); // stale, but alive
        r.arrived((9, true), 1); // silent since version 1
        r.new_round(3);
        r.arrived((0, false), 5);
        r.taken((0, false));
        assert!(!r.complete(5, now), "actor 7 is live");
        r.arrived((7, true), 5);
        r.taken((7, true));
        assert!(r.complete(5, now), "actor 9 left 4 versions ago");
        // At version 3, actor 9 (last seen at 1) is still live.
        assert!(!r.complete(3, now));
        // Taking a batch that came long ago (a lagged one of actor 9) says nothing of when its
        // actor was last heard of: the next round does not wait for it.
        r.taken((9, true));
        r.new_round(6);
        for actor in [(0, false), (7, true)] {
            r.arrived(actor, 6);
            r.taken(actor);
        }
        assert!(r.complete(6, now), "actor 9 was last heard of at version 1");
    }

    #[test]
    fn a_round_knows_whether_it_took_two_batches_of_one_actor() {
        let mut r = rule(Take::Fixed, 0.0);
        r.taken((0, false));
        r.taken((0, true));
        r.taken((1, false));
        assert!(!r.took_two_of_one(), "a remote actor 0 is another actor");
        r.taken((0, true));
        assert!(r.took_two_of_one());
        r.new_round(1);
        r.taken((0, true));
        assert!(!r.took_two_of_one());
    }

    #[test]
    fn actors_silent_beyond_the_live_versions_are_forgotten() {
        let mut r = rule(Take::All, 60.0);
        for fake in 0..10_000 {
            r.arrived((fake, true), 1);
        }
        r.arrived((3, false), 4);
        r.new_round(4);
        assert_eq!(
            r.seen.len(),
            1,
            "only the actor heard of at version 4 is remembered"
        );
    }

    #[test]
    fn all_stops_waiting_after_elastic_wait() {
        let mut r = rule(Take::All, 0.0);
        r.arrived((1, true), 0);
        assert!(r.complete(0, Instant::now()));
    }
}
