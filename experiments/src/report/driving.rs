//! The car's driving figures in `report.md`: per row (method and variant), the means over its
//! runs of their final evaluation's [`DrivingSummary`].

use std::fmt::Write;

use llpm_sim::car::DrivingSummary;

use super::aggregate::{RunOutcome, RunRecord};

/// The table of how each row's policies drove (`labels` in order), over every run of `runs`
/// (one env) that recorded its driving figures; `None` if none did (not a car, or an older
/// build).
pub fn driving_table(labels: &[&str], runs: &[&RunRecord]) -> Option<String> {
    let of = |r: &RunRecord| match &r.outcome {
        RunOutcome::Finished {
            driving: Some(d), ..
        } => Some(*d),
        _ => None,
    };
    if !runs.iter().any(|r| of(r).is_some()) {
        return None;
    }
    let mut md = String::from(
        "How the policies drove (final evaluation, mean over each row's runs: the share of \
         episodes that reached the path's end, the time to the end over the expert's on the \
         same starts where both reached it, mean |d_e| per metre driven, mean |θ_e|, throttle \
         sign changes per second, and the shares of cycles with the acceleration and the \
         steering at their limits; `llpm eval --json`'s `driving`):\n\n\
         | row | runs | reached the end | time to end / expert's | mean abs d_e (m) | mean abs θ_e (rad) | throttle sign changes per s | accel at limit | steer at limit |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for label in labels {
        let figures: Vec<DrivingSummary> = runs
            .iter()
            .filter(|r| r.label() == *label)
            .filter_map(|r| of(r))
            .collect();
        if figures.is_empty() {
            continue;
        }
        let n = figures.len() as f64;
        let mean = |f: fn(&DrivingSummary) -> f64| figures.iter().map(f).sum::<f64>() / n;
        let ratios: Vec<f64> = figures.iter().filter_map(|d| d.time_to_end_ratio).collect();
        let ratio = if ratios.is_empty() {
            "–".to_string()
        } else {
            format!("{:.3}", ratios.iter().sum::<f64>() / ratios.len() as f64)
        };
        let _ = writeln!(
            md,
            "| {label} | {} | {:.0}% | {ratio} | {:.4} | {:.4} | {:.3} | {:.1}% | {:.1}% |",
            figures.len(),
            100.0 * mean(|d| d.reached_end as f64 / d.drives.max(1) as f64),
            mean(|d| d.mean_abs_lateral_m),
            mean(|d| d.mean_abs_heading_rad),
            mean(|d| d.throttle_sign_changes_per_s),
            100.0 * mean(|d| d.accel_at_limit),
            100.0 * mean(|d| d.steer_at_limit),
        );
    }
    md.push('\n');
    Some(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_sim::car::{DrivingFigures, DrivingQuality};

    fn run(method: &str, pulsing: bool) -> RunRecord {
        let mut q = DrivingQuality::new(0.5, [0.5, 0.45]);
        for k in 0..60 {
            let accel = if pulsing && k % 2 == 0 {
                0.5
            } else {
                -0.5 * f64::from(pulsing)
            };
            q.push(&[0.0, 0.02, 0.01, 0.3], &[accel, 0.0]);
        }
        let figures: Vec<DrivingFigures> = vec![q.figures(true)];
        RunRecord {
            dir: "r".into(),
            env: "car".into(),
            method: method.into(),
            variant: None,
            trajectories: 10,
            seed: 100,
            outcome: RunOutcome::Finished {
                normalized_score: 1.0,
                task_return: 0.0,
                episode_length: 60.0,
                env_steps: 0,
                train_seconds: 0.0,
                wall_seconds: None,
                driving: Some(DrivingSummary::of(&figures, Some(30.0))),
            },
            fit_flagged: false,
            curve: Vec::new(),
        }
    }

    #[test]
    fn each_row_gets_its_runs_driving_figures() {
        let (a, b) = (run("llpm", false), run("gaifo", true));
        let table = driving_table(&["llpm", "gaifo"], &[&a, &b]).unwrap();
        assert!(
            table.contains("| llpm | 1 | 100% | 1.000 | 0.0100 | 0.0200 | 0.000 | 0.0% | 0.0% |"),
            "{table}"
        );
        assert!(
            table
                .contains("| gaifo | 1 | 100% | 1.000 | 0.0100 | 0.0200 | 1.967 | 100.0% | 0.0% |"),
            "{table}"
        );
        let mut old = run("llpm", false);
        if let RunOutcome::Finished { driving, .. } = &mut old.outcome {
            *driving = None;
        }
        assert_eq!(driving_table(&["llpm"], &[&old]), None);
    }
}
