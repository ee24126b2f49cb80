//! `llpm sim replay` (an action CSV through the simulator, every step's full state written
//! out) and `llpm sim bench` (env steps per second, one thread and rayon).
//!
//! File formats (CSV, comma-separated, a header line naming every column; blank lines and
//! `#` comment lines are skipped when reading):
//! - actions (`--actions`): one column per action name of the env (`torque_index` for
//!   Acrobot, holding the index 0, 1 or 2; `accel,steer` for the car; `rotor1..rotor4` for the
//!   quadrotor), in any order, optionally prefixed `action.`; one row per step.
//! - state (`--state`, `--save-state`): one column per state name of the env
//!   (`spec.state_names`, e.g. `theta1,theta2,dtheta1,dtheta2,step`), optionally prefixed
//!   `state.`, and exactly one row.
//! - trace (`--out`): `step`, then `state.<name>` for each state entry, `obs.<name>` for each
//!   observation entry, then `task_reward,terminated,truncated` (flags 0/1). Row `step = 0`
//!   is the start (reward 0, flags 0); row `t` holds the state and observation after the
//!   `t`-th action, and that step's reward and flags. Values are written in the shortest
//!   form that reads back to the same f64 (state) or f32 (observation, reward).
#![cfg(feature = "train")]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{ArgGroup, Args};
use llpm_sim::{derive_seed, ActionError, AnyEnv, Env, StateError, VecEnv, VecStepOut};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::EnvArgs;
use crate::episodes::{episode_seed, random_action};
use crate::files::{csv_error, read_numeric_csv, write_atomic, NumericCsv};

/// Replay an action CSV from a seeded reset or a saved state, writing every step's full
/// simulator state, observation, task reward and flags to a CSV.
///
/// The replay stops at the first terminated or truncated step (later action rows are
/// reported and ignored).
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("start").required(true).multiple(true).args(["seed", "state"])))]
pub struct ReplayArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Start from the reset of episode `--episode` of run seed S: the env is reset with
    /// derive_seed(S, 1, k), as trajectory k of `llpm expert --seed S` and episode k of
    /// `llpm eval --seed S`. With `--state` too, S only seeds the env's RNG (sensor noise).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// The episode k of `--seed` to start from.
    #[arg(long, value_name = "K", default_value_t = 0, requires = "seed")]
    episode: usize,
    /// Start from the state in FILE (header of state names, one row); without `--seed` the
    /// env's RNG is seeded as with `--seed 0`. The start row's observation is then the
    /// noise-free one.
    #[arg(long, value_name = "FILE")]
    state: Option<PathBuf>,
    /// The action CSV: a header of action names, one row per step.
    #[arg(long, value_name = "FILE.csv")]
    actions: PathBuf,
    /// The trace CSV to write.
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// Also write the state after the last replayed step, in the `--state` format.
    #[arg(long, value_name = "FILE")]
    save_state: Option<PathBuf>,
}

/// Runs `llpm sim replay`.
///
/// # Errors
/// Bad env config, action or state files, or a trace that cannot be written.
pub fn replay(args: ReplayArgs) -> Result<()> {
    let (_, mut env) = args.env.build()?;
    let spec = env.spec().clone();
    let actions = read_numeric_csv(&args.actions, &spec.action_names, "action.")?;
    if actions.rows() == 0 {
        bail!(csv_error(
            &args.actions,
            actions.header_line + 1,
            None,
            "no action rows after the header"
        ));
    }
    let mut obs = vec![0.0f32; spec.obs_dim()];
    let mut state = vec![0.0f64; spec.state_dim()];
    env.reset(
        Some(episode_seed(args.seed.unwrap_or(0), args.episode)),
        &mut obs,
    );
    if let Some(path) = &args.state {
        load_state(&mut env, path)?;
        env.observe_into(&mut obs);
    }

    let mut trace = String::new();
    trace += "step";
    for name in &spec.state_names {
        trace += &format!(",state.{name}");
    }
    for name in &spec.obs_names {
        trace += &format!(",obs.{name}");
    }
    trace += ",task_reward,terminated,truncated\n";
    env.state_into(&mut state);
    push_row(&mut trace, 0, &state, &obs, 0.0, false, false);

    let ad = spec.action_dim();
    let mut action = vec![0.0f32; ad];
    let mut steps = 0;
    for (row, &line) in actions.values.chunks(ad).zip(&actions.lines) {
        for (a, &v) in action.iter_mut().zip(row) {
            *a = v as f32;
        }
        let info = env
            .step(&action, &mut obs)
            .map_err(|e| action_error(&args.actions, &actions, &spec.action_names, line, e))?;
        steps += 1;
        env.state_into(&mut state);
        push_row(
            &mut trace,
            steps,
            &state,
            &obs,
            info.task_reward,
            info.terminated,
            info.truncated,
        );
        if info.terminated || info.truncated {
            break;
        }
    }
    if steps < actions.rows() {
        tracing::warn!(
            "the episode ended after {steps} steps (line {}); the remaining {} action rows of \
             {:?} were not replayed",
            actions.lines[steps - 1],
            actions.rows() - steps,
            args.actions
        );
    }
    write_atomic(&args.out, |w| w.write_all(trace.as_bytes()))?;
    if let Some(path) = &args.save_state {
        write_atomic(path, |w| {
            writeln!(w, "{}", spec.state_names.join(","))?;
            let cells: Vec<String> = state.iter().map(f64::to_string).collect();
            writeln!(w, "{}", cells.join(","))?;
            Ok(())
        })?;
    }
    println!("replayed {steps} steps of {} -> {:?}", spec.name, args.out);
    Ok(())
}

