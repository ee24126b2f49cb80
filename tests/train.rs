//! End-to-end tests of `llpm train`: every method on a tiny budget, the run directory's files,
//! `--expert`, config errors, reproducibility across rayon thread counts, and the numpy
//! policy runner `tools/run_policy_numpy.py` against llpm's own forward pass.
//!
//! The numpy check: the script (stdlib + numpy, its own safetensors parser and f64 forward)
//! computes the deterministic actions of a trained policy for the run's expert observations;
//! the test loads the same file with `llpm_nn::Policy` in-process and requires the same
//! actions from `Policy::act_into` (to 1e-4 after clipping to [−1, 1]; the same index for
//! Acrobot), and the same script output on a second run.

mod util;

use std::path::Path;

use llpm_nn::{Policy, TensorFile};
use llpm_proxy::{ExpertDataset, RewardModel};
use rand_chacha::ChaCha8Rng;
use util::{json, python_file, read_csv, repo_root, Run, Sandbox};

/// The tiny budget of the smoke tests: 2 actors × 4 envs × 64 steps = 512 steps per
/// iteration, 8 iterations.
const SMOKE: [&str; 10] = [
    "--steps",
    "4096",
    "--actors",
    "2",
    "--set",
    "actors.steps_per_env=64",
    "--set",
    "train.eval_episodes=3",
    "--set",
    "proxy.updates=200",
];
const SMOKE_ITERATIONS: usize = 8;

/// `llpm train --env ENV --method METHOD --seed SEED --run-dir DIR` plus `extra`.
fn train(sb: &Sandbox, env: &str, method: &str, seed: u64, dir: &str, extra: &[&str]) -> Run {
    train_with_env(sb, &[], env, method, seed, dir, extra)
}

fn train_with_env(
    sb: &Sandbox,
    vars: &[(&str, &str)],
    env: &str,
    method: &str,
    seed: u64,
    dir: &str,
    extra: &[&str],
) -> Run {
    let seed = seed.to_string();
    let mut args = vec![
        "train",
        "--env",
        env,
        "--method",
        method,
        "--seed",
        &seed,
        "--run-dir",
        dir,
    ];
    args.extend_from_slice(extra);
    sb.llpm_with_env(vars, &args)
}

