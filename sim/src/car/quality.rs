//! [`DrivingQuality`]: how a car was driven, as figures — fed one control cycle at a time with
//! the features the policy saw and the command it gave, so that the simulator's evaluation, the
//! reports and the car runtime compute the same figures the same way.

use serde::{Deserialize, Serialize};

/// The figures of one drive (an episode, or the cycles a policy drove a car), from
/// [`DrivingQuality::figures`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrivingFigures {
    /// Control cycles fed.
    pub cycles: usize,
    /// Their time, `cycles · Δt` (s).
    pub time_s: f64,
    /// Whether the drive reached the end of the path (as the caller said).
    pub reached_end: bool,
    /// Distance driven, `Σ v · Δt` over the readings (m).
    pub metres: f64,
    /// Mean `|d_e|` per metre driven (m): each reading's `|d_e|` weighted by its speed, so that
    /// time standing still neither dilutes nor adds to it (0 for a drive that never moved).
    pub mean_abs_lateral_m: f64,
    /// Mean `|θ_e|` per cycle (rad).
    pub mean_abs_heading_rad: f64,
    /// Throttle sign changes per second of the drive (1/s): cycles whose acceleration command
    /// has the opposite sign of the last one before it that had a sign. A command within
    /// [`THROTTLE_DEADBAND`] of its limit has none (the throttle is off), so that holding
    /// the speed with tiny corrections either way is not counted as pulsing.
    pub throttle_sign_changes_per_s: f64,
    /// Share of cycles whose acceleration command is at its limit (in [0, 1]).
    pub accel_at_limit: f64,
    /// Share of cycles whose steering command is at its limit.
    pub steer_at_limit: f64,
    /// Share of cycles with either command at its limit.
    pub action_at_limit: f64,
}

/// An accumulator of [`DrivingFigures`]: [`push`](DrivingQuality::push) each cycle a policy
/// drove, then read [`figures`](DrivingQuality::figures). No allocation.
///
/// # Examples
/// ```
/// use llpm_sim::car::DrivingQuality;
/// // Δt = 0.5 s; limits 0.5 m/s² and 0.45 rad.
/// let mut q = DrivingQuality::new(0.5, [0.5, 0.45]);
/// // Features (V_t − v, θ_e, d_e, v) of each reading, then the command (m/s², rad).
/// q.push(&[0.3, 0.0, 0.02, 0.0], &[0.5, 0.1]);
/// q.push(&[0.05, 0.01, 0.01, 0.25], &[-0.1, 0.0]);
/// let f = q.figures(false);
/// assert_eq!(f.cycles, 2);
/// assert!((f.metres - 0.125).abs() < 1e-12);
/// assert!((f.throttle_sign_changes_per_s - 1.0).abs() < 1e-12); // one change in 1 s
/// assert_eq!(f.accel_at_limit, 0.5);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DrivingQuality {
    dt_s: f64,
    limits: [f64; 2],
    cycles: usize,
    speed_sum: f64,
    lateral_by_speed: f64,
    heading_sum: f64,
    sign_changes: usize,
    last_sign: i8,
    accel_at_limit: usize,
    steer_at_limit: usize,
    any_at_limit: usize,
}

/// A command within this fraction of its limit counts as at the limit (the clip is exact, but
/// the runtime's scaling may round).
const AT_LIMIT: f64 = 1.0 - 1e-6;

/// An acceleration command smaller than this share of its limit has no sign in
/// [`DrivingFigures::throttle_sign_changes_per_s`] (5%: 0.025 m/s² on the robot car, a speed
/// change of 0.0125 m/s over its 0.5 s period).
pub const THROTTLE_DEADBAND: f64 = 0.05;

impl DrivingQuality {
    /// An empty drive of a car with control period `dt_s` and command limits `limits =
    /// [max_accel_mps2, max_steer_rad]` (the `±1` of the normalised action).
    pub fn new(dt_s: f64, limits: [f64; 2]) -> Self {
        Self {
            dt_s,
            limits,
            cycles: 0,
            speed_sum: 0.0,
            lateral_by_speed: 0.0,
            heading_sum: 0.0,
            sign_changes: 0,
            last_sign: 0,
            accel_at_limit: 0,
            steer_at_limit: 0,
            any_at_limit: 0,
        }
    }

