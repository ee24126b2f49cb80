//! `metrics.csv`: one [`MetricsRow`] per PPO iteration, flushed as it is written. The header,
//! the rows and the MCAP schema of `/train/metrics` all follow from the row's fields.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::{Map, Value};

/// One iteration's figures. Every field but `wall_s` and `fps` is the same for the same seed,
/// config and actor count (the `batches_*` counts are cumulative). A float that an iteration
/// lacks is NaN (`NaN` in the CSV, `null` in MCAP).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct MetricsRow {
    /// PPO iteration, from 0.
    pub iteration: u64,
    /// Env steps trained after this iteration.
    pub env_steps: u64,
    /// Wall seconds of the training loop so far (continued across resumes).
    pub wall_s: f64,
    /// Env steps per wall second so far.
    pub fps: f64,
    /// Episodes that ended in this iteration's batches.
    pub episodes: u64,
    /// Their mean return of the optimised reward.
    pub reward_return: f64,
    /// Their mean task return.
    pub task_return: f64,
    /// Its normalized score.
    pub normalized_score: f64,
    /// Their mean length.
    pub episode_length: f64,
    /// PPO clipped surrogate loss.
    pub pg_loss: f64,
    /// PPO value loss.
    pub v_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Approximate KL of the update.
    pub approx_kl: f64,
    /// Fraction of clipped ratios.
    pub clip_frac: f64,
    /// Explained variance of the values before the update.
    pub explained_var: f64,
    /// Learning rate used.
    pub lr: f64,
    /// GAIfO discriminator loss (NaN for other methods).
    pub disc_loss: f64,
    /// Mean D on expert transitions (NaN for other methods).
    pub disc_d_expert: f64,
    /// Mean D on learner transitions (NaN for other methods).
    pub disc_d_learner: f64,
    /// Batches trained on so far.
    pub batches_accepted: u64,
    /// Of those, from remote actors.
    pub batches_remote: u64,
    /// Batches that failed validation so far.
    pub batches_rejected: u64,
    /// Batches dropped as too old so far.
    pub batches_stale: u64,
    /// Actor processes restarted so far.
    pub actor_restarts: u64,
    /// Local actor slots retired so far (see `[actors] on_failure`). New columns go last, so
    /// that the columns of older files keep their places.
    pub actor_slots_retired: u64,
    /// Fraction of the batches collected so far that went into an update (accepted over
    /// received plus lost; with equal batches, the fraction of collected env steps).
    pub steps_used_fraction: f64,
}

impl MetricsRow {
    /// The row as (column, value) pairs in column order.
    pub fn fields(&self) -> Vec<(String, Value)> {
        let Ok(Value::Object(mut values)) = serde_json::to_value(self) else {
            unreachable!("a struct of numbers serialises to an object");
        };
        Self::columns()
            .into_iter()
            .map(|name| {
                let value = values.remove(&name).unwrap_or(Value::Null);
                (name, value)
            })
            .collect()
    }

    /// The column names: the fields in declaration order.
    pub fn columns() -> Vec<String> {
        let text = serde_json::to_string(&Self::default()).expect("a struct of numbers");
        let ordered: OrderedKeys = serde_json::from_str(&text).expect("its own JSON");
        ordered.0
    }

    /// The JSON schema of a row: integers for the counts, numbers (or null) otherwise.
    pub fn json_schema() -> Value {
        let properties: Map<String, Value> = Self::default()
            .fields()
            .into_iter()
            .map(|(name, v)| {
                let kind = if v.is_u64() {
                    serde_json::json!("integer")
                } else {
                    serde_json::json!(["number", "null"])
                };
                (name, serde_json::json!({ "type": kind }))
            })
            .collect();
        serde_json::json!({"type": "object", "properties": properties})
    }

    /// The row as one CSV line (without the newline): integers as they are, floats as Rust
    /// prints an f64, `NaN` where a value is missing.
    pub fn csv_line(&self) -> String {
        let cells: Vec<String> = self
            .fields()
            .into_iter()
            .map(|(_, v)| match v {
                Value::Null => "NaN".to_string(),
                Value::Number(n) => match n.as_u64() {
                    Some(i) => i.to_string(),
                    None => n.as_f64().unwrap_or(f64::NAN).to_string(),
                },
                other => unreachable!("a metrics value is a number, got {other}"),
            })
            .collect();
        cells.join(",")
    }
}

/// The keys of a JSON object in the order they are written (a `serde_json::Map` sorts them).
struct OrderedKeys(Vec<String>);

impl<'de> serde::Deserialize<'de> for OrderedKeys {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Keys;
        impl<'de> serde::de::Visitor<'de> for Keys {
            type Value = OrderedKeys;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<OrderedKeys, A::Error> {
                let mut keys = Vec::new();
                while let Some((key, _)) = map.next_entry::<String, serde::de::IgnoredAny>()? {
                    keys.push(key);
                }
                Ok(OrderedKeys(keys))
            }
        }
        d.deserialize_map(Keys)
    }
}

/// An open metrics file.
pub struct MetricsCsv {
    out: BufWriter<File>,
}

impl MetricsCsv {
    /// Creates `path` and writes the header.
    ///
    /// # Errors
    /// If the file cannot be created or written.
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {path:?}"))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", MetricsRow::columns().join(","))?;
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
        let header = MetricsRow::columns().join(",");
        if lines.next() != Some(header.as_str()) {
            bail!("{path:?}: the header is not the one of this llpm version ({header})");
        }
        let kept: Vec<&str> = lines.take(rows).collect();
        if kept.len() < rows {
            bail!(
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

    /// Writes and flushes one row.
    ///
    /// # Errors
    /// If the write fails.
    pub fn row(&mut self, row: &MetricsRow) -> Result<()> {
        writeln!(self.out, "{}", row.csv_line())?;
        self.out.flush()?;
        Ok(())
    }

    /// Flushes and fsyncs the file.
    ///
    /// # Errors
    /// If the flush or sync fails.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_all()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_and_a_row_follow_the_fields_in_order() {
        let columns = MetricsRow::columns();
        assert_eq!(columns.len(), 26);
        assert_eq!(columns[..4], ["iteration", "env_steps", "wall_s", "fps"]);
        assert_eq!(
            columns[23..],
            [
                "actor_restarts",
                "actor_slots_retired",
                "steps_used_fraction"
            ]
        );
        let row = MetricsRow {
            iteration: 3,
            env_steps: 2048,
            wall_s: 1.5,
            lr: f64::from(3e-4f32),
            disc_loss: f64::NAN,
            batches_accepted: 8,
            ..MetricsRow::default()
        };
        let cells: Vec<String> = row.csv_line().split(',').map(String::from).collect();
        assert_eq!(cells.len(), 26);
        assert_eq!(cells[0], "3");
        assert_eq!(cells[1], "2048");
        assert_eq!(cells[2], "1.5");
        // PPO's f32 figures are widened exactly and print as that f64, as they always did.
        assert_eq!(cells[15], f64::from(3e-4f32).to_string());
        assert_eq!(cells[16], "NaN");
        assert_eq!(cells[19], "8");
        let schema = MetricsRow::json_schema();
        assert_eq!(schema["properties"]["iteration"]["type"], "integer");
        assert_eq!(
            schema["properties"]["wall_s"]["type"],
            serde_json::json!(["number", "null"])
        );
    }
}
