//! Progress lines of a training run off a terminal (under nohup, SLURM or a pipe, or with `CI`
//! set), where the progress bar is hidden: every `train.log_every` iterations (0: so that a
//! run prints about [`LINES_PER_RUN`] of them) and after the last, one info line to stderr
//! with the env steps, the rate, the latest mean episode returns, the normalized score, the
//! elapsed time and the time left.

use std::time::Instant;

use super::metrics::MetricsRow;

/// Lines a run prints with `train.log_every = 0`.
pub const LINES_PER_RUN: usize = 20;

/// Iterations between two lines: `log_every`, or with 0, `iterations / LINES_PER_RUN`
/// rounded up (at least 1).
pub fn log_interval(log_every: usize, iterations: usize) -> usize {
    match log_every {
        0 => iterations.div_ceil(LINES_PER_RUN).max(1),
        n => n,
    }
}

/// The latest iteration in which episodes ended: what the line reports of them.
#[derive(Debug, Clone, Copy)]
struct Episodes {
    count: u64,
    reward_return: f64,
    task_return: f64,
    normalized_score: f64,
}

/// Writes the progress lines of one run (or of one resumed part of it).
#[derive(Debug)]
pub struct ProgressLog {
    enabled: bool,
    every: usize,
    first: usize,
    total: usize,
    start: Instant,
    episodes: Option<Episodes>,
}

impl ProgressLog {
    /// Lines every `log_every` iterations (see [`log_interval`]) of iterations
    /// `first..total`; nothing unless `enabled` (the progress bar is hidden).
    pub fn new(enabled: bool, log_every: usize, first: usize, total: usize) -> Self {
        Self {
            enabled,
            every: log_interval(log_every, total),
            first,
            total,
            start: Instant::now(),
            episodes: None,
        }
    }

    /// Records the row of a finished iteration and logs a line when one is due.
    pub fn after(&mut self, row: &MetricsRow) {
        if row.episodes > 0 {
            self.episodes = Some(Episodes {
                count: row.episodes,
                reward_return: row.reward_return,
                task_return: row.task_return,
                normalized_score: row.normalized_score,
            });
        }
        let done = row.iteration as usize + 1;
        if self.enabled && (done.is_multiple_of(self.every) || done == self.total) {
            tracing::info!("{}", self.line(row, self.start.elapsed().as_secs_f64()));
        }
    }

    /// The line after `row`, `elapsed` seconds after this part of the run started.
    fn line(&self, row: &MetricsRow, elapsed: f64) -> String {
        let done = row.iteration as usize + 1;
        let per_iteration = elapsed / (done - self.first.min(done)).max(1) as f64;
        let eta = per_iteration * self.total.saturating_sub(done) as f64;
        let episodes = match self.episodes {
            Some(e) => format!(
                "episode reward {:.3}, task return {:.3}, normalized score {:.3} ({} episodes)",
                e.reward_return, e.task_return, e.normalized_score, e.count
            ),
            None => "no episode ended yet".to_string(),
        };
        format!(
            "iteration {done}/{} ({:.0}%): {} env steps, {:.0} env steps/s, {episodes}, elapsed {}, ETA {}",
            self.total,
            100.0 * done as f64 / self.total.max(1) as f64,
            row.env_steps,
            row.fps,
            duration(row.wall_s),
            duration(eta)
        )
    }
}

/// `4.2s`, `3m05s`, `2h03m`.
fn duration(seconds: f64) -> String {
    if !seconds.is_finite() {
        return "?".into();
    }
    let s = seconds.max(0.0);
    if s < 60.0 {
        format!("{s:.1}s")
    } else if s < 3600.0 {
        format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!(
            "{}h{:02}m",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn about_twenty_lines_per_run_unless_told() {
        assert_eq!(log_interval(0, 8), 1);
        assert_eq!(log_interval(0, 20), 1);
        assert_eq!(log_interval(0, 21), 2);
        assert_eq!(log_interval(0, 390), 20);
        assert_eq!(log_interval(5, 390), 5);
        assert_eq!(log_interval(0, 0), 1);
    }

    #[test]
    fn durations_read_as_a_person_writes_them() {
        assert_eq!(duration(4.21), "4.2s");
        assert_eq!(duration(185.0), "3m05s");
        assert_eq!(duration(7380.0), "2h03m");
        assert_eq!(duration(f64::NAN), "?");
    }

    #[test]
    fn a_line_says_steps_rate_returns_score_and_time_left() {
        let mut log = ProgressLog::new(false, 0, 0, 10);
        let mut row = MetricsRow {
            iteration: 3,
            env_steps: 2048,
            wall_s: 4.0,
            fps: 512.0,
            ..MetricsRow::default()
        };
        assert!(log.line(&row, 4.0).contains("no episode ended yet"));
        row.episodes = 6;
        row.reward_return = 1.5;
        row.task_return = -2.25;
        row.normalized_score = 0.5;
        log.after(&row);
        assert_eq!(
            log.line(&row, 4.0),
            "iteration 4/10 (40%): 2048 env steps, 512 env steps/s, episode reward 1.500, \
             task return -2.250, normalized score 0.500 (6 episodes), elapsed 4.0s, ETA 6.0s"
        );
        // An iteration without ended episodes keeps the latest ones.
        row.iteration = 4;
        row.episodes = 0;
        log.after(&row);
        assert!(log.line(&row, 5.0).contains("task return -2.250"));
    }
}
