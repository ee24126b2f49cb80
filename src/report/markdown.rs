//! The text of an experiment report: `results.csv` (one row per run) and `report.md` (per
//! env: score table, steps to [`THRESHOLD`], and where llpm beats each baseline).

use std::fmt::Write as _;
use std::path::Path;

use super::aggregate::{groups, Group, RunOutcome, RunRecord, THRESHOLD};

/// `results.csv`: a header and one row per run.
pub fn results_csv(runs: &[RunRecord]) -> String {
    let mut out = String::from(
        "env,method,variant,row,trajectories,seed,status,normalized_score,task_return,episode_length,env_steps,train_seconds,steps_to_0.85,dir,reason\n",
    );
    for r in runs {
        let (score, ret, len, steps, secs, reason) = match &r.outcome {
            RunOutcome::Finished {
                normalized_score,
                task_return,
                episode_length,
                env_steps,
                train_seconds,
            } => (
                normalized_score.to_string(),
                task_return.to_string(),
                episode_length.to_string(),
                env_steps.to_string(),
                format!("{train_seconds:.1}"),
                String::new(),
            ),
            RunOutcome::FitRejected(why) | RunOutcome::Failed(why) => (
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

fn fmt_score(g: &Group<'_>) -> String {
    match g.score() {
        Some((m, s, _)) => format!("{m:.2} ± {s:.2}"),
        None => "–".into(),
    }
}

/// `report.md` for the runs under `root`; `figures` are the figure files (relative to the
/// report directory) to link.
pub fn report_md(root: &Path, runs: &[RunRecord], figures: &[String]) -> String {
    let all = groups(runs);
    let finished = runs.iter().filter(|r| r.status() == "finished").count();
    let rejected = runs.iter().filter(|r| r.status() == "fit-rejected").count();
    let mut md = String::new();
    let _ = writeln!(md, "# Experiment report: {}\n", root.display());
    let _ = writeln!(
        md,
        "{} runs: {finished} finished, {rejected} with the proxy fit rejected as degenerate, {} failed otherwise. \
         Scores are the normalized score `(R − R_random)/(R_expert − R_random)` of each run's final \
         deterministic evaluation, mean ± sample std over the seeds listed; a rejected fit counts as 0 \
         (it produced no policy), other failures are left out of the means. Rows group runs by the \
         env, method, variant and trajectory count their own config.toml and summary.json record. \
         One row per run: `results.csv`.\n",
        runs.len(),
        runs.len() - finished - rejected
    );
    let mut envs: Vec<&str> = Vec::new();
    for g in &all {
        if !envs.contains(&g.env.as_str()) {
            envs.push(&g.env);
        }
    }
    for env in envs {
        let here: Vec<&Group<'_>> = all.iter().filter(|g| g.env == env).collect();
        let mut ks: Vec<usize> = here.iter().map(|g| g.trajectories).collect();
        ks.sort_unstable();
        ks.dedup();
        let mut labels: Vec<&str> = Vec::new();
        for g in &here {
            if !labels.contains(&g.label.as_str()) {
                labels.push(&g.label);
            }
        }
        let find = |label: &str, k: usize| {
            here.iter()
                .find(|g| g.label == label && g.trajectories == k)
                .copied()
        };
        let header = |md: &mut String| {
            let cols: Vec<String> = ks.iter().map(|k| format!("k = {k}")).collect();
            let _ = writeln!(md, "| method | {} |", cols.join(" | "));
            let _ = writeln!(md, "|---|{}", "---|".repeat(ks.len()));
        };
        let _ = writeln!(md, "## {env}\n");
        let _ = writeln!(
            md,
            "Normalized score against the number of expert trajectories k (mean ± std; seeds; fits rejected):\n"
        );
        header(&mut md);
        for label in &labels {
            let cells: Vec<String> = ks
                .iter()
                .map(|&k| match find(label, k) {
                    None => "–".into(),
                    Some(g) => {
                        let seeds: Vec<String> =
                            g.runs.iter().map(|r| r.seed.to_string()).collect();
                        let mut notes = vec![format!("seeds {}", seeds.join(", "))];
                        if g.fit_rejected() > 0 {
                            notes.push(format!("{} fit rejected", g.fit_rejected()));
                        }
                        if g.failed() > 0 {
                            notes.push(format!("{} failed", g.failed()));
                        }
                        match g.score() {
                            Some(_) => format!("**{}** ({})", fmt_score(g), notes.join("; ")),
                            None => format!("– ({})", notes.join("; ")),
                        }
                    }
                })
                .collect();
            let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
        }
        let _ = writeln!(
            md,
            "\nEnv steps until a training iteration's episodes reach a normalized score of {THRESHOLD} \
             (metrics.csv, stochastic policy), mean over the seeds that reach it:\n"
        );
        header(&mut md);
        for label in &labels {
            let cells: Vec<String> = ks
                .iter()
                .map(|&k| match find(label, k) {
                    None => "–".into(),
                    Some(g) => {
                        let reached: Vec<f64> = g
                            .runs
                            .iter()
                            .filter_map(|r| r.steps_to(THRESHOLD))
                            .collect();
                        let finished = g.runs.iter().filter(|r| r.status() == "finished").count();
                        if finished == 0 {
                            "– (no finished run)".into()
                        } else if reached.is_empty() {
                            "not reached".into()
                        } else {
                            let mean = reached.iter().sum::<f64>() / reached.len() as f64;
                            format!(
                                "{} ({} of {} seeds)",
                                format_steps(mean),
                                reached.len(),
                                g.runs.len()
                            )
                        }
                    }
                })
                .collect();
            let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
        }
        let _ = writeln!(md);
        for sentence in comparisons(env, &labels, &ks, &find) {
            let _ = writeln!(md, "- {sentence}");
        }
        let _ = writeln!(md);
    }
    if !figures.is_empty() {
        let _ = writeln!(md, "## Figures\n");
        for f in figures {
            let _ = writeln!(md, "- [{f}]({f})");
        }
    }
    md
}

/// The smallest difference of mean normalized score that the report calls a win: 0.02, the
/// precision its tables print, so that 1.00 ± 0.00 against 1.00 ± 0.00 is never "beats".
const MIN_WIN: f64 = 0.02;

/// How llpm's (mean, std) compares with another row's.
#[derive(Debug, PartialEq, Eq)]
enum Verdict {
    Beats,
    Loses,
    Ties,
}

/// A win needs a mean above the other's by more than the larger of the two stds and of
/// [`MIN_WIN`].
fn verdict((ma, sa): (f64, f64), (mb, sb): (f64, f64)) -> Verdict {
    let margin = sa.max(sb).max(MIN_WIN);
    if ma - mb > margin {
        Verdict::Beats
    } else if mb - ma > margin {
        Verdict::Loses
    } else {
        Verdict::Ties
    }
}

/// Plain sentences: for each other method row, where llpm's mean is above it by more than
/// the larger of the two stds (and of [`MIN_WIN`]), where below, and where neither.
fn comparisons<'a>(
    env: &str,
    labels: &[&str],
    ks: &[usize],
    find: &dyn Fn(&str, usize) -> Option<&'a Group<'a>>,
) -> Vec<String> {
    if !labels.contains(&"llpm") {
        return vec![format!("{env}: no llpm runs to compare.")];
    }
    let mut out = Vec::new();
    for other in labels.iter().filter(|l| **l != "llpm") {
        let (mut beats, mut loses, mut ties) = (Vec::new(), Vec::new(), Vec::new());
        for &k in ks {
            let (Some(a), Some(b)) = (find("llpm", k), find(other, k)) else {
                continue;
            };
            let (Some((ma, sa, _)), Some((mb, sb, _))) = (a.score(), b.score()) else {
                continue;
            };
            // The sentence's subject first: llpm's score, except where the other wins.
            let text = |(m1, s1): (f64, f64), (m2, s2): (f64, f64)| {
                format!("k = {k}: {m1:.2} ± {s1:.2} vs {m2:.2} ± {s2:.2}")
            };
            match verdict((ma, sa), (mb, sb)) {
                Verdict::Beats => beats.push(text((ma, sa), (mb, sb))),
                Verdict::Loses => loses.push(text((mb, sb), (ma, sa))),
                Verdict::Ties => ties.push(text((ma, sa), (mb, sb))),
            }
        }
        if beats.is_empty() && loses.is_empty() && ties.is_empty() {
            continue;
        }
        let mut parts = Vec::new();
        if !beats.is_empty() {
            parts.push(format!("llpm beats {other} ({})", beats.join("; ")));
        }
        if !loses.is_empty() {
            parts.push(format!("{other} beats llpm ({})", loses.join("; ")));
        }
        if !ties.is_empty() {
            parts.push(format!(
                "llpm does not beat {other} beyond the std or 0.02 ({})",
                ties.join("; ")
            ));
        }
        out.push(format!("{env}: {}.", parts.join("; ")));
    }
    out
}

/// Env steps for a table: `950`, `24.6k`, `1.25M`.
fn format_steps(steps: f64) -> String {
    if steps >= 1e6 {
        format!("{:.2}M", steps / 1e6)
    } else if steps >= 1e3 {
        format!("{:.1}k", steps / 1e3)
    } else {
        format!("{steps:.0}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_win_needs_more_than_the_larger_std_and_more_than_two_hundredths() {
        assert_eq!(verdict((0.98, 0.01), (0.90, 0.03)), Verdict::Beats);
        assert_eq!(verdict((0.90, 0.03), (0.98, 0.01)), Verdict::Loses);
        // Within the larger std.
        assert_eq!(verdict((0.98, 0.10), (0.90, 0.03)), Verdict::Ties);
        // Seeds that all agree: a 0.003 difference is beyond the std but not a win.
        assert_eq!(verdict((1.003, 0.001), (1.000, 0.002)), Verdict::Ties);
        assert_eq!(verdict((0.975, 0.001), (1.000, 0.002)), Verdict::Loses);
    }

    #[test]
    fn steps_and_csv_fields_print_plainly() {
        assert_eq!(format_steps(24_576.0), "24.6k");
        assert_eq!(format_steps(1_250_000.0), "1.25M");
        assert_eq!(format_steps(512.0), "512");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
