//! `llpm expert`: run the built-in expert and write a state-only dataset plus a summary.
//!
//! `DIR/observations.npz` (or `.csv`) holds `K` trajectories of `length + 1` observations
//! each (the reset observation, then one per step, the last being the terminal or truncated
//! one); `DIR/summary.json` says how they scored and how they were made. Both are written
//! atomically (temp file beside the target, then rename).
#![cfg(feature = "train")]

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use llpm_proxy::{DatasetFormat, ExpertDataset};
use llpm_sim::{AnyEnv, Env, EnvConfig};
use serde::Serialize;

use crate::config::EnvArgs;
use crate::episodes::{
    run_episode_range, Episode, EpisodeSummary, PolicyKind, RANDOM_POLICY_STREAM,
};
use crate::files::write_atomic;
use crate::progress;

/// Run the built-in expert for K episodes and write its observations (NPZ or CSV) and a
/// summary.json.
#[derive(Debug, Args)]
pub struct ExpertArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Number of trajectories (episodes) K.
    #[arg(long, short = 'k', value_name = "K")]
    trajectories: usize,
    /// Run seed S: trajectory k resets its env with derive_seed(S, 1, k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Observation file format: npz (observations.npz) or csv (observations.csv).
    #[arg(long, value_enum, default_value_t = Format::Npz)]
    format: Format,
    /// Keep the first K episodes even where the expert failed (by default failed episodes
    /// are skipped and later ones run instead).
    #[arg(long)]
    keep_failures: bool,
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// `numpy.load`-able archive: `observations` f32 `[N, obs_dim]`, `traj_lengths` i64 `[K]`.
    Npz,
    /// A `traj` column, then one column per observation name.
    Csv,
}

/// The contents of `summary.json`.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    env: String,
    env_config: &'a EnvConfig,
    seed: u64,
    seed_scheme: String,
    trajectories: usize,
    /// Episodes run but not kept because the expert failed in them.
    skipped_failures: usize,
    file: &'a str,
    obs_names: &'a [String],
    dt_s: f64,
    states: usize,
    #[serde(flatten)]
    scores: EpisodeSummary,
    obs_mean_abs: serde_json::Map<String, serde_json::Value>,
}

/// Runs the built-in expert until it has `k` successful episodes (episode `j` seeded from
/// `seed` as `llpm eval` seeds it; failed episodes are skipped, at most `4k` are tried) and
/// returns their observations (the reset state, then one per step) as a dataset, with the
/// kept episodes and the number skipped. A demonstration of stabilisation is one where the
/// expert stabilised; `keep_failures` keeps the first `k` episodes whatever their outcome.
pub fn demonstrations(
    env: &AnyEnv,
    seed: u64,
    k: usize,
    keep_failures: bool,
    on_done: impl Fn() + Sync,
) -> Result<(ExpertDataset, Vec<Episode>, usize)> {
    let meaning = env.spec().termination;
    let (mut kept, mut tried) = (Vec::with_capacity(k), 0);
    while kept.len() < k {
        if tried >= 4 * k {
            bail!(
                "the {} expert succeeded in only {} of {tried} episodes; {k} successful \
                 trajectories were asked for",
                env.spec().name,
                kept.len()
            );
        }
        let batch = (k - kept.len()).max(1);
        let range = tried..tried + batch;
        tried += batch;
        let episodes =
            run_episode_range(env, PolicyKind::Expert.into(), seed, range, true, &on_done)?;
        kept.extend(
            episodes
                .into_iter()
                .filter(|e| keep_failures || e.succeeded(meaning)),
        );
    }
    kept.truncate(k);
    let lengths: Vec<usize> = kept.iter().map(|e| e.length + 1).collect();
    let observations: Vec<f32> = kept
        .iter()
        .flat_map(|e| e.observations.iter().copied())
        .collect();
    let data = ExpertDataset::new(observations, env.spec().obs_dim(), lengths)
        .context("assembling the expert dataset")?;
    Ok((data, kept, tried - k))
}

/// What `llpm expert` wrote; its `Display` is the one-line report.
#[derive(Debug, Clone)]
pub struct ExpertOutcome {
    /// Env name.
    pub env: String,
    /// Trajectories written.
    pub trajectories: usize,
    /// Observations written.
    pub states: usize,
    /// The observation file.
    pub path: PathBuf,
    /// How the kept episodes scored.
    pub scores: EpisodeSummary,
}

impl std::fmt::Display for ExpertOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.scores;
        write!(
            f,
            "{} expert: {} trajectories, {} states -> {:?}; return {:.4} ± {:.4}, length {:.1} ± {:.1}, \
             {} terminated ({}), {} successes",
            self.env,
            self.trajectories,
            self.states,
            self.path,
            s.task_return.mean,
            s.task_return.std,
            s.length.mean,
            s.length.std,
            s.terminated,
            s.termination_meaning,
            s.successes,
        )
    }
}

