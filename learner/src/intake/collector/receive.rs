//! The learner's receipt of one batch: validated (shape, values, observation ranges; for a
//! remote batch, that its header names the actor of its key), judged by admission, and the
//! waiting batches taken for an iteration.

use super::*;

impl Collector {
    /// Validates a batch just read — its shape and values, its observations within the env's
    /// ranges, and for a batch that came on a key naming its sender (`keyed`), that the header
    /// names the same actor — lets [`Admission`] judge it, and keeps it waiting if it may be
    /// trained on; logs why not.
    pub(super) fn receive(
        &mut self,
        held: HeldBatch,
        remote: bool,
        keyed: Option<Option<u32>>,
        expect: &RolloutExpect,
    ) {
        let h = held.header();
        let validation = match keyed {
            Some(key) => key_matches(key, h.actor_id),
            None => Ok(()),
        }
        .and_then(|()| {
            RolloutBatch::parse(h, held.body(), expect)
                .and_then(|batch| batch.check_obs_ranges(&self.obs_range))
                .map_err(|e| e.to_string())
        });
        let verdict = self
            .admission
            .admit(&h, remote, validation, &mut self.counters);
        if matches!(verdict.outcome, Ok(()) | Err(Refusal::Stale)) {
            self.take.arrived((h.actor_id, remote), self.version);
        }
        let source = if remote { "remote" } else { "local" };
        if verdict.lost > 0 {
            tracing::warn!(
                "{} batch(es) of {source} actor {} (incarnation {}) never arrived",
                verdict.lost,
                h.actor_id,
                h.incarnation
            );
        }
        match verdict.outcome {
            Ok(()) => {
                if !remote {
                    self.local.delivered(h.actor_id, h.incarnation);
                }
                if h.policy_version == self.version {
                    self.asks.fresh(Instant::now());
                }
                let sender = (h.actor_id, remote);
                if let Some(out) = self.waiting.push(held, sender) {
                    tracing::debug!(
                        "stale rollout of actor {} (version {}): its newer batches wait",
                        h.actor_id,
                        out.header().policy_version
                    );
                    self.admission.expired(1, &mut self.counters);
                }
            }
            Err(Refusal::Stale) => tracing::debug!(
                "stale rollout of actor {} (version {}, learner at {})",
                h.actor_id,
                h.policy_version,
                self.version
            ),
            Err(why) => tracing::warn!(
                "dropped a {source} rollout of actor {} (incarnation {}, batch {}, version {}): {why}",
                h.actor_id,
                h.incarnation,
                h.batch_seq,
                h.policy_version
            ),
        }
    }

    /// Reads what the sources have waiting, one batch of each in turn, while fewer than the
    /// waiting limit (at least `need`) wait; then takes waiting batches, each sender in turn
    /// and its oldest version first (see [`Waiting`]), until `need` are held. The rest waits for
    /// the next call: to be trained on lagged, or to go stale.
    pub(super) fn take_waiting(
        &mut self,
        need: usize,
        grace_over: bool,
        expect: &RolloutExpect,
    ) -> Result<(), IntakeError> {
        let limit = self.waiting_limit.max(need);
        // Batches that do not wait (rejected, stale, pushed out) do not fill `waiting`: a
        // flood of them must not keep the learner reading.
        let mut budget = limit.saturating_mul(READS_PER_LIMIT);
        let mut read = true;
        while read && self.waiting.len() < limit && budget > 0 {
            read = false;
            for i in 0..self.sources.len() {
                if self.waiting.len() >= limit || budget == 0 {
                    break;
                }
                budget -= 1;
                let remote = self.sources[i].remote();
                match self.sources[i].try_next()? {
                    Some(Incoming::Batch(held)) => self.receive(held, remote, None, expect),
                    Some(Incoming::Keyed { key_actor, held }) => {
                        self.receive(held, remote, Some(key_actor), expect)
                    }
                    Some(Incoming::Undecodable(err)) => {
                        self.counters.received += 1;
                        self.counters.rejected += 1;
                        let source = if remote { "remote" } else { "local" };
                        tracing::warn!("dropped a {source} rollout: {err}");
                    }
                    None => continue,
                }
                read = true;
            }
        }
        while self.held.len() < need {
            let Some((held, (actor, remote))) = self.waiting.pop_next(grace_over) else {
                break;
            };
            self.admission
                .train_on(&held.header(), remote, &mut self.counters);
            self.take.taken((actor, remote));
            self.any_accepted = true;
            self.accepted_since_send += 1;
            self.held.push(held);
        }
        let dropped: u64 = self.sources.iter().map(|s| s.dropped()).sum();
        if dropped > self.dropped_unread {
            tracing::warn!(
                "{} remote rollout(s) dropped unread (the queue was full, or a message longer than the run's batch): {dropped} so far",
                dropped - self.dropped_unread
            );
            self.dropped_unread = dropped;
        }
        Ok(())
    }
}

/// Whether a batch whose header names `claimed` may have come on a key naming `key`: an
/// actor's certificate may put only under its own id, so a header claiming another's is a
/// certified actor speaking for someone else (its batches would pre-empt the other's
/// sequence numbers).
fn key_matches(key: Option<u32>, claimed: u32) -> Result<(), String> {
    match key {
        Some(k) if k == claimed => Ok(()),
        Some(k) => Err(format!(
            "its header claims actor {claimed}, but it came on the key of actor {k} (llpm/<run>/rollouts/{k})"
        )),
        None => Err(format!(
            "its header claims actor {claimed}, but it came on a key naming no actor id"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::key_matches;

    #[test]
    fn a_batch_must_name_the_actor_of_the_key_it_came_on() {
        assert_eq!(key_matches(Some(4), 4), Ok(()));
        let err = key_matches(Some(7), 4).unwrap_err();
        assert!(
            err.contains("claims actor 4") && err.contains("rollouts/7"),
            "{err}"
        );
        let err = key_matches(None, 4).unwrap_err();
        assert!(err.contains("no actor id"), "{err}");
    }
}
