//! How a grid shows its progress: an indicatif bar on a terminal; elsewhere (piped, or `CI`
//! set) a log line each time a cell finishes and at least every minute.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Seconds between log lines when nothing finishes.
const LOG_EVERY: Duration = Duration::from_secs(60);

/// The grid's counts and its display.
pub struct GridProgress {
    total: usize,
    done: usize,
    failed: usize,
    running: usize,
    /// Cells finished before this invocation (not timed).
    skipped: usize,
    /// Wall seconds of the cells run to the end in this invocation.
    timed: Vec<f64>,
    jobs: usize,
    bar: Option<ProgressBar>,
    last_log: Instant,
}

impl GridProgress {
    /// Progress over `total` cells of which `done` are finished already and `failed` failed
    /// before; `jobs` cells run at once.
    pub fn new(total: usize, done: usize, failed: usize, jobs: usize) -> Self {
        let bar =
            (std::io::stderr().is_terminal() && std::env::var_os("CI").is_none()).then(|| {
                let bar = ProgressBar::new(total as u64);
                bar.set_style(
                    ProgressStyle::with_template(
                        "cells [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}",
                    )
                    .expect("valid template"),
                );
                bar.set_position(done as u64);
                bar
            });
        let progress = Self {
            total,
            done,
            failed,
            running: 0,
            skipped: done,
            timed: Vec::new(),
            jobs: jobs.max(1),
            bar,
            last_log: Instant::now(),
        };
        progress.refresh();
        progress
    }

    /// Estimated seconds left: the mean wall time of the cells timed so far, times the cells
    /// left, over the jobs; `None` before the first cell finished.
    pub fn eta_s(&self) -> Option<f64> {
        if self.timed.is_empty() {
            return None;
        }
        let mean = self.timed.iter().sum::<f64>() / self.timed.len() as f64;
        let left = self.total.saturating_sub(self.done + self.failed);
        Some(mean * left as f64 / self.jobs as f64)
    }

    fn summary(&self) -> String {
        let eta = self.eta_s().map_or("ETA unknown".into(), |s| {
            format!("ETA {}", format_duration(s))
        });
        format!(
            "{} of {} cells done ({} before this run), {} failed, {} running, {eta}",
            self.done, self.total, self.skipped, self.failed, self.running
        )
    }

    fn refresh(&self) {
        if let Some(bar) = &self.bar {
            bar.set_position(self.done as u64);
            bar.set_message(format!(
                "{} failed, {} running, ETA {}",
                self.failed,
                self.running,
                self.eta_s().map_or("?".into(), format_duration)
            ));
        }
    }

    /// A cell started.
    pub fn started(&mut self, label: &str) {
        self.running += 1;
        match &self.bar {
            Some(bar) => bar.println(format!("started {label}")),
            None => tracing::debug!("started {label}"),
        }
        self.refresh();
    }

    /// A queued cell another process finished since the queue was built: done, not run here;
    /// `was_started` when its `llpm train` had been started (and refused to overwrite it).
    pub fn finished_elsewhere(&mut self, label: &str, was_started: bool) {
        if was_started {
            self.running = self.running.saturating_sub(1);
        }
        self.done += 1;
        self.skipped += 1;
        let line = format!("skipped {label}: another process finished it");
        match &self.bar {
            Some(bar) => bar.println(line),
            None => tracing::info!("{line}; {}", self.summary()),
        }
        self.refresh();
    }

    /// A cell stopped: `Some(ok)` when it ran to its end (`ok` false: it failed), `None` when
    /// it was interrupted.
    pub fn stopped(&mut self, label: &str, outcome: Option<bool>, wall_s: f64, note: &str) {
        self.running = self.running.saturating_sub(1);
        match outcome {
            Some(true) => {
                self.done += 1;
                self.timed.push(wall_s);
            }
            Some(false) => self.failed += 1,
            None => {}
        }
        let what = match outcome {
            Some(true) => "finished",
            Some(false) => "FAILED",
            None => "interrupted",
        };
        let line = format!("{what} {label} in {wall_s:.0} s{note}");
        match &self.bar {
            Some(bar) => bar.println(line),
            None => {
                tracing::info!("{line}; {}", self.summary());
                self.last_log = Instant::now();
            }
        }
        self.refresh();
    }

    /// Called while cells run: a log line off a terminal once a minute.
    pub fn tick(&mut self) {
        if self.bar.is_some() {
            self.refresh();
        } else if self.last_log.elapsed() >= LOG_EVERY {
            tracing::info!("{}", self.summary());
            self.last_log = Instant::now();
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `1h02m`, `3m05s`, `42s`.
pub fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_follows_the_cells_timed() {
        let mut p = GridProgress::new(10, 2, 0, 2);
        assert_eq!(p.eta_s(), None);
        p.started("a");
        p.stopped("a", Some(true), 30.0, "");
        // 7 cells left at 30 s each over 2 jobs.
        assert_eq!(p.eta_s(), Some(105.0));
        p.stopped("b", Some(false), 1.0, "");
        assert_eq!(p.eta_s(), Some(90.0));
        assert_eq!(format_duration(3725.0), "1h02m");
        assert_eq!(format_duration(185.0), "3m05s");
    }
}
