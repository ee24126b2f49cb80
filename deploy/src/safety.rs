//! [`Safety`]: the watchdog's state. Every active stop cause is kept (a later cause is never
//! lost behind an earlier one); a stop lifts only on an explicit, signed resume, and only once
//! no cause persists.

use std::fmt;

/// Why the car is stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum StopReason {
    /// No verified policy yet (not latched: the first accepted policy drives).
    NoPolicy,
    /// No fresh sensor reading for more than 2 control periods.
    SensorStale,
    /// The policy's action was not finite.
    PolicyOutput,
    /// `|d_e|` beyond the configured bound.
    LateralBound,
    /// An operator's e-stop.
    EStop,
    /// The end of the target path was reached.
    PathEnd,
    /// The car's log could not be written (a full disk): the car does not drive unlogged.
    LogFailed,
    /// An accepted policy or the car's state could not be stored.
    StoreFailed,
    /// A command could not be sent to the vehicle.
    VehicleLink,
}

/// Every latched reason, in the order of [`StopReason::bit`].
const LATCHED: [StopReason; 8] = [
    StopReason::SensorStale,
    StopReason::PolicyOutput,
    StopReason::LateralBound,
    StopReason::EStop,
    StopReason::PathEnd,
    StopReason::LogFailed,
    StopReason::StoreFailed,
    StopReason::VehicleLink,
];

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
            StopReason::LogFailed => "log_failed",
            StopReason::StoreFailed => "store_failed",
            StopReason::VehicleLink => "vehicle_link",
        }
    }

    fn bit(self) -> u16 {
        LATCHED
            .iter()
            .position(|&r| r == self)
            .map_or(0, |i| 1 << i)
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Driving, or stopped for one or more reasons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Safety {
    active: u16,
}

impl Safety {
    /// The first active stop cause (in [`StopReason`] order), if any.
    pub fn stopped(&self) -> Option<StopReason> {
        self.causes().next()
    }

    /// Every active stop cause, in [`StopReason`] order.
    pub fn causes(&self) -> impl Iterator<Item = StopReason> + '_ {
        LATCHED
            .iter()
            .copied()
            .filter(|r| self.active & r.bit() != 0)
    }

    /// Latches `reason` (added to any other active one); returns whether it was not active.
    pub fn stop(&mut self, reason: StopReason) -> bool {
        let bit = reason.bit();
        let new = self.active & bit == 0;
        self.active |= bit;
        new
    }

    /// Lifts every stop if none of the active causes persists, as `persists` judges each;
    /// the e-stop's cause is the operator's word, which the resume itself answers.
    ///
    /// # Errors
    /// The causes still present, or that the car was not stopped.
    pub fn resume(&mut self, persists: impl Fn(StopReason) -> bool) -> Result<(), String> {
        if self.active == 0 {
            return Err("not stopped".into());
        }
        let holding: Vec<&str> = self
            .causes()
            .filter(|&r| r != StopReason::EStop && persists(r))
            .map(StopReason::as_str)
            .collect();
        if !holding.is_empty() {
            return Err(format!("{} still holds", holding.join(", ")));
        }
        self.active = 0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cause_is_kept_and_a_resume_lifts_them_only_when_all_cleared() {
        let mut s = Safety::default();
        assert!(s.stop(StopReason::SensorStale));
        assert!(s.stop(StopReason::EStop), "a second cause is kept too");
        assert!(!s.stop(StopReason::EStop), "already active");
        assert!(
            s.stop(StopReason::PathEnd),
            "the path end is not lost behind others"
        );
        assert_eq!(s.stopped(), Some(StopReason::SensorStale));
        let all: Vec<_> = s.causes().collect();
        assert_eq!(
            all,
            [
                StopReason::SensorStale,
                StopReason::EStop,
                StopReason::PathEnd
            ]
        );
        let err = s.resume(|r| r == StopReason::PathEnd).unwrap_err();
        assert!(err.contains("path_end") && !err.contains("sensor"), "{err}");
        let err = s.resume(|_| true).unwrap_err();
        assert!(err.contains("sensor_stale, path_end"), "{err}");
        assert_eq!(s.causes().count(), 3, "a refused resume lifts nothing");
        s.resume(|_| false).unwrap();
        assert_eq!(s.stopped(), None);
        assert!(s.resume(|_| false).is_err());
    }
}