    /// Feeds one cycle: `features = (V_t − v, θ_e, d_e, v)` of its reading and the `command =
    /// [accel (m/s²), steer (rad)]` given after it (as clipped to the limits, or not: beyond a
    /// limit counts as at it). Feed only cycles a policy drove (not a stop's).
    pub fn push(&mut self, features: &[f64; 4], command: &[f64; 2]) {
        let [_, theta_e, d_e, v] = *features;
        let v = v.max(0.0);
        let [accel, steer] = *command;
        let band = THROTTLE_DEADBAND * self.limits[0];
        let sign = if accel > band {
            1
        } else if accel < -band {
            -1
        } else {
            0
        };
        if sign != 0 {
            if self.last_sign != 0 && sign != self.last_sign {
                self.sign_changes += 1;
            }
            self.last_sign = sign;
        }
        self.cycles += 1;
        self.speed_sum += v;
        self.lateral_by_speed += d_e.abs() * v;
        self.heading_sum += theta_e.abs();
        let accel_limit = accel.abs() >= AT_LIMIT * self.limits[0];
        let steer_limit = steer.abs() >= AT_LIMIT * self.limits[1];
        self.accel_at_limit += usize::from(accel_limit);
        self.steer_at_limit += usize::from(steer_limit);
        self.any_at_limit += usize::from(accel_limit || steer_limit);
    }

    /// Cycles fed so far.
    pub fn cycles(&self) -> usize {
        self.cycles
    }

    /// The figures of the cycles fed; `reached_end` says whether the drive reached the end of
    /// its path. All zero (and `reached_end` as given) before the first cycle.
    pub fn figures(&self, reached_end: bool) -> DrivingFigures {
        let n = self.cycles.max(1) as f64;
        let time_s = self.cycles as f64 * self.dt_s;
        DrivingFigures {
            cycles: self.cycles,
            time_s,
            reached_end,
            metres: self.speed_sum * self.dt_s,
            mean_abs_lateral_m: if self.speed_sum > 0.0 {
                self.lateral_by_speed / self.speed_sum
            } else {
                0.0
            },
            mean_abs_heading_rad: self.heading_sum / n,
            throttle_sign_changes_per_s: if time_s > 0.0 {
                self.sign_changes as f64 / time_s
            } else {
                0.0
            },
            accel_at_limit: self.accel_at_limit as f64 / n,
            steer_at_limit: self.steer_at_limit as f64 / n,
            action_at_limit: self.any_at_limit as f64 / n,
        }
    }
}

/// [`DrivingFigures`] over several drives, and the time to the end against a reference's
/// (the expert's on the same starts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrivingSummary {
    /// Drives.
    pub drives: usize,
    /// Drives that reached the end of the path.
    pub reached_end: usize,
    /// Mean time to the end (s) over the drives that reached it.
    pub time_to_end_s: Option<f64>,
    /// `time_to_end_s` over the reference's (`None` without one, or if either is `None`).
    pub time_to_end_ratio: Option<f64>,
    /// Mean over drives of their mean `|d_e|` per metre driven (m).
    pub mean_abs_lateral_m: f64,
    /// Mean over drives of their mean `|θ_e|` (rad).
    pub mean_abs_heading_rad: f64,
    /// Mean over drives of their throttle sign changes per second (1/s).
    pub throttle_sign_changes_per_s: f64,
    /// Mean over drives of their share of cycles with the acceleration at its limit.
    pub accel_at_limit: f64,
    /// Mean over drives of their share of cycles with the steering at its limit.
    pub steer_at_limit: f64,
    /// Mean over drives of their share of cycles with either command at its limit.
    pub action_at_limit: f64,
}

