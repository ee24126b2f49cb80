//! `train.mcap`: the learner's MCAP log — `/train/metrics` (one message per iteration, the
//! columns of metrics.csv) and `/train/weights` (one per published weights version).

use std::path::Path;

use anyhow::{Context, Result};
use llpm_transport::record::{now_ns, ChannelId, Recorder};
use serde_json::json;

use super::metrics::MetricsRow;
use llpm_learner::intake::Counters;

/// The learner's recorder.
pub struct TrainRecorder {
    recorder: Recorder,
    metrics: ChannelId,
    weights: ChannelId,
}

impl TrainRecorder {
    /// Serves the channels live on `live` too.
    ///
    /// # Errors
    /// If a channel cannot be served.
    pub fn serve_live(&mut self, live: &llpm_transport::record::LiveServer) -> Result<()> {
        self.recorder.serve_live(live)?;
        Ok(())
    }

    /// Creates `path` with the learner's channels.
    ///
    /// # Errors
    /// If the file cannot be created.
    pub fn create(path: &Path) -> Result<Self> {
        let mut recorder =
            Recorder::create(path, "llpm").with_context(|| format!("creating {path:?}"))?;
        // Two small messages per iteration: end a chunk at each, so a killed learner's log
        // holds every iteration it finished.
        recorder.set_flush_interval(std::time::Duration::ZERO);
        let metrics = recorder.channel(
            "/train/metrics",
            "llpm.TrainMetrics",
            &MetricsRow::json_schema(),
        )?;
        let weights = recorder.channel(
            "/train/weights",
            "llpm.WeightsVersion",
            &json!({"type": "object", "properties": {
                "version": {"type": "integer"},
                "batches_accepted": {"type": "integer"},
                "batches_rejected": {"type": "integer"},
                "actor_restarts": {"type": "integer"},
                "actor_slots_retired": {"type": "integer"}
            }}),
        )?;
        Ok(Self {
            recorder,
            metrics,
            weights,
        })
    }

    /// Records one metrics row (NaN becomes null).
    ///
    /// # Errors
    /// If the write fails.
    pub fn metrics(&mut self, row: &MetricsRow) -> Result<()> {
        let map: serde_json::Map<String, serde_json::Value> = row.fields().into_iter().collect();
        Ok(self.recorder.write(self.metrics, now_ns(), &map)?)
    }

    /// Records that weights `version` was published.
    ///
    /// # Errors
    /// If the write fails.
    pub fn weights(&mut self, version: u64, counters: Counters) -> Result<()> {
        Ok(self.recorder.write(
            self.weights,
            now_ns(),
            &json!({
                "version": version,
                "batches_accepted": counters.accepted,
                "batches_rejected": counters.rejected,
                "actor_restarts": counters.restarts,
                "actor_slots_retired": counters.retired,
            }),
        )?)
    }

    /// Finalises the file, logging the transport's final counts.
    ///
    /// # Errors
    /// If the summary cannot be written.
    pub fn finish(self, counters: Counters) -> Result<()> {
        tracing::debug!("transport: {counters:?}");
        Ok(self.recorder.finish()?)
    }
}
