//! Which expert states a fit learns from, and how far along its trajectory each may look.
//!
//! A state is *settled* when it lies within the settle radius of `s*` (the expert has
//! arrived and stays), or when it ends a trajectory whose end means success (the goal was
//! reached). Settled states are anchored to V = 0; the rate term sees *moving* states only,
//! each paired with a later state of its trajectory no further than the next settled state:
//! an expert that stays at the equilibrium cannot descend at rate `c`, so the rate term
//! must not see it staying.

use rand::Rng;

use crate::dataset::ExpertDataset;

/// The sampling plan of a fit over the states of a dataset.
#[derive(Debug, Clone)]
pub(crate) struct Spans {
    /// Row of each sampleable state in the dataset's observations.
    pub start: Vec<usize>,
    /// For a moving state, the furthest row its span may reach; for a settled one, itself.
    pub end: Vec<usize>,
    /// Whether the state is settled (anchored) rather than moving.
    pub settled: Vec<bool>,
}

impl Spans {
    /// Plans the spans. `is_near_goal(row)` says whether a state lies within the settle
    /// radius; `final_is_goal` marks every trajectory's last state settled.
    pub fn new(
        data: &ExpertDataset,
        is_near_goal: impl Fn(usize) -> bool,
        final_is_goal: bool,
    ) -> Self {
        let mut spans = Spans {
            start: Vec::new(),
            end: Vec::new(),
            settled: Vec::new(),
        };
        let mut offset = 0;
        for &len in data.traj_lengths() {
            let rows = offset..offset + len;
            let settled: Vec<bool> = rows
                .clone()
                .map(|r| is_near_goal(r) || (final_is_goal && r + 1 == offset + len))
                .collect();
            // The furthest row a span from each row may reach: the next settled row, or the
            // trajectory's last row.
            let mut next_stop = offset + len - 1;
            let mut end = vec![0; len];
            for j in (0..len).rev() {
                end[j] = next_stop;
                if settled[j] {
                    next_stop = offset + j;
                }
            }
            for j in 0..len {
                let row = offset + j;
                let last = row + 1 == offset + len;
                if settled[j] {
                    spans.push(row, row, true);
                } else if !last {
                    spans.push(row, end[j], false);
                }
            }
            offset += len;
        }
        spans
    }

    fn push(&mut self, row: usize, end: usize, settled: bool) {
        self.start.push(row);
        self.end.push(end);
        self.settled.push(settled);
    }

    /// Number of sampleable states.
    pub fn len(&self) -> usize {
        self.start.len()
    }

    /// Number of moving states.
    pub fn moving(&self) -> usize {
        self.settled.iter().filter(|&&s| !s).count()
    }

    /// Draws one sample: `(row, later row, steps between, settled)`. A moving state's later
    /// row is `k ∈ [1, min(horizon, end − row)]` steps ahead, uniformly (`horizon = 0`: up
    /// to the end of the span); a settled state pairs with itself.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        horizon: usize,
    ) -> (usize, usize, usize, bool) {
        let i = rng.random_range(0..self.len());
        let (row, end) = (self.start[i], self.end[i]);
        if self.settled[i] {
            return (row, row, 0, true);
        }
        let reach = end - row;
        let reach = if horizon == 0 {
            reach
        } else {
            reach.min(horizon)
        };
        let k = rng.random_range(1..=reach);
        (row, row + k, k, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn spans_stop_at_the_next_settled_state_and_never_leave_the_trajectory() {
        // Two trajectories of 1-D states: 5 and 4 states; |s| < 0.5 counts as near the goal.
        let obs = vec![4.0, 3.0, 0.1, 2.0, 0.2, 3.0, 2.0, 1.0, 0.9];
        let data = ExpertDataset::new(obs.clone(), 1, vec![5, 4]).unwrap();
        let spans = Spans::new(&data, |r| obs[r].abs() < 0.5, false);
        // Moving rows 0, 1 reach row 2 (settled); row 3 reaches row 4; rows 5..8 reach row 8.
        assert_eq!(spans.start, vec![0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(spans.end, vec![2, 2, 2, 4, 4, 8, 8, 8]);
        assert_eq!(
            spans.settled,
            vec![false, false, true, false, true, false, false, false]
        );
        // With success at the end, the last row of each trajectory is an anchor too.
        let spans = Spans::new(&data, |r| obs[r].abs() < 0.5, true);
        assert!(
            spans.start.contains(&8)
                && spans.settled[spans.start.iter().position(|&r| r == 8).unwrap()]
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        for _ in 0..200 {
            let (row, later, k, settled) = spans.sample(&mut rng, 0);
            if settled {
                assert_eq!((row, later, k), (row, row, 0));
            } else {
                assert!(later > row && later - row == k);
                assert!(
                    later <= 4 || row >= 5,
                    "span crosses trajectories: {row} → {later}"
                );
            }
        }
    }
}
