//! Policies at the cycle boundary: the verified one waiting is swapped in and acknowledged;
//! the verifier's rejections are counted and logged (rate-limited), its store failures stop
//! the car.

use llpm_transport::record::now_ns;
use serde_json::json;

use super::CarRuntime;
use crate::log::Level;
use crate::verifier::lock;

impl CarRuntime {
    /// Swaps in a verified policy waiting for the cycle boundary, and acknowledges it.
    pub(super) fn swap_in(&mut self) {
        let Some((verified, arrived)) = lock(&self.mailbox.verified).take() else {
            return;
        };
        let swap_us = arrived.elapsed().as_secs_f64() * 1e6;
        let version = verified.version;
        let scratch = verified.policy.scratch(1);
        let previous = self.policy.as_ref().map(|p| p.2);
        self.policy = Some((verified.policy, scratch, version));
        self.summary.policy_version = Some(version);
        self.summary.policies_accepted += 1;
        self.summary.swap_us.push(swap_us);
        let event = json!({
            "event": "policy", "accepted": true, "version": version, "previous": previous,
            "rollback": verified.rollback, "sha256": verified.sha256,
            "source": verified.descriptor.source, "cycle": self.cycle, "swap_us": swap_us,
        });
        self.publish_status(event.clone());
        self.note(
            Level::Info,
            &format!(
                "policy version {version} driving from cycle {} ({})",
                self.cycle, verified.descriptor.source
            ),
        );
        let written = self.log.as_mut().map(|log| log.policy(now_ns(), &event));
        if let Some(Err(err)) = written {
            self.log_failed(&err);
        }
    }

    /// Counts the verifier's rejections and reports them (status, log line and the
    /// `/car/policy` record, a few per window: a flood of junk fills neither the network nor
    /// the disk); latches its store failures.
    pub(super) fn drain_events(&mut self) {
        self.take_store_failures();
        let events = std::mem::take(&mut *lock(&self.mailbox.events));
        for event in events {
            self.summary.policies_rejected += 1;
            let reason = event["reason"].as_str().unwrap_or("").to_owned();
            if self.report_rejected(
                |l| &mut l.policies,
                event.clone(),
                &format!("policy rejected: {reason}"),
            ) {
                let written = self.log.as_mut().map(|log| log.policy(now_ns(), &event));
                if let Some(Err(err)) = written {
                    self.log_failed(&err);
                }
            }
        }
    }
}
