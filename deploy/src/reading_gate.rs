//! [`ReadingGate`]: which sensor readings may start a cycle. A reading drives a command only
//! if its `seq` is newer than the last one taken, its `stamp_ns` is within `max_age` of the
//! car's clock (not older, not in the future beyond it), and it came at least `min_period`
//! after the last one taken. Anything else is dropped and counted: a replayed or reordered
//! reading, one that waited in a queue, a flood.

use std::time::{Duration, Instant};

use crate::vehicle::Reading;

/// Why a reading was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dropped {
    /// Its `seq` is not newer than the last reading taken.
    NotNewer,
    /// Its stamp is more than `max_age` from the car's clock.
    Stale,
    /// It came less than `min_period` after the last reading taken.
    Early,
}

/// Counts of dropped readings, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DroppedReadings {
    /// `seq` not newer than the last taken (replayed or reordered).
    pub not_newer: u64,
    /// Stamp older than the bound (or ahead of the car's clock by more).
    pub stale: u64,
    /// Within `min_period` of the last one taken.
    pub early: u64,
}

/// The gate's state.
#[derive(Debug, Clone)]
pub struct ReadingGate {
    max_age_ns: u64,
    min_period: Duration,
    last_seq: Option<u64>,
    last_arrival: Option<Instant>,
    /// What was dropped so far.
    pub dropped: DroppedReadings,
}

impl ReadingGate {
    /// A gate that takes readings at most `max_age` old and `min_period` apart.
    pub fn new(max_age: Duration, min_period: Duration) -> Self {
        Self {
            max_age_ns: u64::try_from(max_age.as_nanos()).unwrap_or(u64::MAX),
            min_period,
            last_seq: None,
            last_arrival: None,
            dropped: DroppedReadings::default(),
        }
    }

    /// Judges `reading` with the car's clock at `now_ns` (ns since the UNIX epoch); a taken
    /// reading becomes the last one.
    ///
    /// # Errors
    /// Why it was dropped (and counted).
    pub fn admit(&mut self, reading: &Reading, now_ns: u64) -> Result<(), Dropped> {
        let verdict = self.judge(reading, now_ns);
        match verdict {
            Ok(()) => {
                self.last_seq = Some(reading.sensors.seq);
                self.last_arrival = Some(reading.arrived);
            }
            Err(Dropped::NotNewer) => self.dropped.not_newer += 1,
            Err(Dropped::Stale) => self.dropped.stale += 1,
            Err(Dropped::Early) => self.dropped.early += 1,
        }
        verdict
    }

    fn judge(&self, reading: &Reading, now_ns: u64) -> Result<(), Dropped> {
        if self
            .last_seq
            .is_some_and(|last| reading.sensors.seq <= last)
        {
            return Err(Dropped::NotNewer);
        }
        if now_ns.abs_diff(reading.sensors.stamp_ns) > self.max_age_ns {
            return Err(Dropped::Stale);
        }
        if self
            .last_arrival
            .is_some_and(|last| reading.arrived.saturating_duration_since(last) < self.min_period)
        {
            return Err(Dropped::Early);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::SensorReading;

    fn reading(seq: u64, stamp_ns: u64, arrived: Instant) -> Reading {
        Reading {
            sensors: SensorReading {
                seq,
                stamp_ns,
                pose: [0.0, 0.0, 0.0, 0.0],
            },
            arrived,
        }
    }

    #[test]
    fn only_newer_fresh_readings_a_period_apart_start_a_cycle() {
        let ms = Duration::from_millis;
        let mut gate = ReadingGate::new(ms(500), ms(250));
        let t0 = Instant::now();
        let now = 1_000_000_000_000u64;
        assert_eq!(gate.admit(&reading(5, now, t0), now), Ok(()));
        // A lower or the same seq (a replay, a reordered reading).
        assert_eq!(
            gate.admit(&reading(4, now, t0 + ms(500)), now),
            Err(Dropped::NotNewer)
        );
        assert_eq!(
            gate.admit(&reading(5, now, t0 + ms(500)), now),
            Err(Dropped::NotNewer)
        );
        // A stamp 600 ms old, or 600 ms ahead of the car's clock.
        let old = now - 600_000_000;
        assert_eq!(
            gate.admit(&reading(6, old, t0 + ms(500)), now),
            Err(Dropped::Stale)
        );
        assert_eq!(
            gate.admit(&reading(6, now + 600_000_000, t0 + ms(500)), now),
            Err(Dropped::Stale)
        );
        // Too soon after the last one taken.
        assert_eq!(
            gate.admit(&reading(6, now, t0 + ms(100)), now),
            Err(Dropped::Early)
        );
        assert_eq!(gate.admit(&reading(6, now, t0 + ms(300)), now), Ok(()));
        assert_eq!(
            gate.dropped,
            DroppedReadings {
                not_newer: 2,
                stale: 2,
                early: 1
            }
        );
    }
}
