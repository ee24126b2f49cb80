//! [`Safety`]: the watchdog's state. A stop is latched with its reason and lifts only on an
//! explicit resume, and only once its cause has cleared.

use std::fmt;

/// Why the car is stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// No verified policy yet (not latched: the first accepted policy drives).
    NoPolicy,
    /// No sensor reading for more than 2 control periods.
    SensorStale,
    /// The policy's action was not finite.
    PolicyOutput,
    /// `|d_e|` beyond the configured bound.
    LateralBound,
    /// An operator's e-stop.
    EStop,
    /// The end of the target path was reached.
    PathEnd,
}

impl StopReason {
    /// The reason as a word, for status messages and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::NoPolicy => "no_policy",
            StopReason::SensorStale => "sensor_stale",
            StopReason::PolicyOutput => "policy_output_not_finite",
            StopReason::LateralBound => "lateral_error_bound",
            StopReason::EStop => "estop",
            StopReason::PathEnd => "path_end",
        }
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Driving, or stopped for a reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Safety {
    latched: Option<StopReason>,
}

impl Safety {
    /// The latched stop, if any.
    pub fn stopped(&self) -> Option<StopReason> {
        self.latched
    }

    /// Latches a stop; returns whether it is new (the first stop's reason is kept).
    pub fn stop(&mut self, reason: StopReason) -> bool {
        if self.latched.is_some() {
            return false;
        }
        self.latched = Some(reason);
        true
    }

    /// Lifts the stop if `cause_persists` says nothing still holds: `Err` with what does.
    ///
    /// # Errors
    /// The reason still present, or that the car was not stopped.
    pub fn resume(&mut self, cause_persists: Option<StopReason>) -> Result<(), String> {
        match (self.latched, cause_persists) {
            (None, _) => Err("not stopped".into()),
            (Some(_), Some(cause)) => Err(format!("{cause} still holds")),
            (Some(_), None) => {
                self.latched = None;
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_latches_and_resumes_only_when_clear() {
        let mut s = Safety::default();
        assert!(s.stop(StopReason::SensorStale));
        assert!(!s.stop(StopReason::EStop), "the first reason is kept");
        assert_eq!(s.stopped(), Some(StopReason::SensorStale));
        let err = s.resume(Some(StopReason::SensorStale)).unwrap_err();
        assert!(err.contains("sensor_stale"), "{err}");
        assert_eq!(s.stopped(), Some(StopReason::SensorStale));
        s.resume(None).unwrap();
        assert_eq!(s.stopped(), None);
        assert!(s.resume(None).is_err());
    }
}
