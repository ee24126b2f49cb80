//! `results.csv` of an experiment's report: a header and one row per run, with its status,
//! score, return, steps, times, directory and (for a run that did not finish) the reason.

use super::aggregate::{RunOutcome, RunRecord, THRESHOLD};

/// `results.csv`: a header and one row per run.
pub fn results_csv(runs: &[RunRecord]) -> String {
    let mut out = String::from(
        "env,method,variant,row,trajectories,seed,status,normalized_score,task_return,episode_length,env_steps,train_seconds,wall_seconds,steps_to_0.85,dir,reason\n",
    );
    for r in runs {
        let (score, ret, len, steps, secs, wall, reason) = match &r.outcome {
            RunOutcome::Finished {
                normalized_score,
                task_return,
                episode_length,
                env_steps,
                train_seconds,
                wall_seconds,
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
        let line: Vec<String> = fields.iter().map(|f| csv_field(f)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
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