/// Checks the files a finished run leaves behind; returns its summary.json.
fn check_run_dir(dir: &Path, iterations: usize) -> serde_json::Value {
    for file in [
        "config.toml",
        "metrics.csv",
        "policy.safetensors",
        "summary.json",
    ] {
        assert!(dir.join(file).is_file(), "{dir:?} lacks {file}");
    }
    let (header, rows) = read_csv(&dir.join("metrics.csv"));
    assert_eq!(header[..4], ["iteration", "env_steps", "wall_s", "fps"]);
    assert!(
        header.contains(&"normalized_score".to_string()),
        "{header:?}"
    );
    assert_eq!(rows.len(), iterations, "one metrics row per iteration");
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {i} of {dir:?}");
        assert_eq!(row[0], i.to_string());
    }
    let summary = json(&std::fs::read_to_string(dir.join("summary.json")).unwrap());
    assert_eq!(summary["iterations"].as_u64(), Some(iterations as u64));
    let last_steps: f64 = rows[iterations - 1][1].parse().unwrap();
    assert_eq!(summary["env_steps"].as_f64(), Some(last_steps));
    let score = summary["normalized_score"]
        .as_f64()
        .unwrap_or_else(|| panic!("normalized_score is not a number: {summary}"));
    assert!(score.is_finite(), "normalized_score {score}");
    // Where the loop's time went: the learner updated and waited for rollouts, and the timed
    // phases fit in the loop.
    let phases = &summary["phases"];
    let secs = |name: &str| {
        phases[name]
            .as_f64()
            .unwrap_or_else(|| panic!("phases.{name} in {summary}"))
    };
    let names = [
        "publish_s",
        "collect_s",
        "validate_s",
        "reward_s",
        "advantages_s",
        "update_s",
        "record_s",
        "tensorboard_s",
    ];
    let timed: f64 = names.iter().map(|n| secs(n)).sum();
    assert!(
        secs("update_s") > 0.0 && secs("collect_s") > 0.0,
        "{phases}"
    );
    assert!(timed <= secs("total_s") * 1.001, "{phases}");
    // The whole invocation's wall time holds the loop's and the expert, fit and evaluation.
    let (wall, loop_s) = (
        summary["wall_seconds"].as_f64().unwrap_or(f64::NAN),
        summary["train_seconds"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(wall > loop_s && loop_s > 0.0, "{summary}");
    summary
}

/// `llpm eval --env ENV --policy DIR/policy.safetensors -n 3 --json` loads the policy.
fn check_eval(sb: &Sandbox, env: &str, dir: &str) {
    // `llpm eval` on the run's own evaluation seed gives the run's final evaluation, bit for
    // bit: the policy file holds the policy that was evaluated, and eval runs it as training did.
    let summary = json(&std::fs::read_to_string(sb.join(dir).join("summary.json")).unwrap());
    let seed = summary["seed"].as_u64().unwrap();
    let eval_seed = llpm_sim::derive_seed(seed, llpm_sim::streams::EVAL_STREAM, 0).to_string();
    let episodes = summary["eval"]["episodes"].as_u64().unwrap().to_string();
    let policy = format!("{dir}/policy.safetensors");
    let out = sb
        .llpm(&[
            "eval", "--env", env, "--policy", &policy, "-n", &episodes, "--seed", &eval_seed,
            "--json",
        ])
        .ok()
        .to_string();
    let report = json(&out);
    assert_eq!(report["env"], env);
    assert_eq!(report["episodes"], summary["eval"]["episodes"], "{report}");
    for key in ["task_return", "length"] {
        assert_eq!(
            report[key], summary["eval"][key],
            "{dir}: eval's {key} against the run's"
        );
    }
    assert!(report["task_return"]["mean"].as_f64().unwrap().is_finite());
}

/// The progress lines of a run whose output is piped: exactly after iterations `at` (of
/// [`SMOKE_ITERATIONS`]), each with env steps, rate, returns, score, elapsed time and ETA.
fn check_progress_lines(stderr: &str, at: &[usize]) {
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains(" INFO iteration "))
        .collect();
    let done: Vec<usize> = lines
        .iter()
        .map(|l| {
            let tail = l.split(" INFO iteration ").nth(1).unwrap();
            let (n, total) = tail.split(' ').next().unwrap().split_once('/').unwrap();
            assert_eq!(total, SMOKE_ITERATIONS.to_string(), "{l}");
            n.parse().unwrap()
        })
        .collect();
    assert_eq!(done, at, "progress lines in\n{stderr}");
    for (line, n) in lines.iter().zip(at) {
        let steps = format!("): {} env steps, ", n * 512);
        for part in [&steps[..], " env steps/s, ", "elapsed ", "ETA "] {
            assert!(line.contains(part), "{part:?} missing in {line}");
        }
        assert!(
            line.contains("no episode ended yet")
                || (line.contains("task return ") && line.contains("normalized score ")),
            "{line}"
        );
    }
    assert!(
        lines.last().unwrap().contains("normalized score "),
        "{lines:?}"
    );
    assert!(lines.last().unwrap().ends_with("ETA 0.0s"), "{lines:?}");
}