/// Runs `llpm expert`: the dataset and `summary.json` into `args.out`.
///
/// # Errors
/// A bad env config, an expert that fails too often, or a file that cannot be written.
pub fn run(args: &ExpertArgs) -> Result<ExpertOutcome> {
    if args.trajectories == 0 {
        bail!("--trajectories must be at least 1");
    }
    let (file, env) = args.env.build()?;
    let spec = env.spec().clone();
    let bar = progress::bar(args.trajectories as u64, "expert");
    let (data, episodes, skipped) = demonstrations(
        &env,
        args.seed,
        args.trajectories,
        args.keep_failures,
        || bar.inc(1),
    )?;
    bar.finish_and_clear();

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output directory {:?}", args.out))?;
    let (name, format) = match args.format {
        Format::Npz => ("observations.npz", DatasetFormat::Npz),
        Format::Csv => ("observations.csv", DatasetFormat::Csv),
    };
    let obs_path = args.out.join(name);
    data.write(&obs_path, format, &spec.obs_names)
        .with_context(|| format!("writing {obs_path:?}"))?;

    let summary = Summary {
        env: spec.name.clone(),
        env_config: &file.env,
        seed: args.seed,
        seed_scheme: format!(
            "episode j resets its env with derive_seed(seed, {}, j); the kept trajectories are \
             the first successful episodes in order (random policies use stream \
             {RANDOM_POLICY_STREAM})",
            llpm_sim::ENV_STREAM
        ),
        trajectories: args.trajectories,
        skipped_failures: skipped,
        file: name,
        obs_names: &spec.obs_names,
        dt_s: spec.dt_s,
        states: data.num_states(),
        scores: EpisodeSummary::of(&spec, &episodes),
        obs_mean_abs: mean_abs(&data, &spec.obs_names),
    };
    let summary_path = args.out.join("summary.json");
    write_atomic(&summary_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        writeln!(w)?;
        Ok(())
    })?;
    Ok(ExpertOutcome {
        env: spec.name.clone(),
        trajectories: args.trajectories,
        states: data.num_states(),
        path: obs_path,
        scores: summary.scores,
    })
}

/// Reads expert observations for `env`: a dataset of `llpm expert` (a directory, `.npz` or
/// `.csv`), or a car's MCAP log (`.mcap`, written by `llpm car`), whose drives (the runs of
/// cycles a policy drove, each ending at the state its last command led to) become the
/// trajectories. The observation size is checked against the env's.
///
/// # Errors
/// An unreadable or malformed file, a car log for an env that is not the car, or a log without
/// a drive of at least two states; the message names the file.
pub fn read_expert(path: &Path, spec: &llpm_sim::EnvSpec) -> Result<ExpertDataset> {
    let logs = car_logs_at(path)?;
    let data = if logs.is_empty() {
        ExpertDataset::read(path).with_context(|| {
            format!("reading expert data {path:?} (a dataset of `llpm expert`, or car logs: .mcap)")
        })?
    } else {
        if spec.obs_names != llpm_deploy::log::OBS_NAMES {
            bail!(
                "{}: a car log holds the car's observations {:?}; the env {} observes {:?}",
                path.display(),
                llpm_deploy::log::OBS_NAMES,
                spec.name,
                spec.obs_names
            );
        }
        let (mut observations, mut lengths) = (Vec::new(), Vec::new());
        for file in &logs {
            let log = llpm_deploy::read_log::read_car_log(file)?;
            if log.truncated {
                tracing::warn!(
                    "{}: the log ends before its footer (the car was stopped hard); reading its {} whole cycles",
                    file.display(),
                    log.cycles.len()
                );
            }
            let drives = log.drives();
            if drives.is_empty() {
                bail!(
                    "{}: {} cycles but no drive of two states or more (every cycle was stopped)",
                    file.display(),
                    log.cycles.len()
                );
            }
            lengths.extend(drives.iter().map(|d| d.len()));
            observations.extend(
                drives
                    .iter()
                    .flat_map(|d| d.iter())
                    .flat_map(|c| c.features.map(|f| f as f32)),
            );
        }
        ExpertDataset::new(observations, 4, lengths)
            .with_context(|| format!("reading the drives of {}", path.display()))?
    };
    data.expect_obs_dim(spec.obs_dim(), path)?;
    Ok(data)
}

/// The car logs `path` names: itself if it is a `.mcap` file, or a directory's `.mcap` files
/// (in name order) when it holds no `observations.npz` / `.csv`; empty otherwise.
fn car_logs_at(path: &Path) -> Result<Vec<PathBuf>> {
    let is_mcap = |p: &Path| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    };
    if !path.is_dir() {
        return Ok(if is_mcap(path) {
            vec![path.to_path_buf()]
        } else {
            Vec::new()
        });
    }
    if path.join("observations.npz").exists() || path.join("observations.csv").exists() {
        return Ok(Vec::new());
    }
    let mut logs = Vec::new();
    for entry in std::fs::read_dir(path).with_context(|| format!("listing {}", path.display()))? {
        let file = entry
            .with_context(|| format!("listing {}", path.display()))?
            .path();
        if file.is_file() && is_mcap(&file) {
            logs.push(file);
        }
    }
    logs.sort();
    Ok(logs)
}

/// Mean absolute value of each observation entry over all states (e.g. the car's mean
/// `|lateral_error|` and `|heading_error|`), keyed by name in spec order.
fn mean_abs(data: &ExpertDataset, names: &[String]) -> serde_json::Map<String, serde_json::Value> {
    let d = data.obs_dim();
    let mut sums = vec![0.0f64; d];
    for row in data.observations().chunks(d) {
        for (s, &v) in sums.iter_mut().zip(row) {
            *s += f64::from(v).abs();
        }
    }
    let n = data.num_states() as f64;
    names
        .iter()
        .zip(sums)
        .map(|(name, s)| (name.clone(), serde_json::Value::from(s / n)))
        .collect()
}
