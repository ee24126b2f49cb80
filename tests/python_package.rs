//! The Python package (`python/`): built with maturin into its own virtual environment under
//! the target directory (`<target>/py-pkg-venv`, pinned deps made once, the package reinstalled
//! every run with its cargo build cached in `<target>/py-pkg-cargo`), then checked by
//! `python/tests/test_llpm.py` against fixtures written here by the Rust crates themselves:
//! env traces (observations, rewards, termination flags bit for bit), the pictures
//! `llpm_sim::render` draws of each trace's end (after the replay, with the car's trace; and
//! of the end state restored into a fresh env), a proxy fitted by `llpm fit` and its rewards,
//! expert datasets of `llpm expert`, and llpm's golden policies.

mod util;

use std::path::{Path, PathBuf};
use std::process::Command;

use llpm_nn::TensorFile;
use llpm_proxy::RewardModel;
use llpm_sim::render::Renderer;
use llpm_sim::{AnyEnv, AnyExpert, Env, EnvConfig, Expert};
use serde_json::{json, Value};
use util::python::{install_llpm_package, run, venv};
use util::{repo_root, Sandbox};

/// The test environment's packages, pinned (maturin builds the package without isolation).
const PINNED: [&str; 7] = [
    "maturin==1.16.0",
    "numpy==2.2.6",
    "gymnasium==1.4.0",
    "onnx==1.23.2",
    "onnxruntime==1.31.1",
    "h5py==3.16.0",
    "mcap==1.3.1",
];

/// The venv's python with the pinned packages and a fresh build of `python/` installed.
fn python_with_package() -> PathBuf {
    let python = venv("py-pkg-venv", &PINNED);
    install_llpm_package(&python, &repo_root().join("python"));
    python
}

/// A small deterministic action source (xorshift), so that the trace needs no RNG crate.
struct Actions(u64);

impl Actions {
    fn uniform(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    }
}

