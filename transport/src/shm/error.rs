//! Errors of the iceoryx2 services.

use std::time::Duration;

/// Why an iceoryx2 service or port could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    /// A node, service or port could not be created or opened, or an operation on it failed.
    #[error("iceoryx2 service `{service}`: {action} failed: {reason}")]
    Service {
        /// The service (or node) name.
        service: String,
        /// What was attempted.
        action: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The service did not appear within the wait.
    #[error("iceoryx2 service `{service}` did not appear within {waited:?}: is the learner of this run running on this host?")]
    NotFound {
        /// The service name.
        service: String,
        /// How long it was waited for.
        waited: Duration,
    },
}

/// The [`ShmError::Service`] of `action` on `service`, from iceoryx2's error.
pub(super) fn fail(
    service: &str,
    action: &'static str,
) -> impl FnOnce(&dyn std::fmt::Debug) -> ShmError {
    let service = service.to_string();
    move |reason| ShmError::Service {
        service,
        action,
        reason: format!("{reason:?}"),
    }
}
