//! [`LaggedAsks`]: when a lagged learner with a fixed take asks its actors for one more batch.
//! Each actor sends one batch per version and one ahead (see `Allowance`), so (a) an iteration
//! that took two batches of one actor leaves it none ahead for the next, and (b) an actor whose
//! batch of the current version came has spent its allowance: if the iteration is still short
//! as long again as that batch took, another actor is slow or gone, not just late. (b) asks
//! once per iteration: each ask goes to every actor, and forged batches must not make it loop.

use std::time::{Duration, Instant};

use llpm_transport::schedule::Take;

use super::config::IntakeConfig;

/// The state of the two rules over one iteration.
#[derive(Debug, Clone)]
pub struct LaggedAsks {
    /// Lagged with a fixed take; otherwise the rules never ask.
    enabled: bool,
    /// When the last weights message went out.
    sent_at: Instant,
    /// When the first batch of its version came since.
    fresh_at: Option<Instant>,
    /// Rule (b) asked in this iteration.
    asked_short: bool,
}

impl LaggedAsks {
    /// The rules of a run with `config`; `now` stands for the first weights message.
    pub fn new(config: &IntakeConfig, now: Instant) -> Self {
        Self {
            enabled: config.max_lag > 0 && config.take == Take::Fixed,
            sent_at: now,
            fresh_at: None,
            asked_short: false,
        }
    }

    /// A new iteration begins.
    pub fn new_round(&mut self) {
        self.asked_short = false;
    }

    /// A weights message (version or request) went out at `now`.
    pub fn sent(&mut self, now: Instant) {
        self.sent_at = now;
        self.fresh_at = None;
    }

    /// An admissible batch of the current version came at `now`.
    pub fn fresh(&mut self, now: Instant) {
        self.fresh_at.get_or_insert(now);
    }

    /// Rule (a): the finished iteration `took_two_of_one` actor's batches.
    pub fn after_full(&self, took_two_of_one: bool) -> bool {
        self.enabled && took_two_of_one
    }

    /// Rule (b), for a short iteration at `now`: how long until it asks (zero: now); `None`
    /// when it will not (no batch of this version yet, or it asked already).
    pub fn short_due_in(&self, now: Instant) -> Option<Duration> {
        let fresh = self
            .fresh_at
            .filter(|_| self.enabled && !self.asked_short)?;
        let ask_at = fresh + fresh.duration_since(self.sent_at);
        Some(ask_at.saturating_duration_since(now))
    }

    /// Rule (b) asked.
    pub fn asked_short(&mut self) {
        self.asked_short = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lagged(max_lag: u64, take: Take, now: Instant) -> LaggedAsks {
        let config = IntakeConfig {
            max_lag,
            take,
            ..IntakeConfig::default()
        };
        LaggedAsks::new(&config, now)
    }

    #[test]
    fn a_short_iteration_asks_once_as_long_after_a_fresh_batch_as_it_took() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut a = lagged(1, Take::Fixed, t0);
        assert_eq!(
            a.short_due_in(t0 + ms(50)),
            None,
            "no batch of this version yet"
        );
        a.fresh(t0 + ms(10));
        a.fresh(t0 + ms(30)); // the first one counts
        assert_eq!(a.short_due_in(t0 + ms(12)), Some(ms(8)));
        assert_eq!(a.short_due_in(t0 + ms(25)), Some(Duration::ZERO));
        a.asked_short();
        assert_eq!(a.short_due_in(t0 + ms(25)), None, "once per iteration");
        // The ask itself is a weights message: a new clock, and a new iteration asks again.
        a.sent(t0 + ms(25));
        a.new_round();
        assert_eq!(a.short_due_in(t0 + ms(40)), None);
        a.fresh(t0 + ms(45));
        assert_eq!(a.short_due_in(t0 + ms(45)), Some(ms(20)));
    }

    #[test]
    fn synchronous_or_elastic_runs_never_ask() {
        let t0 = Instant::now();
        for mut a in [lagged(0, Take::Fixed, t0), lagged(2, Take::All, t0)] {
            a.fresh(t0);
            assert_eq!(a.short_due_in(t0 + Duration::from_secs(1)), None);
            assert!(!a.after_full(true));
        }
        let a = lagged(1, Take::Fixed, t0);
        assert!(a.after_full(true) && !a.after_full(false));
    }
}