/// The policy file of run `dir` says what its inputs and outputs are, as the env's spec
/// names them, and `llpm eval` shows it.
fn check_policy_metadata(sb: &Sandbox, env: &str, dir: &str) {
    let path = sb.join(dir).join("policy.safetensors");
    let file = TensorFile::open(&path).unwrap();
    let spec = llpm_sim::Env::spec(
        &llpm_sim::AnyEnv::from_config(&llpm_sim::EnvConfig::named(env).unwrap()).unwrap(),
    )
    .clone();
    let meta = |k: &str| {
        file.metadata(k)
            .unwrap_or_else(|| panic!("{path:?} lacks {k}"))
            .to_string()
    };
    assert_eq!(meta("llpm.obs_names"), spec.obs_names.join(","));
    assert_eq!(meta("llpm.action_names"), spec.action_names.join(","));
    assert_eq!(meta("llpm.action_low"), "-1,-1");
    assert_eq!(meta("llpm.action_high"), "1,1");
    assert!(meta("llpm.action_output").contains("Gaussian"));
    let scaling = json(&meta("llpm.action_scaling"));
    let scaling = scaling.as_array().unwrap();
    assert_eq!(scaling.len(), spec.action_names.len());
    for ((entry, name), s) in scaling
        .iter()
        .zip(&spec.action_names)
        .zip(&spec.action_scaling)
    {
        assert_eq!(entry["name"], name.as_str());
        assert_eq!(entry["unit"], s.unit.as_str());
        assert_eq!(entry["scale"].as_f64(), Some(s.scale));
    }
    let goal: Vec<f32> = meta("llpm.goal_obs")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(goal, spec.goal_obs);
    let policy = path.to_str().unwrap();
    let table = sb
        .llpm(&["eval", "--env", env, "--policy", policy, "-n", "1"])
        .ok()
        .to_string();
    assert!(
        table.contains(&format!("observations: {}", spec.obs_names.join(", "))),
        "{table}"
    );
    assert!(
        table.contains("actions: accel (acceleration = 0 + "),
        "{table}"
    );
    let report = json(
        sb.llpm(&[
            "eval", "--env", env, "--policy", policy, "-n", "1", "--json",
        ])
        .ok(),
    );
    assert_eq!(
        report["policy_file"]["obs_names"],
        serde_json::json!(spec.obs_names)
    );
    // A file written before these keys (names only, no action scaling nor goal) still
    // evaluates and shows what it has.
    let mut old = TensorFile::new();
    for name in file.names() {
        let t = file.tensor(name).unwrap().clone();
        old.insert(name, t.shape, t.data).unwrap();
    }
    for (k, v) in file.metadata_map() {
        let new_key = k.starts_with("llpm.action_") && k != "llpm.action_names";
        if !new_key && k != "llpm.goal_obs" {
            old.set_metadata(k, v);
        }
    }
    assert!(old.metadata("llpm.action_scaling").is_none());
    old.save(sb.join("old-policy.safetensors")).unwrap();
    let table = sb
        .llpm(&[
            "eval",
            "--env",
            env,
            "--policy",
            "old-policy.safetensors",
            "-n",
            "1",
        ])
        .ok()
        .to_string();
    assert!(table.contains("\nactions: accel, steer\n"), "{table}");
}