impl DrivingSummary {
    /// The summary of `drives` (summed in order; all zero for none), with the time to the end
    /// compared with `reference_time_to_end_s` when given.
    pub fn of(drives: &[DrivingFigures], reference_time_to_end_s: Option<f64>) -> Self {
        let n = drives.len().max(1) as f64;
        let mean = |f: fn(&DrivingFigures) -> f64| drives.iter().map(f).sum::<f64>() / n;
        let ends: Vec<f64> = drives
            .iter()
            .filter(|d| d.reached_end)
            .map(|d| d.time_s)
            .collect();
        let time_to_end_s =
            (!ends.is_empty()).then(|| ends.iter().sum::<f64>() / ends.len() as f64);
        Self {
            drives: drives.len(),
            reached_end: ends.len(),
            time_to_end_s,
            time_to_end_ratio: time_to_end_s
                .zip(reference_time_to_end_s)
                .map(|(t, r)| t / r),
            mean_abs_lateral_m: mean(|d| d.mean_abs_lateral_m),
            mean_abs_heading_rad: mean(|d| d.mean_abs_heading_rad),
            throttle_sign_changes_per_s: mean(|d| d.throttle_sign_changes_per_s),
            accel_at_limit: mean(|d| d.accel_at_limit),
            steer_at_limit: mean(|d| d.steer_at_limit),
            action_at_limit: mean(|d| d.action_at_limit),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulsing_throttle_is_counted_at_its_limit_and_changing_sign_every_cycle() {
        let mut q = DrivingQuality::new(0.5, [0.5, 0.45]);
        for k in 0..10 {
            let (v, accel) = if k % 2 == 0 { (0.0, 0.5) } else { (0.25, -0.7) };
            q.push(&[0.3 - v, 0.0, 0.01, v], &[accel, 0.45 * 0.5]);
        }
        let f = q.figures(true);
        assert_eq!((f.cycles, f.time_s, f.reached_end), (10, 5.0, true));
        // 9 changes in 5 s; beyond the limit counts as at it.
        assert!((f.throttle_sign_changes_per_s - 1.8).abs() < 1e-12, "{f:?}");
        assert_eq!((f.accel_at_limit, f.steer_at_limit), (1.0, 0.0));
        assert_eq!(f.action_at_limit, 1.0);
        assert!((f.metres - 5.0 * 0.25 * 0.5).abs() < 1e-12);
    }

    #[test]
    fn lateral_error_is_weighted_by_the_distance_driven() {
        let mut q = DrivingQuality::new(0.1, [3.0, 0.5]);
        // Standing still 0.5 m off the path, then driving 1 m/s at 0.1 m and 0.3 m.
        q.push(&[1.0, 0.2, 0.5, 0.0], &[1.0, 0.0]);
        q.push(&[0.0, 0.0, 0.1, 1.0], &[0.0, 0.5]);
        q.push(&[0.0, -0.1, -0.3, 1.0], &[0.0, -0.5]);
        let f = q.figures(false);
        assert!((f.mean_abs_lateral_m - 0.2).abs() < 1e-12, "{f:?}");
        assert!((f.mean_abs_heading_rad - 0.1).abs() < 1e-12, "{f:?}");
        assert_eq!(f.throttle_sign_changes_per_s, 0.0); // 0 has no sign
                                                        // Within the deadband (5% of the limit) the throttle is off: ±0.1 of 3 m/s² is no
                                                        // change, +1 after −0.1 either; only a change between commands beyond it counts.
        let mut q = DrivingQuality::new(0.5, [3.0, 0.5]);
        for accel in [1.0, -0.1, 0.1, 0.05, -0.2, 0.3, 0.0] {
            q.push(&[0.0, 0.0, 0.0, 1.0], &[accel, 0.0]);
        }
        let changes = q.figures(false).throttle_sign_changes_per_s * 3.5;
        assert!((changes - 2.0).abs() < 1e-12, "{changes}");
        assert!((f.steer_at_limit - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(
            DrivingQuality::new(0.1, [1.0, 1.0]).figures(false).cycles,
            0
        );
    }

    #[test]
    fn a_summary_times_only_the_drives_that_reached_the_end() {
        let drive = |cycles: usize, end: bool| {
            let mut q = DrivingQuality::new(0.5, [0.5, 0.45]);
            for _ in 0..cycles {
                q.push(&[0.0, 0.1, 0.02, 0.3], &[0.1, 0.0]);
            }
            q.figures(end)
        };
        let s = DrivingSummary::of(
            &[drive(60, true), drive(80, true), drive(10, false)],
            Some(35.0),
        );
        assert_eq!((s.drives, s.reached_end), (3, 2));
        assert_eq!(s.time_to_end_s, Some(35.0));
        assert_eq!(s.time_to_end_ratio, Some(1.0));
        assert!((s.mean_abs_lateral_m - 0.02).abs() < 1e-12);
        let none = DrivingSummary::of(&[drive(10, false)], Some(30.0));
        assert_eq!((none.time_to_end_s, none.time_to_end_ratio), (None, None));
    }
}
