//! The report's statistics over seeds: each (env, k, row)'s mean score with a 95% bootstrap
//! confidence interval, and llpm's paired comparison with every other row of the same env
//! and k — the difference of scores seed by seed (the same seed draws the same
//! demonstrations), its mean and 95% bootstrap interval, and the verdict it supports.
//!
//! The bootstrap: [`RESAMPLES`] resamples of the seeds with replacement, drawn from a
//! `ChaCha8Rng` seeded with [`BOOTSTRAP_SEED`] (every interval starts the generator afresh, so
//! an interval does not depend on what else the report holds), each resample's mean summed in
//! resample order; the interval is the 2.5% and 97.5% percentiles of the resample means
//! (linear interpolation between order statistics). "Beats" means the paired interval lies
//! above 0, "loses to" below it, "tie" that it holds 0; one seed supports no verdict.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::aggregate::{first_seen, groups, Group, RunRecord};

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 10_000;
/// The seed every interval's resampling starts from.
pub const BOOTSTRAP_SEED: u64 = 0x6c6c_706d_6273;
/// The interval's coverage.
pub const LEVEL: f64 = 0.95;
/// The row the paired comparisons are llpm's against.
pub const BASE_ROW: &str = "llpm";

/// A mean and its bootstrap interval over `n` values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The mean of the values.
    pub mean: f64,
    /// The lower end (the 2.5% percentile of the resample means).
    pub lo: f64,
    /// The upper end (the 97.5% percentile).
    pub hi: f64,
    /// How many values.
    pub n: usize,
}

/// The mean of `values` with its [`LEVEL`] percentile bootstrap interval from `resamples`
/// resamples seeded with `seed`; `None` for no values. One value gives the point itself.
pub fn bootstrap_mean(values: &[f64], resamples: usize, seed: u64) -> Option<Interval> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples.max(1))
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = (1.0 - LEVEL) / 2.0;
    Some(Interval {
        mean,
        lo: percentile(&means, alpha),
        hi: percentile(&means, 1.0 - alpha),
        n,
    })
}

/// The `p` quantile of sorted `x`, interpolating linearly between the order statistics at
/// `(len − 1)·p` (R's and numpy's default).
fn percentile(x: &[f64], p: f64) -> f64 {
    let h = (x.len() - 1) as f64 * p;
    let (i, frac) = (h.floor() as usize, h - h.floor());
    match x.get(i + 1) {
        Some(&next) => x[i] + frac * (next - x[i]),
        None => x[i],
    }
}

/// What a paired interval says of llpm against another row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The interval of llpm's score minus the other's lies above 0.
    Beats,
    /// It lies below 0.
    Loses,
    /// It holds 0.
    Tie,
    /// Fewer than two paired seeds: no interval to judge by.
    TooFew,
}

impl Verdict {
    /// Of an interval of differences.
    pub fn of(diff: &Interval) -> Self {
        if diff.n < 2 {
            Verdict::TooFew
        } else if diff.lo > 0.0 {
            Verdict::Beats
        } else if diff.hi < 0.0 {
            Verdict::Loses
        } else {
            Verdict::Tie
        }
    }

    /// `beats`, `loses to`, `tie` or `too few seeds`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Beats => "beats",
            Verdict::Loses => "loses to",
            Verdict::Tie => "tie",
            Verdict::TooFew => "too few seeds",
        }
    }
}

/// A row's score in one (env, k): its interval over the seeds that count
/// ([`RunRecord::score`]: a rejected fit counts 0, another failure not at all).
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreStat {
    /// Env.
    pub env: String,
    /// Expert trajectories.
    pub trajectories: usize,
    /// The row (`method[+variant]`).
    pub row: String,
    /// Mean and interval.
    pub interval: Interval,
    /// Runs whose fit was rejected (counted 0).
    pub fit_rejected: usize,
    /// Runs that trained on a fit the degeneracy check flagged (`proxy.gate = "flag"`, or
    /// llpm-paper's own rule).
    pub fit_flagged: usize,
}