/// `proxy.safetensors` loads as the reward model of `method`: a discriminator for `gaifo`,
/// otherwise a proxy V whose `v.method` names the method and whose scale is positive.
fn check_proxy_file(path: &Path, method: &str) {
    let file = TensorFile::open(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let model = RewardModel::read_from(&file).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    match (method, &model) {
        ("gaifo", RewardModel::Gaifo(_)) => {}
        (_, RewardModel::Proxy(p)) if method != "gaifo" => {
            assert_eq!(p.model.method().name(), method, "{path:?}: v.method");
            assert_eq!(file.metadata("v.method"), Some(method), "{path:?}");
            assert!(p.model.scale() > 0.0, "{path:?}: scale {}", p.model.scale());
        }
        _ => panic!("{path:?}: {method} wrote a {model:?}"),
    }
}

#[test]
fn every_method_trains_end_to_end_on_car_and_its_policy_evaluates() {
    let sb = Sandbox::new();
    for method in ["llpm", "gaifo", "quadratic", "lyap-risk", "true-reward"] {
        let dir = format!("car-{method}");
        let out = train(&sb, "car", method, 1, &dir, &SMOKE).ok().to_string();
        assert!(out.contains("normalized score"), "{out}");
        let summary = check_run_dir(&sb.join(&dir), SMOKE_ITERATIONS);
        assert_eq!(summary["method"], method);
        assert_eq!(summary["env"], "car");
        let proxy = sb.join(&dir).join("proxy.safetensors");
        assert_eq!(
            proxy.is_file(),
            method != "true-reward",
            "{method}: proxy.safetensors exists only for methods with a reward model"
        );
        if method != "true-reward" {
            check_proxy_file(&proxy, method);
        }
        check_eval(&sb, "car", &dir);
    }
}

#[test]
fn the_paper_loss_trains_on_car_with_seed_2() {
    // The paper-exact LLPM loss can collapse (see issue 5); a degenerate llpm-paper fit only
    // warns (`a_degenerate_paper_fit_warns_and_trains_while_llpm_refuses_one`). With this
    // seed the fit is not degenerate: the run must succeed and train.
    let sb = Sandbox::new();
    let run = train(&sb, "car", "llpm-paper", 2, "paper", &SMOKE);
    run.ok();
    // Piped, the bar is hidden: a progress line after every one of the 8 iterations.
    check_progress_lines(&run.stderr, &[1, 2, 3, 4, 5, 6, 7, 8]);
    check_policy_metadata(&sb, "car", "paper");
    let summary = check_run_dir(&sb.join("paper"), SMOKE_ITERATIONS);
    assert_eq!(summary["method"], "llpm-paper");
    check_proxy_file(&sb.join("paper/proxy.safetensors"), "llpm-paper");
    check_eval(&sb, "car", "paper");
}

#[test]
fn a_degenerate_paper_fit_warns_and_trains_while_llpm_refuses_one() {
    // On the quadrotor (seed 0) the paper's loss gives a V that is nowhere larger along the
    // expert trajectories than at the goal: llpm-paper must still train and report its score,
    // with a warning; the gate that makes llpm refuse such a fit is llpm's own.
    let sb = Sandbox::new();
    let run = train(&sb, "quadrotor", "llpm-paper", 0, "paper", &SMOKE);
    run.ok();
    assert!(
        run.stderr.contains("WARN") && run.stderr.contains("fit is degenerate"),
        "{}",
        run.stderr
    );
    let summary = check_run_dir(&sb.join("paper"), SMOKE_ITERATIONS);
    let reason = summary["fit"]["degenerate"].as_str().unwrap_or_default();
    assert!(reason.contains("degenerate"), "{summary}");
    // The same gate fails an llpm run naming the reason: Acrobot's 10 demonstrations of
    // seed 101, on which llpm's fit with the squared rate term on every trajectory descends
    // along only 57% of the moving transitions (docs/method.md, "Robust rate term").
    let mut extra = vec![
        "--trajectories",
        "10",
        "--steps",
        "4096",
        "--set",
        "actors.steps_per_env=64",
    ];
    let plain = [
        "--set",
        "proxy.rate_horizon_frac=0",
        "--set",
        "proxy.rate_huber=0",
        "--set",
        "proxy.max_length_ratio=0",
    ];
    let mut plain_extra = extra.clone();
    plain_extra.extend(plain);
    let refused = train(&sb, "acrobot", "llpm", 101, "llpm", &plain_extra);
    let err = refused.failed();
    assert!(err.contains("llpm fit is degenerate"), "{err}");
    assert_eq!(summary["fit_degenerate"], true, "{summary}");
    // `proxy.gate` sets the rule for every method: with "flag" the same llpm fit trains,
    // flagged (an ablation row then measures the method, not the gate); with "reject" the
    // paper's degenerate fit fails as llpm's does.
    let mut flag_extra = plain_extra.clone();
    flag_extra.extend([
        "--set",
        "proxy.gate=\"flag\"",
        "--set",
        "train.eval_episodes=2",
    ]);
    let flagged = train(&sb, "acrobot", "llpm", 101, "flagged", &flag_extra);
    flagged.ok();
    assert!(
        flagged.stderr.contains("fit is degenerate"),
        "{}",
        flagged.stderr
    );
    let text = std::fs::read_to_string(sb.join("flagged/summary.json")).unwrap();
    let flagged: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(flagged["fit_degenerate"], true, "{flagged}");
    assert!(flagged["normalized_score"].as_f64().unwrap().is_finite());
    let mut reject = SMOKE.to_vec();
    reject.extend(["--set", "proxy.gate=\"reject\""]);
    let err = train(&sb, "quadrotor", "llpm-paper", 0, "paper-rejected", &reject);
    assert!(err.failed().contains("fit is degenerate"), "{}", err.stderr);
    // The shipped Acrobot config's fit (bounded, Huber rate term; the 183-step looping
    // trajectory left out) passes the gate on the same demonstrations.
    extra.extend(["--set", "train.eval_episodes=2"]);
    train(&sb, "acrobot", "llpm", 101, "shipped", &extra).ok();
    let text = std::fs::read_to_string(sb.join("shipped/summary.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(summary["fit"]["left_out"], 1, "{summary}");
    assert_eq!(summary["fit_degenerate"], false, "{summary}");
    let descending = summary["fit"]["descending_fraction"].as_f64().unwrap();
    assert!(descending >= 0.6, "{summary}");
}

#[test]
fn training_reads_an_expert_dataset_written_by_llpm_expert() {
    let sb = Sandbox::new();
    sb.llpm(&[
        "expert", "--env", "car", "-k", "4", "--seed", "5", "--out", "experts",
    ])
    .ok();
    let mut args = SMOKE.to_vec();
    args.extend(["--expert", "experts", "--trajectories", "3"]);
    args.extend(["--set", "train.log_every=3"]);
    let run = train(&sb, "car", "llpm", 1, "from-dir", &args);
    run.ok();
    check_progress_lines(&run.stderr, &[3, 6, 8]);
    let summary = check_run_dir(&sb.join("from-dir"), SMOKE_ITERATIONS);
    assert_eq!(summary["trajectories"], 3);
    // The run keeps the 3 trajectories it learned from.
    let used = ExpertDataset::read(sb.join("from-dir/expert/observations.npz")).unwrap();
    let all = ExpertDataset::read(sb.join("experts")).unwrap();
    assert_eq!(used, all.take_trajectories(3).unwrap());
}

#[test]
fn the_built_in_expert_keeps_its_failed_episodes_only_when_asked() {
    // With seed 0 the walker expert falls in episode 5 of the first 6 (tests/cli.rs): by
    // default the run learns from 6 successful episodes, with `train.expert_failures` from
    // the first 6 whatever their outcome.
    let sb = Sandbox::new();
    let lengths = |dir: &str, extra: &[&str]| {
        let mut args = SMOKE.to_vec();
        args.extend(["--trajectories", "6"]);
        args.extend_from_slice(extra);
        train(&sb, "walker-standing", "true-reward", 0, dir, &args).ok();
        ExpertDataset::read(sb.join(dir).join("expert/observations.npz"))
            .unwrap()
            .traj_lengths()
            .to_vec()
    };
    let successes = lengths("successes", &[]);
    assert_eq!(successes, vec![1001; 6]);
    let all = lengths("all", &["--set", "train.expert_failures=true"]);
    assert_eq!(all.len(), 6);
    assert_eq!(all.iter().filter(|&&l| l < 1001).count(), 1, "{all:?}");
    assert_eq!(all[..4], successes[..4]);
}

#[test]
fn a_misspelt_config_key_fails_naming_it() {
    let sb = Sandbox::new();
    let err = train(&sb, "car", "llpm", 1, "bad", &["--set", "ppo.lrr=1"])
        .failed()
        .to_string();
    assert!(err.contains("lrr") && err.contains("ppo"), "{err}");
    assert!(!sb.join("bad/metrics.csv").exists(), "no training started");
    // Values that would panic later fail validation, naming the table and key.
    for (set, named) in [
        ("ppo.minibatch_size=0", "[ppo] minibatch_size = 0"),
        ("ppo.clip=-1", "[ppo] clip = -1"),
        (
            "actors.envs_per_actor=1000000000000",
            "[actors] envs_per_actor",
        ),
    ] {
        let err = train(&sb, "car", "llpm", 1, "bad2", &["--set", set])
            .failed()
            .to_string();
        assert!(err.contains(named), "{set}: {err}");
        assert!(
            !sb.join("bad2/metrics.csv").exists(),
            "{set}: no training started"
        );
    }
}

#[test]
fn acrobot_trains_a_discrete_policy_with_the_true_reward() {
    let sb = Sandbox::new();
    train(&sb, "acrobot", "true-reward", 1, "acrobot", &SMOKE).ok();
    check_run_dir(&sb.join("acrobot"), SMOKE_ITERATIONS);
    check_eval(&sb, "acrobot", "acrobot");
    check_numpy_runner(&sb.join("acrobot"));
}

/// metrics.csv without the wall-clock columns.
fn learning_metrics(dir: &Path) -> Vec<Vec<String>> {
    let (header, rows) = read_csv(&dir.join("metrics.csv"));
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "wall_s" && header[i] != "fps")
        .collect();
    assert_eq!(keep.len() + 2, header.len(), "wall_s and fps are columns");
    rows.iter()
        .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
        .collect()
}

#[test]
fn same_seed_gives_the_same_metrics_and_policy_bits_for_any_thread_count() {
    let sb = Sandbox::new();
    // Gradient chunks of 16 make 4 parallel chunks per minibatch of 64, so that the rayon
    // thread count has work to reorder.
    let args = [
        "--steps",
        "8192",
        "--actors",
        "2",
        "--set",
        "ppo.chunk_size=16",
        "--set",
        "train.eval_episodes=3",
    ];
    let run = |threads: &str, seed: u64, dir: &str| {
        let vars = [("RAYON_NUM_THREADS", threads)];
        train_with_env(&sb, &vars, "car", "llpm", seed, dir, &args).ok();
    };
    run("1", 3, "one");
    run("2", 3, "two");
    run("2", 4, "other");
    let (one, two, other) = (
        learning_metrics(&sb.join("one")),
        learning_metrics(&sb.join("two")),
        learning_metrics(&sb.join("other")),
    );
    assert_eq!(one.len(), 4, "8192 steps of 2 × 4 × 256");
    assert_eq!(
        one, two,
        "metrics.csv differs between 1 and 2 rayon threads"
    );
    assert_ne!(one, other, "another seed should train differently");

    let policy = |dir: &str| std::fs::read(sb.join(dir).join("policy.safetensors")).unwrap();
    let (p_one, p_two, p_other) = (policy("one"), policy("two"), policy("other"));
    let (loaded_one, loaded_two) = (
        Policy::load(sb.join("one/policy.safetensors")).unwrap(),
        Policy::load(sb.join("two/policy.safetensors")).unwrap(),
    );
    assert_eq!(
        loaded_one.0, loaded_two.0,
        "the trained weights differ between 1 and 2 rayon threads"
    );
    let (f_one, f_two) = (&loaded_one.1, &loaded_two.1);
    assert_eq!(
        f_one.metadata_map(),
        f_two.metadata_map(),
        "metadata differs"
    );
    for name in f_one.names() {
        assert_eq!(
            f_one.tensor(name).unwrap(),
            f_two.tensor(name).unwrap(),
            "{name}"
        );
    }
    assert_ne!(p_one, p_other, "another seed should give other weights");
    assert!(
        p_one == p_two,
        "policy.safetensors is not bit-identical although its tensors and metadata are: \
         the safetensors header's metadata order differs (a HashMap reaches the bytes)"
    );
}

/// Runs tools/run_policy_numpy.py on the run's expert observations and compares its actions
/// with llpm's deterministic `Policy::act_into` on the same observations.
fn check_numpy_runner(run_dir: &Path) {
    let script = repo_root().join("tools/run_policy_numpy.py");
    let policy_path = run_dir.join("policy.safetensors");
    let obs_path = run_dir.join("expert/observations.npz");
    let text = python_file(&script, &[&policy_path, &obs_path]);
    let again = python_file(&script, &[&policy_path, &obs_path]);
    assert_eq!(text, again, "the numpy runner is deterministic");

    let dataset = ExpertDataset::read(&obs_path).unwrap();
    let (policy, _) = Policy::load(&policy_path).unwrap();
    let (d, w) = (policy.obs_dim(), policy.action.wire_dim());
    let n = dataset.num_states();
    let mut scratch = policy.scratch(n);
    let (mut actions, mut logp) = (vec![0.0f32; n * w], vec![0.0f32; n]);
    policy.act_into(
        dataset.observations(),
        &mut scratch,
        None::<&mut ChaCha8Rng>,
        &mut actions,
        &mut logp,
    );
    assert_eq!(dataset.obs_dim(), d);

    let mut lines = text.lines();
    let header = lines.next().expect("a header line");
    assert_eq!(header.split(',').count(), w, "{header}");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().expect("a number")).collect())
        .collect();
    assert_eq!(rows.len(), n, "one action per observation");
    let discrete = matches!(policy.action, llpm_nn::PolicyAction::Discrete { .. });
    for (i, row) in rows.iter().enumerate() {
        for (k, &numpy) in row.iter().enumerate() {
            let rust = f64::from(actions[i * w + k]);
            assert!(numpy.is_finite(), "observation {i}: {numpy}");
            if discrete {
                assert_eq!(
                    numpy, rust,
                    "observation {i}: numpy and llpm choose differently"
                );
            } else {
                assert!((-1.0..=1.0).contains(&numpy), "observation {i}: {numpy}");
                let rust = rust.clamp(-1.0, 1.0);
                assert!(
                    (numpy - rust).abs() < 1e-4,
                    "observation {i}, action {k}: numpy {numpy} vs llpm {rust}"
                );
            }
        }
    }
}

