//! `metrics.csv`: one row per PPO iteration, flushed as it is written.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{Context, Result};

/// The columns of `metrics.csv`, in order. Every column but `wall_s` and `fps` is the same
/// for the same seed, config and actor count (the `batches_*` counts are cumulative).
pub const COLUMNS: [&str; 24] = [
    "iteration",
    "env_steps",
    "wall_s",
    "fps",
    "episodes",
    "reward_return",
    "task_return",
    "normalized_score",
    "episode_length",
    "pg_loss",
    "v_loss",
    "entropy",
    "approx_kl",
    "clip_frac",
    "explained_var",
    "lr",
    "disc_loss",
    "disc_d_expert",
    "disc_d_learner",
    "batches_accepted",
    "batches_remote",
    "batches_rejected",
    "batches_stale",
    "actor_restarts",
];

/// An open metrics file.
pub struct MetricsCsv {
    out: BufWriter<File>,
}

impl MetricsCsv {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {path:?}"))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", COLUMNS.join(","))?;
        Ok(Self { out })
    }

    /// Reopens the metrics of a resumed run: keeps the header and the first `rows` rows
    /// (those up to the checkpoint), rewritten atomically, and appends after them.
    ///
    /// # Errors
    /// If the file is missing, has another header or fewer rows than the checkpoint.
    pub fn resume(path: &Path, rows: usize) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {path:?} to resume"))?;
        let mut lines = text.lines();
        let header = COLUMNS.join(",");
        if lines.next() != Some(header.as_str()) {
            anyhow::bail!("{path:?}: the header is not the one of this llpm version ({header})");
        }
        let kept: Vec<&str> = lines.take(rows).collect();
        if kept.len() < rows {
            anyhow::bail!(
                "{path:?} has {} rows, the checkpoint is after {rows} iterations",
                kept.len()
            );
        }
        crate::files::write_atomic(path, |w| {
            writeln!(w, "{header}")?;
            for line in &kept {
                writeln!(w, "{line}")?;
            }
            Ok(())
        })?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("opening {path:?}"))?;
        Ok(Self {
            out: BufWriter::new(file),
        })
    }

    /// Writes one row (`COLUMNS.len()` values; NaN for a value an iteration lacks).
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        assert_eq!(values.len(), COLUMNS.len(), "one value per metrics column");
        let line: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        writeln!(self.out, "{}", line.join(","))?;
        self.out.flush()?;
        Ok(())
    }

    /// Flushes and fsyncs the file.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_all()?;
        Ok(())
    }
}
