//! `results.csv` of an experiment's report: a header and one row per run, with its status,
//! score, return, steps, times, directory and (for a run that did not finish) the reason.

use llpm_sim::car::DrivingSummary;

use super::aggregate::{RunOutcome, RunRecord, THRESHOLD};

/// `results.csv`: a header and one row per run.
pub fn results_csv(runs: &[RunRecord]) -> String {
    let mut out = String::from(
        "env,method,variant,row,trajectories,seed,status,normalized_score,task_return,episode_length,env_steps,train_seconds,wall_seconds,steps_to_0.85,dir,reason,\
         reached_end,time_to_end_s,time_to_end_ratio,mean_abs_lateral_m,mean_abs_heading_rad,throttle_sign_changes_per_s,accel_at_limit,steer_at_limit\n",
    );
    for r in runs {
        let driving = match &r.outcome {
            RunOutcome::Finished {
                driving: Some(d), ..
            } => driving_fields(d),
            _ => vec![String::new(); 8],
        };
        let (score, ret, len, steps, secs, wall, reason) = match &r.outcome {
            RunOutcome::Finished {
                normalized_score,
                task_return,
                episode_length,
                env_steps,
                train_seconds,
                wall_seconds,
                ..
            } => (
                normalized_score.to_string(),
                task_return.to_string(),
                episode_length.to_string(),
                env_steps.to_string(),
                format!("{train_seconds:.1}"),
                wall_seconds.map_or(String::new(), |w| format!("{w:.1}")),
                String::new(),
            ),
            RunOutcome::FitRejected(why) | RunOutcome::Failed(why) => (
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                why.clone(),
            ),
        };
        let fields = [
            r.env.clone(),
            r.method.clone(),
            r.variant.clone().unwrap_or_default(),
            r.label(),
            r.trajectories.to_string(),
            r.seed.to_string(),
            r.status().to_string(),
            score,
            ret,
            len,
            steps,
            secs,
            wall,
            r.steps_to(THRESHOLD)
                .map_or(String::new(), |s| s.to_string()),
            r.dir.display().to_string(),
            reason,
        ];
        let line: Vec<String> = fields
            .iter()
            .chain(&driving)
            .map(|f| csv_field(f))
            .collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// The car's driving figures of a run: the share of evaluation episodes that reached the end,
/// then [`DrivingSummary`]'s figures (a time only where some reached it).
fn driving_fields(d: &DrivingSummary) -> Vec<String> {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    vec![
        (d.reached_end as f64 / d.drives.max(1) as f64).to_string(),
        opt(d.time_to_end_s),
        opt(d.time_to_end_ratio),
        d.mean_abs_lateral_m.to_string(),
        d.mean_abs_heading_rad.to_string(),
        d.throttle_sign_changes_per_s.to_string(),
        d.accel_at_limit.to_string(),
        d.steer_at_limit.to_string(),
    ]
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_print_plainly() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