#[test]
fn numpy_alone_runs_a_trained_continuous_policy_as_llpm_does() {
    let sb = Sandbox::new();
    train(&sb, "car", "quadratic", 2, "car", &SMOKE).ok();
    check_numpy_runner(&sb.join("car"));
}

#[test]
fn a_slow_env_changes_the_wall_time_and_nothing_else_and_every_batch_is_used() {
    let sb = Sandbox::new();
    train(&sb, "car", "llpm", 4, "fast", &SMOKE).ok();
    // 1 ms of waiting after each vectorised step: 64 per batch, at least 8 × 64 ms per actor.
    let mut slow_args = SMOKE.to_vec();
    slow_args.extend(["--set", "env.step_wall_s=0.001"]);
    let out = train(&sb, "car", "llpm", 4, "slow", &slow_args);
    assert!(out
        .ok()
        .contains("trained on 100.0% of the batches the actors collected"));
    let (fast_h, fast) = read_csv(&sb.join("fast/metrics.csv"));
    let (slow_h, slow) = read_csv(&sb.join("slow/metrics.csv"));
    assert_eq!(fast_h, slow_h);
    let wall = fast_h.iter().position(|h| h == "wall_s").unwrap();
    let fps = fast_h.iter().position(|h| h == "fps").unwrap();
    for (f, s) in fast.iter().zip(&slow) {
        for (i, (a, b)) in f.iter().zip(s).enumerate() {
            if i != wall && i != fps {
                assert_eq!(a, b, "column {} differs", fast_h[i]);
            }
        }
    }
    let last_wall: f64 = slow.last().unwrap()[wall].parse().unwrap();
    assert!(
        last_wall >= (SMOKE_ITERATIONS * 64) as f64 * 1e-3,
        "{last_wall} s"
    );
    let used = fast_h
        .iter()
        .position(|h| h == "steps_used_fraction")
        .unwrap();
    assert_eq!(slow.last().unwrap()[used], "1");
    let err = train(
        &sb,
        "car",
        "llpm",
        4,
        "bad",
        &["--set", "env.step_wall_s=2"],
    );
    assert!(err.failed().contains("step_wall_s"), "{}", err.stderr);
}

