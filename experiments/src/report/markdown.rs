//! The text of `report.md`, an experiment's report: per env the score table, steps to
//! [`THRESHOLD`] and where llpm beats each baseline; the table of every row over all its runs.

use std::fmt::Write as _;
use std::path::Path;

use super::aggregate::{
    env_rank, first_seen, groups, method_rank, Group, RunOutcome, RunRecord, THRESHOLD,
};
use super::driving::driving_table;

/// How long the finished runs took: the sum of their `wall_seconds`, in all and per env, and
/// how many record none. `None` when no run records it.
pub fn wall_sentence(runs: &[RunRecord]) -> Option<String> {
    let mut per_env: Vec<(&str, f64)> = Vec::new();
    let (mut timed, mut untimed) = (0usize, 0usize);
    for r in runs {
        let RunOutcome::Finished { wall_seconds, .. } = &r.outcome else {
            continue;
        };
        let Some(w) = wall_seconds else {
            untimed += 1;
            continue;
        };
        timed += 1;
        match per_env.iter_mut().find(|(e, _)| *e == r.env) {
            Some((_, sum)) => *sum += w,
            None => per_env.push((&r.env, *w)),
        }
    }
    if timed == 0 {
        return None;
    }
    let total: f64 = per_env.iter().map(|(_, s)| s).sum();
    let envs: Vec<String> = per_env
        .iter()
        .map(|(e, s)| format!("{e} {:.2} h", s / 3600.0))
        .collect();
    let mut text = format!(
        "Wall time: the {timed} finished runs that record it took {:.2} h in all, one after another \
         (the sum of each `llpm train`'s `wall_seconds`, expert to summary; runs side by side each \
         count their own): {}.",
        total / 3600.0,
        envs.join(", ")
    );
    if untimed > 0 {
        text.push_str(&format!(
            " {untimed} finished runs record no wall time (an older build)."
        ));
    }
    Some(text)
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
    if let Some(wall) = wall_sentence(runs) {
        let _ = writeln!(md, "{wall}\n");
    }
    for env in first_seen(all.iter().map(|g| g.env.as_str())) {
        let here: Vec<&Group<'_>> = all.iter().filter(|g| g.env == env).collect();
        let mut ks: Vec<usize> = here.iter().map(|g| g.trajectories).collect();
        ks.sort_unstable();
        ks.dedup();
        let labels = first_seen(here.iter().map(|g| g.label.as_str()));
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
        let common = common_seeds(&here);
        let seeds_note = match &common {
            Some(seeds) => format!("every cell over seeds {}", seeds.join(", ")),
            None => "seeds per cell".into(),
        };
        let _ = writeln!(
            md,
            "Normalized score against the number of expert trajectories k (mean ± std, {seeds_note}; fits rejected; in bold the best mean of each k but for true-reward, the oracle):\n"
        );
        // Each column's best mean among the learners, as shown (true-reward is the oracle).
        let best: Vec<Option<String>> = ks
            .iter()
            .map(|&k| {
                labels
                    .iter()
                    .filter(|l| **l != "true-reward")
                    .filter_map(|l| find(l, k)?.score().map(|(m, _, _)| m))
                    .reduce(f64::max)
                    .map(|m| format!("{m:.2}"))
            })
            .collect();
        header(&mut md);
        for label in &labels {
            let cells: Vec<String> = ks
                .iter()
                .zip(&best)
                .map(|(&k, best)| match find(label, k) {
                    None => "–".into(),
                    Some(g) => {
                        let mut notes = Vec::new();
                        if common.is_none() {
                            let seeds: Vec<String> =
                                g.runs.iter().map(|r| r.seed.to_string()).collect();
                            notes.push(format!("seeds {}", seeds.join(", ")));
                        }
                        if g.fit_rejected() > 0 {
                            notes.push(format!("{} fit rejected", g.fit_rejected()));
                        }
                        if g.failed() > 0 {
                            notes.push(format!("{} failed", g.failed()));
                        }
                        let notes = if notes.is_empty() {
                            String::new()
                        } else {
                            format!(" ({})", notes.join("; "))
                        };
                        match g.score() {
                            Some((m, _, _)) if best.as_deref() == Some(&format!("{m:.2}")) => {
                                format!("**{}**{notes}", fmt_score(g))
                            }
                            Some(_) => format!("{}{notes}", fmt_score(g)),
                            None => format!("–{notes}"),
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
        let llpm: Vec<&RunRecord> = here
            .iter()
            .filter(|g| g.label == "llpm")
            .flat_map(|g| g.runs.iter().copied())
            .collect();
        if let Some(sentence) = bar_sentence(env, &llpm) {
            let _ = writeln!(md, "- {sentence}");
        }
        for sentence in comparisons(env, &labels, &ks, &find) {
            let _ = writeln!(md, "- {sentence}");
        }
        let _ = writeln!(md);
        let env_runs: Vec<&RunRecord> = here.iter().flat_map(|g| g.runs.iter().copied()).collect();
        if let Some(table) = driving_table(&labels, &env_runs) {
            md.push_str(&table);
        }
    }
    if let Some(table) = rows_over_envs(runs) {
        md.push_str(&table);
    }
    if !figures.is_empty() {
        let _ = writeln!(md, "## Figures\n");
        for f in figures {
            let _ = writeln!(md, "- [{f}]({f})");
        }
    }
    md
}

/// Where the runs have variants (an ablation grid): a table of every row against every env,
/// each cell the mean over all the row's runs there (every k and seed; a rejected fit counts
/// 0), the lowest run in brackets, the rejected fits counted, and the runs counted where a
/// cell has fewer than the fullest.
fn rows_over_envs(runs: &[RunRecord]) -> Option<String> {
    if runs.iter().all(|r| r.variant.is_none()) {
        return None;
    }
    // The runs that count (see [`RunRecord::score`]) by row (in method order) and env.
    type Row = (usize, String);
    let mut cells: std::collections::BTreeMap<(Row, (usize, &str)), Vec<&RunRecord>> =
        std::collections::BTreeMap::new();
    for r in runs.iter().filter(|r| r.score().is_some()) {
        let row = (method_rank(&r.method), r.label());
        cells
            .entry((row, (env_rank(&r.env), r.env.as_str())))
            .or_default()
            .push(r);
    }
    let mut envs: Vec<(usize, &str)> = cells.keys().map(|(_, e)| *e).collect();
    envs.sort_unstable();
    envs.dedup();
    let mut rows: Vec<&Row> = cells.keys().map(|(row, _)| row).collect();
    rows.dedup();
    let fullest = cells.values().map(Vec::len).max().unwrap_or(0);
    let mut md = String::from(
        "## Every row over all its runs\n\nPer row and env, the mean normalized score over \
         all the row's runs there (every k and seed; a rejected fit counts 0), the lowest run in \
         brackets:\n\n",
    );
    let names: Vec<&str> = envs.iter().map(|(_, e)| *e).collect();
    let _ = writeln!(md, "| row | {} |", names.join(" | "));
    let _ = writeln!(md, "|---|{}", "---|".repeat(envs.len()));
    for row in rows {
        let shown: Vec<String> = envs
            .iter()
            .map(|env| {
                let Some(these) = cells.get(&(row.clone(), *env)) else {
                    return "–".into();
                };
                let scores: Vec<f64> = these.iter().filter_map(|r| r.score()).collect();
                let mean = scores.iter().sum::<f64>() / scores.len() as f64;
                let low = scores.iter().copied().fold(f64::INFINITY, f64::min);
                let mut notes = Vec::new();
                if these.len() < fullest {
                    notes.push(format!("{} of {fullest} runs", these.len()));
                }
                let rejected = these
                    .iter()
                    .filter(|r| matches!(r.outcome, RunOutcome::FitRejected(_)))
                    .count();
                if rejected > 0 {
                    notes.push(format!("{rejected} fit rejected"));
                }
                let notes = if notes.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", notes.join("; "))
                };
                format!("{mean:.2} [{low:.2}]{notes}")
            })
            .collect();
        let _ = writeln!(md, "| {} | {} |", row.1, shown.join(" | "));
    }
    md.push('\n');
    Some(md)
}

/// The score every llpm run must reach (issue 13's bar, above the paper's 0.85).
const BAR: f64 = 0.9;

/// The seeds of the env's cells when every cell has the same ones, so the table names them
/// once.
fn common_seeds(here: &[&Group<'_>]) -> Option<Vec<String>> {
    let seeds = |g: &Group<'_>| -> Vec<String> {
        let mut s: Vec<u64> = g.runs.iter().map(|r| r.seed).collect();
        s.sort_unstable();
        s.iter().map(u64::to_string).collect()
    };
    let first = seeds(here.first()?);
    here.iter().all(|g| seeds(g) == first).then_some(first)
}

/// Whether llpm's own runs meet the bar: no fit rejected, every run at [`BAR`] or above;
/// where not, how many fall short and the lowest (k, seed). None without llpm runs.
fn bar_sentence(env: &str, llpm: &[&RunRecord]) -> Option<String> {
    if llpm.is_empty() {
        return None;
    }
    let rejected = llpm
        .iter()
        .filter(|r| matches!(r.outcome, RunOutcome::FitRejected(_)))
        .count();
    let failed = llpm.iter().filter(|r| r.score().is_none()).count();
    let below: Vec<(f64, &&RunRecord)> = llpm
        .iter()
        .filter_map(|r| r.score().map(|s| (s, r)))
        .filter(|(s, _)| *s < BAR)
        .collect();
    let mut text = if below.is_empty() && failed == 0 {
        format!(
            "{env}: llpm meets the bar: every one of its {} runs scores ≥ {BAR}, no fit rejected",
            llpm.len()
        )
    } else {
        let mut parts = vec![format!(
            "{env}: **llpm misses the bar** (every run ≥ {BAR}, no fit rejected): runs below {BAR}: {} of {}",
            below.len(),
            llpm.len()
        )];
        if let Some((score, r)) = below.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
            parts.push(format!(
                "the lowest {score:.4} (k = {}, seed {})",
                r.trajectories, r.seed
            ));
        }
        if rejected > 0 {
            parts.push(format!("{rejected} fit rejected"));
        }
        if failed > 0 {
            parts.push(format!("{failed} failed for another reason"));
        }
        parts.join(", ")
    };
    text.push('.');
    Some(text)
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

    fn run(k: usize, seed: u64, outcome: RunOutcome) -> RunRecord {
        RunRecord {
            dir: format!("runs/car/llpm/k{k}/seed{seed}").into(),
            env: "car".into(),
            method: "llpm".into(),
            variant: None,
            trajectories: k,
            seed,
            outcome,
            fit_flagged: false,
            curve: Vec::new(),
        }
    }

    fn finished(score: f64) -> RunOutcome {
        RunOutcome::Finished {
            normalized_score: score,
            task_return: 0.0,
            episode_length: 0.0,
            env_steps: 0,
            train_seconds: 0.0,
            wall_seconds: None,
            driving: None,
        }
    }

    #[test]
    fn the_wall_time_sums_the_runs_that_record_it_per_env() {
        let timed = |env: &str, w: Option<f64>| {
            let mut r = run(2, 100, finished(0.9));
            r.env = env.into();
            if let RunOutcome::Finished { wall_seconds, .. } = &mut r.outcome {
                *wall_seconds = w;
            }
            r
        };
        assert_eq!(wall_sentence(&[timed("car", None)]), None);
        let runs = [
            timed("car", Some(1800.0)),
            timed("car", Some(1800.0)),
            timed("hopper-standing", Some(5400.0)),
            timed("car", None),
            run(2, 101, RunOutcome::Failed("x".into())),
        ];
        let text = wall_sentence(&runs).unwrap();
        assert!(
            text.contains("the 3 finished runs that record it took 2.50 h")
                && text.contains("car 1.00 h, hopper-standing 1.50 h")
                && text.contains("1 finished runs record no wall time"),
            "{text}"
        );
    }

    #[test]
    fn the_bar_sentence_names_the_runs_below_it_and_the_rejected_fits() {
        let good = [run(2, 100, finished(0.95)), run(10, 101, finished(0.9))];
        let refs: Vec<&RunRecord> = good.iter().collect();
        let text = bar_sentence("car", &refs).unwrap();
        assert!(
            text.contains("meets the bar") && text.contains("2 runs"),
            "{text}"
        );
        let bad = [
            run(2, 100, finished(0.95)),
            run(5, 103, finished(0.72)),
            run(10, 101, finished(0.88)),
            run(18, 104, RunOutcome::FitRejected("degenerate".into())),
        ];
        let refs: Vec<&RunRecord> = bad.iter().collect();
        let text = bar_sentence("car", &refs).unwrap();
        // The rejected fit counts as 0: the lowest, and one of the three below.
        assert!(text.contains("misses the bar"), "{text}");
        assert!(text.contains("runs below 0.9: 3 of 4"), "{text}");
        assert!(text.contains("lowest 0.0000 (k = 18, seed 104)"), "{text}");
        assert!(text.contains("1 fit rejected"), "{text}");
        assert_eq!(bar_sentence("car", &[]), None);
    }

    #[test]
    fn only_each_columns_best_learner_is_in_bold() {
        let of = |method: &str, k: usize, scores: [f64; 2]| {
            scores.map(|x| {
                let mut r = run(k, 100, finished(x));
                r.method = method.into();
                r
            })
        };
        let runs: Vec<RunRecord> = [
            of("llpm", 2, [0.9, 0.8]),
            of("gaifo", 2, [0.5, 0.6]),
            of("true-reward", 2, [1.0, 1.0]),
            of("llpm", 5, [0.7, 0.7]),
            of("gaifo", 5, [0.8, 0.8]),
        ]
        .into_iter()
        .flatten()
        .collect();
        let md = report_md(Path::new("runs"), &runs, &[]);
        let row = |label: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {label} |")))
                .unwrap_or_else(|| panic!("no row {label}: {md}"))
                .to_string()
        };
        assert!(
            row("llpm").contains("| **0.85 ± 0.07** | 0.70 ± 0.00 |"),
            "{md}"
        );
        assert!(
            row("gaifo").contains("| 0.55 ± 0.07 | **0.80 ± 0.00** |"),
            "{md}"
        );
        // The oracle is not a contender: its 1.00 is not bold, and it does not unbold llpm.
        assert!(row("true-reward").contains("| 1.00 ± 0.00 |"), "{md}");
    }

    #[test]
    fn the_rows_table_averages_every_run_of_a_row_per_env() {
        let mut runs = vec![
            run(2, 100, finished(0.9)),
            run(5, 101, finished(0.7)),
            run(2, 100, finished(0.4)),
            run(5, 101, RunOutcome::FitRejected("degenerate".into())),
            run(2, 100, finished(0.5)),
        ];
        runs[2].variant = Some("no-settle".into());
        runs[3].variant = Some("no-settle".into());
        runs[4].env = "hopper-standing".into();
        let md = rows_over_envs(&runs).unwrap();
        assert!(md.contains("| row | car | hopper-standing |"), "{md}");
        assert!(
            md.contains("| llpm | 0.80 [0.70] | 0.50 [0.50] (1 of 2 runs) |"),
            "{md}"
        );
        assert!(
            md.contains("| llpm+no-settle | 0.20 [0.00] (1 fit rejected) | – |"),
            "{md}"
        );
        // Without variants the per-env tables say it all.
        assert_eq!(rows_over_envs(&runs[..2]), None);
    }

    #[test]
    fn seeds_are_named_once_when_every_cell_has_the_same() {
        let a = [run(2, 101, finished(1.0)), run(2, 100, finished(1.0))];
        let b = [run(5, 100, finished(1.0)), run(5, 101, finished(1.0))];
        let c = [run(10, 100, finished(1.0))];
        fn group(runs: &[RunRecord]) -> Group<'_> {
            Group {
                env: "car".into(),
                label: "llpm".into(),
                trajectories: runs[0].trajectories,
                runs: runs.iter().collect(),
            }
        }
        let (ga, gb, gc) = (group(&a), group(&b), group(&c));
        assert_eq!(
            common_seeds(&[&ga, &gb]),
            Some(vec!["100".to_string(), "101".to_string()])
        );
        assert_eq!(common_seeds(&[&ga, &gb, &gc]), None);
    }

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
    fn steps_print_plainly() {
        assert_eq!(format_steps(24_576.0), "24.6k");
        assert_eq!(format_steps(1_250_000.0), "1.25M");
        assert_eq!(format_steps(512.0), "512");
    }
}
