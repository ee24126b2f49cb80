//! One drive of a policy in the car runtime and what it needs: the env of a config with its
//! `--set`s, the target path's points, the expert's time to the end, the policy's check.

use std::path::Path;

use anyhow::{bail, ensure, Context, Result};
use llpm_deploy::read_log::CarLogData;
use llpm_deploy::VehicleParams;
use llpm_nn::TensorFile;
use llpm_sim::car::{Car, CarConfig, CarParams, DrivingQuality, PathTracker, StanleyExpert};
use llpm_sim::{Env, EnvConfig, EnvName, Expert};

use super::*;

/// `A=B` split at the first `=`.
pub(super) fn split_pair(arg: &str, flag: &str, form: &str) -> Result<(String, String)> {
    match arg.split_once('=') {
        Some((a, b)) if !a.is_empty() && !b.is_empty() => Ok((a.to_owned(), b.to_owned())),
        _ => bail!("{flag} {arg:?}: expected {form}"),
    }
}

/// The `[env]` of the car config with `sets`.
pub(super) fn env_of(config: &Path, sets: &[String]) -> Result<EnvConfig> {
    #[derive(serde::Deserialize)]
    struct File {
        env: EnvConfig,
    }
    let file: File = llpm_core::config::load(Some(config), sets)?;
    ensure!(
        file.env.name == EnvName::Car,
        "{}: [env] name = {:?}, expected \"car\"",
        config.display(),
        file.env.name.as_str()
    );
    file.env.validate().with_context(|| {
        format!(
            "{}: invalid [env] (with the gap and --set)",
            config.display()
        )
    })?;
    Ok(file.env)
}

/// The target path's points.
pub(super) fn target_points(env: &EnvConfig) -> Result<Vec<[f64; 2]>> {
    let tracker = PathTracker::new(&env.car).context("building the target path")?;
    Ok((0..tracker.path().len())
        .map(|i| {
            let (x, y, _) = tracker.path().pose(i);
            [x, y]
        })
        .collect())
}

/// The Stanley expert's mean time to the end (s) on the simulated car of `car` (its delay
/// and biases; no pose noise: the expert reads the simulator) from the resets `seeds`, over
/// the starts where it reached the end; `None` if it never did.
pub(super) fn expert_time_to_end(
    car: &CarConfig,
    seeds: impl Iterator<Item = u64>,
) -> Result<Option<f64>> {
    let mut env = Car::from_config(car).context("building the expert's car")?;
    let mut expert = StanleyExpert::for_env(&env);
    let (mut obs, mut action) = ([0f32; 4], [0f32; 2]);
    let mut times = Vec::new();
    for seed in seeds {
        env.reset(Some(seed), &mut obs);
        loop {
            expert.act(&env, &obs, &mut action);
            let info = env.step(&action, &mut obs)?;
            if info.terminated || info.truncated {
                break;
            }
        }
        if env.at_path_end() {
            times.push(env.steps_taken() as f64 * env.params().dt_s);
        }
    }
    Ok((!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64))
}

/// Refuses a policy whose file says it was trained for other vehicle parameters.
pub(super) fn check_trained_for(
    file: &TensorFile,
    name: &str,
    params: &VehicleParams,
) -> Result<()> {
    let Some(text) = file.metadata("llpm.env_config") else {
        return Ok(());
    };
    let trained: EnvConfig = serde_json::from_str(text)
        .with_context(|| format!("{name}: metadata llpm.env_config is not an env config"))?;
    ensure!(
        trained.name == EnvName::Car,
        "{name}: a policy for {:?}, not for the car",
        trained.name.as_str()
    );
    let theirs = VehicleParams::of(&CarParams::from_config(&trained.car));
    ensure!(
        &theirs == params,
        "{name}: trained for the vehicle {theirs:?}, the drives have {params:?}"
    );
    Ok(())
}

/// A drive's figures from its log: from the first period a policy drove to the end of the path
/// (or of the log); the time to the end against `reference` (the expert's, s).
pub(super) fn drive_of(
    method: &str,
    source: &str,
    path: &str,
    log: &CarLogData,
    car: &CarConfig,
    reference: Option<f64>,
) -> Drive {
    let params = CarParams::from_config(car);
    let cycles = &log.cycles;
    let first = cycles.iter().position(|c| c.stopped.is_none());
    let end = cycles
        .iter()
        .position(|c| c.stopped.as_deref() == Some("path_end"));
    let span = match (first, end) {
        (Some(a), Some(b)) if b >= a => &cycles[a..=b],
        (Some(a), _) => &cycles[a..],
        (None, _) => &cycles[..0],
    };
    let driven: Vec<_> = span.iter().filter(|c| c.stopped.is_none()).collect();
    let mut quality =
        DrivingQuality::new(params.dt_s, [params.max_accel_mps2, params.max_steer_rad]);
    for c in &driven {
        quality.push(&c.features, &c.command.unwrap_or([0.0; 2]));
    }
    let with_commands = driven.iter().all(|c| c.command.is_some());
    let mut stops: Vec<String> = Vec::new();
    for c in span {
        if let Some(s) = &c.stopped {
            if s != "path_end" && stops.last() != Some(s) {
                stops.push(s.clone());
            }
        }
    }
    let time_to_end_s = match (first, end) {
        (Some(a), Some(b)) if b >= a => {
            Some((cycles[b].cycle - cycles[a].cycle) as f64 * params.dt_s)
        }
        _ => None,
    };
    let f = quality.figures(time_to_end_s.is_some());
    let commanded = |x: f64| with_commands.then_some(x);
    Drive {
        method: method.to_owned(),
        source: source.to_owned(),
        path: path.to_owned(),
        log: log.path.clone(),
        reached_end: time_to_end_s.is_some(),
        time_to_end_s,
        time_to_end_ratio: time_to_end_s.zip(reference).map(|(t, r)| t / r),
        mean_abs_lateral_m: f.mean_abs_lateral_m,
        mean_abs_heading_rad: f.mean_abs_heading_rad,
        throttle_sign_changes_per_s: commanded(f.throttle_sign_changes_per_s),
        accel_at_limit: commanded(f.accel_at_limit),
        steer_at_limit: commanded(f.steer_at_limit),
        periods_driven: driven.len(),
        stops,
        trace: span.iter().map(|c| [c.pose[0], c.pose[1]]).collect(),
    }
}
