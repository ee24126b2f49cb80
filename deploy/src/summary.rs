//! [`CarSummary`]: what a car run did, printed as JSON at its end.

use serde::Serialize;

use crate::reading_gate::DroppedReadings;

/// What a car run did, printed as JSON at its end.
#[derive(Debug, Clone, Serialize)]
pub struct CarSummary {
    /// The car.
    pub car: u32,
    /// Cycles run (readings answered).
    pub cycles: u64,
    /// Cycles whose command left later than the deadline after the reading arrived.
    pub late_cycles: u64,
    /// Readings that came more than 1.5 periods after the previous one.
    pub reading_gaps: u64,
    /// Stops, in order: (cycle, reason).
    pub stops: Vec<(u64, String)>,
    /// Policy versions accepted / messages rejected.
    pub policies_accepted: u64,
    /// Policy messages refused.
    pub policies_rejected: u64,
    /// The version driving at the end.
    pub policy_version: Option<u64>,
    /// Reading arrival to command sent, µs: median and 99th percentile.
    pub latency_p50_us: f64,
    /// 99th percentile.
    pub latency_p99_us: f64,
    /// Policy arrival to its first command, µs, of each swap.
    pub swap_us: Vec<f64>,
    /// Mean `|d_e|` (m) and `|θ_e|` (rad) over the cycles driven by a policy.
    pub mean_abs_lateral_m: f64,
    /// Mean `|θ_e|` (rad).
    pub mean_abs_heading_rad: f64,
    /// Whether the end of the path was reached, and after how many control periods.
    pub reached_end: bool,
    /// Control periods driven until the end (`None` if not reached).
    pub periods_to_end: Option<u64>,
    /// Malformed sensor messages dropped.
    pub sensor_rejected: u64,
    /// Well-formed readings that started no cycle: not newer, stale or early.
    pub readings_dropped: DroppedReadings,
    /// Control messages refused: unsigned, not by a trusted key, for another car, replayed,
    /// or dropped unread (too long, or the queue full).
    pub controls_rejected: u64,
    /// Status and telemetry messages dropped because the outbox was full (a stalled link).
    pub outbox_dropped: u64,
}

impl CarSummary {
    /// The summary of car `id` before its first cycle.
    pub fn new(id: u32) -> Self {
        Self {
            car: id,
            cycles: 0,
            late_cycles: 0,
            reading_gaps: 0,
            stops: Vec::new(),
            policies_accepted: 0,
            policies_rejected: 0,
            policy_version: None,
            latency_p50_us: f64::NAN,
            latency_p99_us: f64::NAN,
            swap_us: Vec::new(),
            mean_abs_lateral_m: f64::NAN,
            mean_abs_heading_rad: f64::NAN,
            reached_end: false,
            periods_to_end: None,
            sensor_rejected: 0,
            readings_dropped: DroppedReadings::default(),
            controls_rejected: 0,
            outbox_dropped: 0,
        }
    }
}
