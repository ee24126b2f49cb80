//! [`RateLimit`]: at most a few status events and log lines per window for input the car
//! rejects (junk control words, bad policies, dropped readings), then one line that says how
//! many more there were. The counts in the summary are always complete.

use std::time::{Duration, Instant};

/// Events let through per window.
pub const EVENTS_PER_WINDOW: u32 = 10;
/// The window.
pub const WINDOW: Duration = Duration::from_secs(10);

/// One kind of rejected input's limiter.
#[derive(Debug, Clone)]
pub struct RateLimit {
    start: Option<Instant>,
    let_through: u32,
    suppressed: u64,
}

/// What to do with one more rejection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Report it; `suppressed` more were not reported since the last one that was.
    Report {
        /// Rejections not reported before this one.
        suppressed: u64,
    },
    /// Count it only.
    Suppress,
}

impl Default for RateLimit {
    fn default() -> Self {
        Self::new()
    }
}

impl RateLimit {
    /// A limiter that has let nothing through yet.
    pub fn new() -> Self {
        Self {
            start: None,
            let_through: 0,
            suppressed: 0,
        }
    }

    /// Judges one rejection at `now`.
    pub fn judge(&mut self, now: Instant) -> Verdict {
        let fresh = self.start.is_none_or(|s| now.duration_since(s) >= WINDOW);
        if fresh {
            self.start = Some(now);
            self.let_through = 0;
        }
        if self.let_through < EVENTS_PER_WINDOW {
            self.let_through += 1;
            let suppressed = std::mem::take(&mut self.suppressed);
            Verdict::Report { suppressed }
        } else {
            self.suppressed += 1;
            Verdict::Suppress
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flood_gives_a_few_reports_per_window_and_counts_the_rest() {
        let mut limit = RateLimit::new();
        let t0 = Instant::now();
        let verdicts: Vec<_> = (0..10_000).map(|_| limit.judge(t0)).collect();
        let reported = verdicts
            .iter()
            .filter(|v| matches!(v, Verdict::Report { .. }))
            .count();
        assert_eq!(reported, EVENTS_PER_WINDOW as usize);
        // The next window reports again, saying how many were suppressed.
        assert_eq!(
            limit.judge(t0 + WINDOW),
            Verdict::Report {
                suppressed: 10_000 - u64::from(EVENTS_PER_WINDOW)
            }
        );
        assert_eq!(limit.judge(t0 + WINDOW), Verdict::Report { suppressed: 0 });
    }
}