/// Reads a one-row state file into `env`.
fn load_state(env: &mut AnyEnv, path: &Path) -> Result<()> {
    let names = env.spec().state_names.clone();
    let table = read_numeric_csv(path, &names, "state.")?;
    match table.rows() {
        0 => bail!(csv_error(
            path,
            table.header_line + 1,
            None,
            "no state row after the header"
        )),
        1 => {}
        _ => bail!(csv_error(
            path,
            table.lines[1],
            None,
            "a second state row (a state file holds one row)"
        )),
    }
    env.set_state(&table.values).map_err(|e| {
        let column = match &e {
            StateError::Value { name, .. } => names.iter().position(|n| n == name),
            StateError::Len { .. } => None,
        };
        let at = column.map(|j| (table.columns[j], names[j].as_str()));
        csv_error(path, table.lines[0], at, e)
    })
}

/// Names the file, line and column of a bad action.
fn action_error(
    path: &Path,
    table: &NumericCsv,
    names: &[String],
    line: u64,
    err: ActionError,
) -> anyhow::Error {
    let j = match err {
        ActionError::NotFinite { index, .. } => index,
        _ => 0,
    };
    csv_error(path, line, Some((table.columns[j], names[j].as_str())), err)
}

fn push_row(
    out: &mut String,
    step: usize,
    state: &[f64],
    obs: &[f32],
    reward: f32,
    terminated: bool,
    truncated: bool,
) {
    use std::fmt::Write as _;
    let _ = write!(out, "{step}");
    for v in state {
        let _ = write!(out, ",{v}");
    }
    for v in obs {
        let _ = write!(out, ",{v}");
    }
    let _ = writeln!(
        out,
        ",{reward},{},{}",
        u8::from(terminated),
        u8::from(truncated)
    );
}

/// Measure env steps per second of a VecEnv with random actions (auto-resets included),
/// stepped sequentially on one thread, then in parallel with rayon.
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Number of envs E in the VecEnv.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// VecEnv steps N per measurement (E × N env steps).
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Seed of the envs and of the random actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// rayon threads of the parallel run (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
}

/// Runs `llpm sim bench`, printing the step rates.
///
/// # Errors
/// Bad env config or arguments.
pub fn bench(args: BenchArgs) -> Result<()> {
    if args.envs == 0 || args.steps == 0 {
        bail!("--envs and --steps must be at least 1");
    }
    let file = args.env.load()?;
    let mut venv = VecEnv::from_config(&file.env, args.envs, args.seed)
        .with_context(|| format!("building {} envs `{}`", args.envs, file.env.name))?;
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the rayon pool")?;

    // A pool of random actions, read through a sliding window: no RNG cost in the timing.
    let (e, ad) = (args.envs, venv.spec().action_dim());
    let window = e * ad;
    let shifts = 61;
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(
        args.seed,
        llpm_sim::streams::BENCH_ACTION_STREAM,
        0,
    ));
    let mut actions = vec![0.0f32; window + shifts * ad];
    for a in actions.chunks_mut(ad) {
        random_action(&venv.spec().action_space, &mut rng, a);
    }

    let sequential = time_steps(&mut venv, &actions, window, args.steps)?;
    venv.set_parallel(true);
    let parallel = pool.install(|| time_steps(&mut venv, &actions, window, args.steps))?;

    let total = (e * args.steps) as f64;
    let rate = |secs: f64| total / secs;
    println!(
        "bench {}: {e} envs x {} steps = {total} env steps, random actions (resets included)",
        file.env.name, args.steps
    );
    let rows = [
        (
            "sequential (1 thread)".to_string(),
            sequential,
            String::new(),
        ),
        (
            format!("rayon ({threads} threads)"),
            parallel,
            format!(
                "  ({:.2}x sequential, {:.0} env steps/s per thread)",
                sequential / parallel,
                rate(parallel) / threads as f64
            ),
        ),
    ];
    for (label, secs, extra) in rows {
        println!(
            "{label:<22} {:>14.0} env steps/s {:>9.1} ns/env step{extra}",
            rate(secs),
            secs * 1e9 / total
        );
    }
    Ok(())
}

/// Resets, warms up, then returns the seconds `steps` VecEnv steps take.
fn time_steps(
    venv: &mut VecEnv<AnyEnv>,
    actions: &[f32],
    window: usize,
    steps: usize,
) -> Result<f64> {
    let (e, od, ad) = (
        venv.num_envs(),
        venv.spec().obs_dim(),
        venv.spec().action_dim(),
    );
    let shifts = (actions.len() - window) / ad;
    let mut obs = vec![0.0f32; e * od];
    let mut fin = vec![0.0f32; e * od];
    let (mut rew, mut term, mut trunc) = (vec![0.0f32; e], vec![0.0f32; e], vec![0.0f32; e]);
    venv.reset(&mut obs)?;
    let mut run = |n: usize, venv: &mut VecEnv<AnyEnv>| -> Result<()> {
        for t in 0..n {
            let off = (t % shifts) * ad;
            venv.step(
                &actions[off..off + window],
                VecStepOut {
                    obs: &mut obs,
                    task_reward: &mut rew,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    final_obs: &mut fin,
                },
            )?;
            venv.clear_finished();
        }
        Ok(())
    };
    run((steps / 10).clamp(1, 200), venv)?;
    let start = Instant::now();
    run(steps, venv)?;
    Ok(start.elapsed().as_secs_f64())
}