#[test]
fn bench_scale_prints_each_runs_phases_as_shares_of_its_loop() {
    let sb = Sandbox::new();
    let args = [
        "bench",
        "scale",
        "--env",
        "car",
        "--iterations",
        "3",
        "--actors",
        "1,2",
        "--max-lag",
        "0",
    ];
    let out = sb.llpm(&args).ok().to_owned();
    // env, actors, max_lag, 8 phases, other, ms/iter, sync bound.
    let rows: Vec<Vec<&str>> = out
        .lines()
        .skip_while(|l| !l.starts_with("phases of the training loop"))
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|cells| cells.len() == 14 && cells[0] == "car")
        .collect();
    assert_eq!(rows.len(), 2, "a phase row per run:\n{out}");
    for (row, actors) in rows.iter().zip(["1", "2"]) {
        assert_eq!((row[1], row[2]), (actors, "0"), "{out}");
        let shares: Vec<f64> = row[3..12]
            .iter()
            .map(|c| c.trim_end_matches('%').parse().unwrap())
            .collect();
        let sum: f64 = shares.iter().sum();
        assert!((sum - 100.0).abs() < 0.5, "shares add up to {sum}:\n{out}");
        // collect and update, both measured.
        assert!(shares[1] > 0.0 && shares[5] > 0.0, "{out}");
    }
    assert_eq!(rows[0][13], "-", "{out}");
    let bound: f64 = rows[1][13].trim_end_matches('x').parse().unwrap();
    assert!(
        bound > 1.0 && bound <= 2.0,
        "2 actors' bound {bound}:\n{out}"
    );
}