/// One episode of env `name` from `reset(Some(seed))`: the expert's actions (`expert`), a
/// constant action, or seeded uniform actions; every observation, reward and flag.
fn trace(name: &str, seed: u64, policy: &str) -> Value {
    let mut env = AnyEnv::from_config(&shipped_env(name)).unwrap();
    let mut expert = AnyExpert::for_env(&env);
    let spec = env.spec().clone();
    let mut obs = vec![0.0f32; spec.obs_dim()];
    let mut action = vec![0.0f32; spec.action_dim()];
    let mut rng = Actions(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    env.reset(Some(seed), &mut obs);
    let (mut all_obs, mut actions, mut rewards, mut terms, mut truncs) =
        (vec![obs.clone()], vec![], vec![], vec![], vec![]);
    loop {
        match policy {
            "expert" => expert.act(&env, &obs, &mut action),
            "constant" => action.fill(1.0),
            _ => action.iter_mut().for_each(|a| *a = rng.uniform()),
        }
        let info = env.step(&action, &mut obs).unwrap();
        actions.push(action.clone());
        all_obs.push(obs.clone());
        rewards.push(info.task_reward);
        terms.push(info.terminated);
        truncs.push(info.truncated);
        if info.terminated || info.truncated {
            break;
        }
    }
    json!({
        "env": name, "seed": seed, "policy": policy,
        "obs_dim": spec.obs_dim(), "action_dim": spec.action_dim(),
        "discrete_n": spec.action_space.discrete_n(),
        "max_episode_steps": spec.max_episode_steps, "dt_s": spec.dt_s,
        "actions": actions, "obs": all_obs, "rewards": rewards,
        "terminated": terms, "truncated": truncs,
    })
}

/// The Rust renderer's pictures (400 × 400 RGB, raw bytes written to `dir`) of `trace`'s
/// end: after replaying its actions from its reset (the car's trace included), and of its
/// final state restored into a fresh env (`set_state`, which starts the trace again).
fn frames(trace: &Value, index: usize, dir: &Path) -> Value {
    let name = trace["env"].as_str().unwrap();
    let mut env = AnyEnv::from_config(&shipped_env(name)).unwrap();
    let mut obs = vec![0.0f32; env.spec().obs_dim()];
    let mut renderer = Renderer::new(400, 400);
    env.reset(trace["seed"].as_u64(), &mut obs);
    renderer.reset(&env);
    let actions: Vec<Vec<f32>> = serde_json::from_value(trace["actions"].clone()).unwrap();
    for a in &actions {
        env.step(a, &mut obs).unwrap();
        renderer.record(&env);
    }
    let replayed = dir.join(format!("frame-{index}-replay.rgb"));
    std::fs::write(&replayed, renderer.render(&env).pixels()).unwrap();
    let mut state = vec![0.0; env.spec().state_dim()];
    env.state_into(&mut state);
    let mut fresh = AnyEnv::from_config(&shipped_env(name)).unwrap();
    fresh.set_state(&state).unwrap();
    renderer.reset(&fresh);
    let restored = dir.join(format!("frame-{index}-state.rgb"));
    std::fs::write(&restored, renderer.render(&fresh).pixels()).unwrap();
    json!({"replay": replayed, "state": state, "state_frame": restored, "size": 400})
}

/// The `[env]` table of `configs/NAME.toml`, read here independently of the package.
fn shipped_env(name: &str) -> EnvConfig {
    let text = std::fs::read_to_string(repo_root().join(format!("configs/{name}.toml"))).unwrap();
    let table: toml::Table = text.parse().unwrap();
    table["env"].clone().try_into().unwrap()
}

/// The rewards llpm's reward model at `path` gives the transitions of `trace`.
fn proxy_rewards(path: &Path, trace: &Value) -> Vec<f32> {
    let model = RewardModel::read_from(&TensorFile::open(path).unwrap()).unwrap();
    let obs: Vec<Vec<f32>> = serde_json::from_value(trace["obs"].clone()).unwrap();
    let n = obs.len() - 1;
    let flat = |rows: &[Vec<f32>]| rows.iter().flatten().copied().collect::<Vec<f32>>();
    let mut scratch = model.scratch(n);
    let mut out = vec![0.0f32; n];
    model.rewards_into(
        &flat(&obs[..n]),
        &flat(&obs[1..]),
        &vec![0.0; n],
        &mut scratch,
        &mut out,
    );
    out
}

#[test]
fn the_python_package_matches_the_rust_crates() {
    let sb = Sandbox::new();
    // Expert data (npz and csv) and a proxy fitted on it, by the llpm binary.
    let expert = sb.join("expert");
    let expert_csv = sb.join("expert-csv");
    let proxy = sb.join("proxy.safetensors");
    let (e, c, p) = (
        expert.to_str().unwrap(),
        expert_csv.to_str().unwrap(),
        proxy.to_str().unwrap(),
    );
    sb.llpm(&[
        "expert", "--env", "car", "-k", "4", "--seed", "3", "--out", e,
    ])
    .ok();
    sb.llpm(&[
        "expert", "--env", "car", "-k", "2", "--out", c, "--format", "csv",
    ])
    .ok();
    sb.llpm(&[
        "fit",
        "--env",
        "car",
        "--expert",
        e,
        "--out",
        p,
        "--seed",
        "1",
        "--set",
        "proxy.updates=300",
    ])
    .ok();

    let mut traces = vec![
        trace("acrobot", 5, "expert"),
        trace("acrobot", 6, "constant"),
        trace("car", 7, "uniform"),
        trace("car", 8, "expert"),
        trace("quadrotor", 9, "uniform"),
        trace("hopper-standing", 10, "uniform"),
        trace("walker-standing", 11, "uniform"),
    ];
    let car_rewards = proxy_rewards(&proxy, &traces[2]);
    traces[2]["proxy_rewards"] = json!(car_rewards);
    for (i, trace) in traces.iter_mut().enumerate() {
        trace["frames"] = frames(trace, i, sb.path());
    }
    let fixtures = json!({
        "traces": traces,
        "expert_dir": expert, "expert_csv_dir": expert_csv, "proxy": proxy,
        "car_policy": repo_root().join("tests/golden/x86_64-avx512/car-llpm/policy.safetensors"),
        "acrobot_policy": repo_root().join("tests/golden/x86_64-avx512/acrobot-true/policy.safetensors"),
        "derive_seed_7_1_3": llpm_sim::derive_seed(7, llpm_sim::ENV_STREAM, 3),
        "work": sb.path(),
    });
    let fixtures_path = sb.write("fixtures.json", &fixtures.to_string());

    let python = python_with_package();
    let out = run(Command::new(&python)
        .arg(repo_root().join("python/tests/test_llpm.py"))
        .arg(&fixtures_path));
    eprintln!("{out}");
    // Every `test_*` function of the script ran and passed: "N passed, 0 failed" with N the
    // number of them (a script that found no tests prints "0 passed, 0 failed").
    let script = std::fs::read_to_string(repo_root().join("python/tests/test_llpm.py")).unwrap();
    let tests = script
        .lines()
        .filter(|l| l.starts_with("def test_"))
        .count();
    assert!(
        tests >= 13,
        "{tests} test functions in python/tests/test_llpm.py"
    );
    let last = out
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    assert_eq!(last.trim(), format!("{tests} passed, 0 failed"), "{out}");
}
