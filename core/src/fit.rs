//! `llpm fit`: fit a proxy model to expert observations and report the landscape.
#![cfg(feature = "train")]

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use llpm_nn::TensorFile;
use llpm_proxy::{FitReport, ProxyReward, RewardModel, RewardTransform};
use llpm_sim::{AnyEnv, Env};

use crate::config::{load_run_config, method_value_parser, Method};
use crate::files::write_atomic;
use crate::plots;
use crate::train::build_reward;

/// Fit a proxy model V(s) to expert observations; print a report and save it.
///
/// The file holds the landscape and its reward transform (the `[proxy]` table), in the
/// format `llpm train` ships to actors; `OUT.json` beside it holds the report and `OUT.png`
/// a plot of V over two observation entries with the expert trajectories on it.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Env name (its shipped config is the base unless --config is given).
    #[arg(long, value_name = "ENV", required_unless_present = "config")]
    pub env: Option<String>,
    /// Expert observations: a dataset of `llpm expert` (directory, .npz or .csv), or car logs
    /// of `llpm car` (a .mcap file or a directory of them: the drives become trajectories).
    #[arg(long, value_name = "DIR")]
    pub expert: PathBuf,
    /// Proxy method: llpm, llpm-paper, lyap-risk or quadratic.
    #[arg(long, default_value = "llpm", value_parser = method_value_parser())]
    pub method: Method,
    /// Output file.
    #[arg(long, default_value = "proxy.safetensors")]
    pub out: PathBuf,
    /// Seed of the fit.
    #[arg(long)]
    pub seed: Option<u64>,
    /// TOML run config (its [env] and [proxy] tables are used).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one config key, e.g. `--set proxy.beta1=0.1`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// What `llpm fit` wrote; its `Display` is the printed report.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// The fit.
    pub report: FitReport,
    /// The reward transform saved with the model.
    pub transform: RewardTransform,
    /// The model file, the report (JSON) and the landscape plot, if one was drawn.
    pub files: (PathBuf, PathBuf, Option<PathBuf>),
}

/// Runs `llpm fit`.
///
/// # Errors
/// A bad config or dataset, a method that fits no proxy, a failed fit, or a file that cannot
/// be written.
pub fn run(args: &FitArgs) -> Result<FitOutcome> {
    anyhow::ensure!(
        args.method.proxy_method().is_some(),
        "--method {} fits no proxy model (use llpm, llpm-paper, lyap-risk or quadratic)",
        args.method.as_str()
    );
    let mut sets = vec![format!("train.method={}", args.method.as_str())];
    if let Some(s) = args.seed {
        sets.push(format!("seed={s}"));
    }
    sets.extend(args.sets.iter().cloned());
    let config = load_run_config(args.env.as_deref(), args.config.as_deref(), &sets)?;
    let env = AnyEnv::from_config(&config.env).context("building the env")?;
    let spec = env.spec();
    let data = crate::expert::read_expert(&args.expert, spec)?;
    let built = build_reward(&config, spec, &data)?;
    let (reward, report) = (
        built.reward,
        built.fit.context("a proxy method reports its fit")?,
    );
    let RewardModel::Proxy(ProxyReward { transform, .. }) = &reward else {
        anyhow::bail!("--method {} built no proxy model", args.method.as_str());
    };
    let transform = *transform;
    let mut file = TensorFile::new();
    reward.write_to(&mut file)?;
    file.set_metadata("llpm.env", &spec.name);
    file.save(&args.out)
        .with_context(|| format!("writing {:?}", args.out))?;
    let mut png = None;
    if let RewardModel::Proxy(p) = &reward {
        let path = args.out.with_extension("png");
        match plots::landscape_of_env(&p.model, &data, spec, &path) {
            Ok(()) => png = Some(path),
            Err(err) => tracing::warn!("no landscape plot: {err:#}"),
        }
    }
    let json_path = args.out.with_extension("json");
    let json = serde_json::to_string_pretty(&report)?;
    write_atomic(&json_path, |w| Ok(writeln!(w, "{json}")?))?;
    Ok(FitOutcome {
        report,
        transform,
        files: (args.out.clone(), json_path, png),
    })
}

impl std::fmt::Display for FitOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, t) = (&self.report, &self.transform);
        writeln!(
            f,
            "{} fit on {} transitions ({:.1}% settled), {} updates, c = {:.4}, scale = {:.4}",
            r.method,
            r.transitions,
            r.settled_fraction * 100.0,
            r.updates,
            r.c,
            r.scale
        )?;
        let l = &r.final_loss;
        writeln!(
            f,
            "  loss {:.6} = goal {:.6} + positivity {:.6} + rate {:.6} + anchor {:.6}",
            l.total, l.goal, l.positivity, l.rate, l.anchor
        )?;
        writeln!(
            f,
            "  V(s*) = {:.4}; V on expert states in [{:.4}, {:.4}], median trajectory peak {:.4}; V decreases on {:.1}% of moving expert transitions",
        r.v_goal,
        r.v_min,
        r.v_max,
        r.v_peak_median,
        r.descending_fraction * 100.0
        )?;
        if let Some(reason) = &r.degenerate {
            writeln!(
                f,
                "  warning: {reason} (kept: the gate flags it, and a training trains on it)"
            )?;
        }
        writeln!(
            f,
            "  reward in [{:.4}, {:.4}]",
            t.min_reward(),
            t.max_reward()
        )?;
        if let Some(png) = &self.files.2 {
            writeln!(f, "landscape: {png:?}")?;
        }
        write!(f, "wrote {:?} and {:?}", self.files.0, self.files.1)
    }
}