/// llpm against one other row in one (env, k), paired by seed.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedStat {
    /// Env.
    pub env: String,
    /// Expert trajectories.
    pub trajectories: usize,
    /// The other row.
    pub other: String,
    /// The seeds both rows have a counting score for.
    pub seeds: Vec<u64>,
    /// Mean and interval of llpm's score minus the other's.
    pub diff: Interval,
    /// What the interval says.
    pub verdict: Verdict,
}

/// Every (env, k, row)'s [`ScoreStat`], in the report's order.
pub fn score_stats(runs: &[RunRecord]) -> Vec<ScoreStat> {
    groups(runs)
        .iter()
        .filter_map(|g| {
            let scores: Vec<f64> = g.runs.iter().filter_map(|r| r.score()).collect();
            Some(ScoreStat {
                env: g.env.clone(),
                trajectories: g.trajectories,
                row: g.label.clone(),
                interval: bootstrap_mean(&scores, RESAMPLES, BOOTSTRAP_SEED)?,
                fit_rejected: g.fit_rejected(),
                fit_flagged: g.fit_flagged(),
            })
        })
        .collect()
}

/// The scores of `g` by seed, for the seeds with a counting score.
fn by_seed(g: &Group<'_>) -> Vec<(u64, f64)> {
    g.runs
        .iter()
        .filter_map(|r| r.score().map(|s| (r.seed, s)))
        .collect()
}

/// llpm's [`PairedStat`] against every other row of each (env, k) where both have runs, in
/// the report's order; empty without llpm runs.
pub fn paired_stats(runs: &[RunRecord]) -> Vec<PairedStat> {
    let all = groups(runs);
    let mut out = Vec::new();
    for base in all.iter().filter(|g| g.label == BASE_ROW) {
        let mine = by_seed(base);
        for other in all.iter().filter(|g| {
            g.env == base.env && g.trajectories == base.trajectories && g.label != BASE_ROW
        }) {
            let theirs = by_seed(other);
            let (seeds, diffs): (Vec<u64>, Vec<f64>) = mine
                .iter()
                .filter_map(|&(seed, a)| {
                    let &(_, b) = theirs.iter().find(|(s, _)| *s == seed)?;
                    Some((seed, a - b))
                })
                .unzip();
            let Some(diff) = bootstrap_mean(&diffs, RESAMPLES, BOOTSTRAP_SEED) else {
                continue;
            };
            out.push(PairedStat {
                env: base.env.clone(),
                trajectories: base.trajectories,
                other: other.label.clone(),
                seeds,
                verdict: Verdict::of(&diff),
                diff,
            });
        }
    }
    out
}

/// `0.97 [0.93, 1.00]`.
pub fn fmt_interval(i: &Interval) -> String {
    format!("{:.2} [{:.2}, {:.2}]", i.mean, i.lo, i.hi)
}

/// `+0.12 [+0.05, +0.20]`.
pub fn fmt_difference(i: &Interval) -> String {
    format!("{:+.2} [{:+.2}, {:+.2}]", i.mean, i.lo, i.hi)
}

