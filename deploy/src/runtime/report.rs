//! What the car says: status messages on its status key, lines to stderr and the log.

use llpm_transport::record::now_ns;
use serde_json::{json, Value};

use super::CarRuntime;
use crate::log::Level;

impl CarRuntime {
    pub(super) fn publish_status(&self, mut event: Value) {
        event["car"] = json!(self.setup.id);
        if let Err(err) = self.status.put(event.to_string().as_bytes()) {
            tracing::warn!("car {}: status not sent: {err}", self.setup.id);
        }
    }

    /// Logs a line to stderr and to the MCAP log.
    pub(super) fn note(&mut self, level: Level, message: &str) {
        let id = self.setup.id;
        match level {
            Level::Info => tracing::info!("car {id}: {message}"),
            Level::Warning => tracing::warn!("car {id}: {message}"),
            Level::Error => tracing::error!("car {id}: {message}"),
        }
        if let Some(log) = self.log.as_mut() {
            if let Err(err) = log.line(now_ns(), level, message) {
                tracing::warn!("car {id}: log: {err}");
            }
        }
    }
}