/// The section of `report.md` with the intervals and the paired comparisons, per env: a
/// table of rows × k (mean [lo, hi], with rejected and flagged fits counted) and one of
/// llpm's verdicts against each other row. Empty without runs that count.
pub fn stats_md(runs: &[RunRecord]) -> String {
    use std::fmt::Write as _;
    let scores = score_stats(runs);
    if scores.is_empty() {
        return String::new();
    }
    let paired = paired_stats(runs);
    let mut md = format!(
        "\n## Confidence intervals and paired comparisons\n\nMean normalized score over seeds with its {:.0}% bootstrap confidence interval \
         ({RESAMPLES} resamples of the seeds, percentile interval; a rejected fit counts 0). \
         llpm against each other row: the mean of llpm's score minus the row's over the seeds \
         both have (the same seed draws the same demonstrations) with its {:.0}% bootstrap \
         interval; **beats** / **loses to** where the interval excludes 0, tie where it holds \
         0, no verdict from one seed. `stats.csv` has every figure.\n",
        100.0 * LEVEL,
        100.0 * LEVEL
    );
    for env in first_seen(scores.iter().map(|s| s.env.as_str())) {
        let here: Vec<&ScoreStat> = scores.iter().filter(|s| s.env == env).collect();
        let mut ks: Vec<usize> = here.iter().map(|s| s.trajectories).collect();
        ks.sort_unstable();
        ks.dedup();
        let rows = first_seen(here.iter().map(|s| s.row.as_str()));
        let cols: Vec<String> = ks.iter().map(|k| format!("k = {k}")).collect();
        let _ = writeln!(md, "\n### {env}\n");
        let _ = writeln!(md, "| row | {} |", cols.join(" | "));
        let _ = writeln!(md, "|---|{}", "---|".repeat(ks.len()));
        for row in &rows {
            let cells: Vec<String> = ks
                .iter()
                .map(|&k| {
                    let Some(s) = here.iter().find(|s| s.row == *row && s.trajectories == k) else {
                        return "–".into();
                    };
                    let mut notes = vec![format!("n = {}", s.interval.n)];
                    if s.fit_rejected > 0 {
                        notes.push(format!("{} fit rejected", s.fit_rejected));
                    }
                    if s.fit_flagged > 0 {
                        notes.push(format!("{} fit flagged", s.fit_flagged));
                    }
                    format!("{} ({})", fmt_interval(&s.interval), notes.join("; "))
                })
                .collect();
            let _ = writeln!(md, "| {row} | {} |", cells.join(" | "));
        }
        let mine: Vec<&PairedStat> = paired.iter().filter(|p| p.env == env).collect();
        if mine.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "\nllpm against each row (llpm − row, paired by seed):\n"
        );
        let _ = writeln!(md, "| llpm vs | {} |", cols.join(" | "));
        let _ = writeln!(md, "|---|{}", "---|".repeat(ks.len()));
        for row in rows.iter().filter(|r| **r != BASE_ROW) {
            let cells: Vec<String> = ks
                .iter()
                .map(|&k| {
                    let Some(p) = mine.iter().find(|p| p.other == *row && p.trajectories == k)
                    else {
                        return "–".into();
                    };
                    let verdict = match p.verdict {
                        Verdict::Beats | Verdict::Loses => format!("**{}**", p.verdict.as_str()),
                        v => v.as_str().to_string(),
                    };
                    format!("{verdict} {}", fmt_difference(&p.diff))
                })
                .collect();
            let _ = writeln!(md, "| {row} | {} |", cells.join(" | "));
        }
    }
    md
}

/// `stats.csv`: a header, then a `score` row per (env, k, row) and a `paired` row per (env,
/// k, other row) of llpm's comparisons.
pub fn stats_csv(runs: &[RunRecord]) -> String {
    let mut out = String::from(
        "kind,env,trajectories,row,against,n,mean,lo,hi,verdict,fit_rejected,fit_flagged,seeds\n",
    );
    for s in score_stats(runs) {
        let i = s.interval;
        out.push_str(&format!(
            "score,{},{},{},,{},{},{},{},,{},{},\n",
            s.env, s.trajectories, s.row, i.n, i.mean, i.lo, i.hi, s.fit_rejected, s.fit_flagged
        ));
    }
    for p in paired_stats(runs) {
        let i = p.diff;
        let seeds: Vec<String> = p.seeds.iter().map(u64::to_string).collect();
        out.push_str(&format!(
            "paired,{},{},{BASE_ROW},{},{},{},{},{},{},,,{}\n",
            p.env,
            p.trajectories,
            p.other,
            i.n,
            i.mean,
            i.lo,
            i.hi,
            p.verdict.as_str(),
            seeds.join(" ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::aggregate::RunOutcome;

    fn run(method: &str, k: usize, seed: u64, score: f64) -> RunRecord {
        RunRecord {
            dir: format!("runs/car/{method}/k{k}/seed{seed}").into(),
            env: "car".into(),
            method: method.into(),
            variant: None,
            trajectories: k,
            seed,
            outcome: RunOutcome::Finished {
                normalized_score: score,
                task_return: 0.0,
                episode_length: 0.0,
                env_steps: 0,
                train_seconds: 0.0,
                wall_seconds: None,
                driving: None,
            },
            fit_flagged: false,
            curve: Vec::new(),
        }
    }

    #[test]
    fn a_constant_difference_has_a_point_interval_and_beats() {
        // llpm 0.9 + s/100, quadratic 0.1 below it on every seed: every resample's mean
        // difference is 0.1 (to rounding), so the interval is the point and excludes 0.
        let mut runs = Vec::new();
        for seed in 0..5 {
            let a = 0.9 + seed as f64 / 100.0;
            runs.push(run("llpm", 2, seed, a));
            runs.push(run("quadratic", 2, seed, a - 0.1));
        }
        let p = paired_stats(&runs);
        assert_eq!(p.len(), 1);
        let d = p[0].diff;
        assert_eq!(d.n, 5);
        for x in [d.mean, d.lo, d.hi] {
            assert!((x - 0.1).abs() < 1e-12, "{d:?}");
        }
        assert_eq!(p[0].verdict, Verdict::Beats);
        assert_eq!(p[0].seeds, [0, 1, 2, 3, 4]);
        // The other way round, it loses.
        let flipped: Vec<RunRecord> = runs
            .iter()
            .cloned()
            .map(|mut r| {
                r.method = if r.method == "llpm" {
                    "quadratic"
                } else {
                    "llpm"
                }
                .into();
                r
            })
            .collect();
        assert_eq!(paired_stats(&flipped)[0].verdict, Verdict::Loses);
        // Equal scores on every seed: the interval is [0, 0], which holds 0.
        let same: Vec<RunRecord> = (0..3)
            .flat_map(|s| [run("llpm", 2, s, 1.0), run("gaifo", 2, s, 1.0)])
            .collect();
        let p = paired_stats(&same);
        assert_eq!((p[0].diff.lo, p[0].diff.hi), (0.0, 0.0));
        assert_eq!(p[0].verdict, Verdict::Tie);
    }

    #[test]
    fn a_mixed_difference_holds_zero_and_is_a_tie() {
        // Differences +0.5, −0.5, +0.5, −0.5: mean 0; the resample means range over
        // [−0.5, 0.5] and their percentiles straddle 0.
        let diffs = [0.5, -0.5, 0.5, -0.5];
        let mut runs = Vec::new();
        for (seed, d) in diffs.iter().enumerate() {
            runs.push(run("llpm", 10, seed as u64, 0.5 + d / 2.0));
            runs.push(run("gaifo", 10, seed as u64, 0.5 - d / 2.0));
        }
        let p = paired_stats(&runs);
        let d = p[0].diff;
        assert!(d.mean.abs() < 1e-12, "{d:?}");
        assert!(
            d.lo < 0.0 && d.hi > 0.0 && d.lo >= -0.5 && d.hi <= 0.5,
            "{d:?}"
        );
        assert_eq!(p[0].verdict, Verdict::Tie);
        // Of 4 values ±0.5 the resample mean is a multiple of 0.25; the bootstrap distribution
        // is Binomial(4, 1/2) over {−0.5, −0.25, 0, 0.25, 0.5} with P(±0.5) = 1/16 each, so
        // the 2.5% and 97.5% percentiles are −0.5 and +0.5 (1/16 > 2.5%).
        assert_eq!((d.lo, d.hi), (-0.5, 0.5));
        // A higher mean is no win by itself: differences +0.6, −0.2, +0.6, −0.2 have mean
        // +0.2, but all four resampled as −0.2 has probability 1/16 > 2.5%, so the interval
        // reaches down to −0.2 and holds 0.
        let mut runs = Vec::new();
        for (seed, d) in [0.6, -0.2, 0.6, -0.2].iter().enumerate() {
            runs.push(run("llpm", 10, seed as u64, 0.5 + d / 2.0));
            runs.push(run("gaifo", 10, seed as u64, 0.5 - d / 2.0));
        }
        let p = paired_stats(&runs);
        assert!(
            (p[0].diff.mean - 0.2).abs() < 1e-12 && p[0].diff.lo < 0.0,
            "{:?}",
            p[0].diff
        );
        assert_eq!(p[0].verdict, Verdict::Tie);
    }

    #[test]
    fn one_seed_gives_its_point_and_no_verdict() {
        let runs = [run("llpm", 2, 7, 0.9), run("gaifo", 2, 7, 0.2)];
        let s = score_stats(&runs);
        assert_eq!(s.len(), 2);
        let i = s[0].interval;
        assert_eq!((i.mean, i.lo, i.hi, i.n), (0.9, 0.9, 0.9, 1));
        let p = paired_stats(&runs);
        assert_eq!(p[0].verdict, Verdict::TooFew);
        assert!((p[0].diff.mean - 0.7).abs() < 1e-12);
        // Seeds are paired by number: a seed only one row has is left out of the difference.
        let runs = [
            run("llpm", 2, 7, 0.9),
            run("gaifo", 2, 7, 0.2),
            run("llpm", 2, 8, 0.5),
            run("gaifo", 2, 9, 0.0),
        ];
        assert_eq!(paired_stats(&runs)[0].seeds, [7]);
    }

    #[test]
    fn intervals_are_deterministic_and_the_percentiles_interpolate() {
        let v = [0.1, 0.7, 0.3, 0.9, 0.4];
        let a = bootstrap_mean(&v, RESAMPLES, BOOTSTRAP_SEED).unwrap();
        assert_eq!(a, bootstrap_mean(&v, RESAMPLES, BOOTSTRAP_SEED).unwrap());
        assert!((a.mean - 0.48).abs() < 1e-12);
        assert!(
            a.lo < a.mean && a.mean < a.hi && a.lo >= 0.1 && a.hi <= 0.9,
            "{a:?}"
        );
        assert_eq!(bootstrap_mean(&[], 10, 0), None);
        assert_eq!(percentile(&[0.0, 1.0, 2.0, 3.0, 4.0], 0.025), 0.1);
        assert_eq!(percentile(&[0.0, 1.0], 1.0), 1.0);
        assert_eq!(percentile(&[3.0], 0.975), 3.0);
    }

    #[test]
    fn the_section_and_csv_carry_intervals_verdicts_and_counts() {
        let mut runs = Vec::new();
        for seed in 0..3 {
            runs.push(run("llpm", 2, seed, 0.95));
            runs.push(run("gaifo", 2, seed, 0.5));
        }
        runs.push(RunRecord {
            outcome: RunOutcome::FitRejected("degenerate".into()),
            ..run("lyap-risk", 2, 0, 0.0)
        });
        runs[1].fit_flagged = true;
        let md = stats_md(&runs);
        assert!(md.contains("| llpm | 0.95 [0.95, 0.95] (n = 3) |"), "{md}");
        assert!(
            md.contains("| gaifo | 0.50 [0.50, 0.50] (n = 3; 1 fit flagged) |"),
            "{md}"
        );
        assert!(
            md.contains("| lyap-risk | 0.00 [0.00, 0.00] (n = 1; 1 fit rejected) |"),
            "{md}"
        );
        assert!(
            md.contains("| gaifo | **beats** +0.45 [+0.45, +0.45] |"),
            "{md}"
        );
        assert!(md.contains("| lyap-risk | too few seeds +0.95"), "{md}");
        let csv = stats_csv(&runs);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + 3 + 2, "{csv}");
        let paired = lines
            .iter()
            .find(|l| l.starts_with("paired,car,2,llpm,gaifo,3,"))
            .unwrap_or_else(|| panic!("{csv}"));
        let fields: Vec<&str> = paired.split(',').collect();
        for x in &fields[6..9] {
            assert!((x.parse::<f64>().unwrap() - 0.45).abs() < 1e-12, "{paired}");
        }
        assert_eq!(&fields[9..], ["beats", "", "", "0 1 2"], "{paired}");
        assert!(
            csv.contains("score,car,2,gaifo,,3,0.5,0.5,0.5,,0,1,"),
            "{csv}"
        );
    }
}
