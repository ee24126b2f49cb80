//! End-to-end tests of the `llpm` binary: `expert`, `eval`, `sim replay`, `sim bench`, and the
//! shipped `configs/*.toml`. Each spawns the binary in a temp dir and checks its outputs.

mod util;

use llpm_proxy::ExpertDataset;
use llpm_sim::{derive_seed, AnyEnv, AnyExpert, Env, EnvConfig, Expert, ENV_STREAM};
use util::{columns_f32, json, python, read_csv, repo_root, Sandbox};

const ENVS: [&str; 3] = ["acrobot", "car", "quadrotor"];

/// The observations and actions of episode 0 of run seed `seed`, stepped here directly.
fn direct_expert_episode(env_name: &str, seed: u64) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
    let mut env = AnyEnv::from_config(&EnvConfig::named(env_name).unwrap()).unwrap();
    let mut expert = AnyExpert::for_env(&env);
    let spec = env.spec().clone();
    let mut obs = vec![0.0f32; spec.obs_dim()];
    let mut action = vec![0.0f32; spec.action_dim()];
    env.reset(Some(derive_seed(seed, ENV_STREAM, 0)), &mut obs);
    let (mut all_obs, mut actions) = (vec![obs.clone()], Vec::new());
    loop {
        expert.act(&env, &obs, &mut action);
        let info = env.step(&action, &mut obs).unwrap();
        all_obs.push(obs.clone());
        actions.push(action.clone());
        if info.terminated || info.truncated {
            return (all_obs, actions);
        }
    }
}

/// An action CSV for `env_name`: the header of action names, one row per action.
fn action_csv(env_name: &str, actions: &[Vec<f32>]) -> String {
    let env = AnyEnv::from_config(&EnvConfig::named(env_name).unwrap()).unwrap();
    let mut text = env.spec().action_names.join(",") + "\n";
    for a in actions {
        let cells: Vec<String> = a.iter().map(|&v| f64::from(v).to_string()).collect();
        text += &(cells.join(",") + "\n");
    }
    text
}

/// `{mean, std, min, max}` of `n` values that are not all equal: `min < max`, the mean
/// between them, and the population std within its bounds for that range `R`: at least
/// `R/√(2n)` (two values at the ends, the rest at the mean) and at most `R/2`.
fn check_moments(m: &serde_json::Value, n: usize, what: &str) {
    let get = |k: &str| {
        m[k].as_f64()
            .unwrap_or_else(|| panic!("{what}: {k} is not a number: {m}"))
    };
    let (mean, std, min, max) = (get("mean"), get("std"), get("min"), get("max"));
    let range = max - min;
    assert!(
        range > 0.0,
        "{what}: every value equal (the seeds differ): {m}"
    );
    assert!(min <= mean && mean <= max, "{what}: {m}");
    let (lo, hi) = (range / (2.0 * n as f64).sqrt(), range / 2.0);
    assert!(
        lo * (1.0 - 1e-9) <= std && std <= hi * (1.0 + 1e-9),
        "{what}: std {std} outside [{lo}, {hi}] for {n} values in [{min}, {max}]"
    );
}

#[test]
fn expert_npz_loads_in_numpy_with_the_documented_shapes_and_dtypes() {
    let sb = Sandbox::new();
    for (env, obs_dim) in [("acrobot", 6), ("car", 4), ("quadrotor", 12)] {
        let out = sb.join(env);
        let out_arg = out.to_str().unwrap();
        sb.llpm(&[
            "expert",
            "--env",
            env,
            "--trajectories",
            "3",
            "--seed",
            "7",
            "--out",
            out_arg,
        ])
        .ok();
        let shapes = python(
            "import json, sys, numpy\n\
             d = numpy.load(sys.argv[1])\n\
             o, t = d['observations'], d['traj_lengths']\n\
             print(json.dumps({'obs': [list(o.shape), str(o.dtype)], \
               'len': [list(t.shape), str(t.dtype)], 'sum': int(t.sum()), \
               'finite': bool(numpy.isfinite(o).all())}))",
            &[&out.join("observations.npz")],
        );
        let shapes = json(&shapes);
        let summary = json(&std::fs::read_to_string(out.join("summary.json")).unwrap());
        let states = summary["states"].as_u64().unwrap();
        assert_eq!(
            shapes["obs"],
            serde_json::json!([[states, obs_dim], "float32"])
        );
        assert_eq!(shapes["len"], serde_json::json!([[3], "int64"]));
        assert_eq!(shapes["sum"].as_u64(), Some(states));
        assert_eq!(shapes["finite"], true);
        // The summary says what was run and how it scored.
        assert_eq!(summary["env"], env);
        assert_eq!(summary["env_config"]["name"], env);
        assert_eq!(summary["seed"], 7);
        assert_eq!(summary["trajectories"], 3);
        assert_eq!(summary["episodes"], 3);
        assert_eq!(summary["successes"], 3, "{env}: the expert should succeed");
        let mean_len = summary["length"]["mean"].as_f64().unwrap();
        assert_eq!(
            states as f64,
            3.0 * (mean_len + 1.0),
            "length + 1 states each"
        );
        check_moments(&summary["task_return"], 3, &format!("{env} task_return"));
    }
}

#[test]
fn expert_csv_holds_the_same_data_as_the_npz_and_runs_are_reproducible() {
    let sb = Sandbox::new();
    let run = |dir: &str, seed: &str, format: &str| {
        sb.llpm(&[
            "expert", "--env", "car", "-k", "2", "--seed", seed, "--out", dir, "--format", format,
        ])
        .ok()
        .to_string()
    };
    run("npz", "3", "npz");
    run("csv", "3", "csv");
    run("again", "3", "npz");
    run("other", "4", "npz");
    let npz = ExpertDataset::read(sb.join("npz/observations.npz")).unwrap();
    let csv = ExpertDataset::read(sb.join("csv/observations.csv")).unwrap();
    assert_eq!(npz, csv);
    assert_eq!(npz.num_trajectories(), 2);
    let (header, _) = read_csv(&sb.join("csv/observations.csv"));
    assert_eq!(
        header,
        [
            "traj",
            "speed_error",
            "heading_error",
            "lateral_error",
            "speed"
        ]
    );
    let bytes = |p: &str| std::fs::read(sb.join(p)).unwrap();
    assert_eq!(
        bytes("npz/observations.npz"),
        bytes("again/observations.npz")
    );
    assert_eq!(bytes("npz/summary.json"), bytes("again/summary.json"));
    assert_ne!(
        bytes("npz/observations.npz"),
        bytes("other/observations.npz")
    );
}

#[test]
fn expert_datasets_skip_episodes_where_the_expert_failed_unless_asked_to_keep_them() {
    // With seed 0, the walker expert falls in episode 5 of the first 6.
    let sb = Sandbox::new();
    let summary = |dir: &str, extra: &[&str]| {
        let mut args = vec![
            "expert",
            "--env",
            "walker-standing",
            "-k",
            "6",
            "--seed",
            "0",
        ];
        args.extend(["--out", dir]);
        args.extend(extra);
        sb.llpm(&args).ok();
        let text = std::fs::read_to_string(sb.join(dir).join("summary.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()
    };
    let kept = summary("kept", &[]);
    assert_eq!(kept["skipped_failures"], 1, "{kept}");
    assert_eq!(kept["terminated"], 0, "{kept}");
    assert_eq!(kept["successes"], 6, "{kept}");
    let all = summary("all", &["--keep-failures"]);
    assert_eq!(all["skipped_failures"], 0, "{all}");
    assert_eq!(all["terminated"], 1, "{all}");
    let lengths = ExpertDataset::read(sb.join("kept/observations.npz")).unwrap();
    assert!(lengths.traj_lengths().iter().all(|&l| l == 1001));
}

#[test]
fn expert_scores_above_random_on_every_env() {
    let sb = Sandbox::new();
    let mean = |args: &[&str], policy: &str| {
        let mut all = vec![
            "eval",
            "--policy",
            policy,
            "--episodes",
            "10",
            "--seed",
            "1",
            "--json",
        ];
        all.extend_from_slice(args);
        let report = json(sb.llpm(&all).ok());
        assert_eq!(report["policy"], policy);
        assert_eq!(report["episodes"], 10);
        report["task_return"]["mean"].as_f64().unwrap()
    };
    let hardware = [
        "--env",
        "car",
        "--set",
        "env.car.params=hardware",
        "--set",
        "env.car.path=path-i",
    ];
    for args in ENVS
        .iter()
        .map(|e| vec!["--env", *e])
        .chain([hardware.to_vec()])
    {
        let (random, expert) = (mean(&args, "random"), mean(&args, "expert"));
        assert!(
            expert > random,
            "{args:?}: expert {expert} <= random {random}"
        );
    }
    // Without --json, a table.
    let table = sb.llpm(&["eval", "--env", "acrobot", "--policy", "random", "-n", "2"]);
    let table = table.ok();
    assert!(
        table.contains("return") && table.contains("length"),
        "{table}"
    );
    // Anything else is a policy file, and a missing one is named.
    let err = sb.llpm(&["eval", "--env", "acrobot", "--policy", "p.safetensors"]);
    let msg = err.failed();
    assert!(
        msg.contains("p.safetensors") && msg.contains("No such file"),
        "{msg}"
    );
}

#[test]
fn shipped_configs_load_and_their_scores_are_what_eval_measures() {
    let sb = Sandbox::new();
    let dir = repo_root().join("configs");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            names.push(path);
        }
    }
    names.sort();
    assert!(names.len() >= 4, "{names:?}");
    for path in names {
        let text = std::fs::read_to_string(&path).unwrap();
        let table: toml::Table = text.parse().unwrap();
        let scores = table["scores"]
            .as_table()
            .unwrap_or_else(|| panic!("{path:?}: no [scores]"));
        let (episodes, seed) = (
            scores["episodes"].as_integer().unwrap(),
            scores["seed"].as_integer().unwrap(),
        );
        for policy in ["random", "expert"] {
            let args = [
                "eval".to_string(),
                "--config".into(),
                path.to_str().unwrap().into(),
                "--policy".into(),
                policy.into(),
                "--episodes".into(),
                episodes.to_string(),
                "--seed".into(),
                seed.to_string(),
                "--json".into(),
            ];
            let got = json(sb.llpm(&args).ok())["task_return"]["mean"]
                .as_f64()
                .unwrap();
            let want = scores[&format!("{policy}_return")].as_float().unwrap();
            // Loose: libm may round differently on another CPU; re-measure with the command
            // in the file's header when the env changes.
            assert!(
                (got - want).abs() <= 1e-3 * want.abs().max(1.0),
                "{path:?}: {policy}_return = {want}, but llpm eval measures {got}"
            );
        }
    }
}

#[test]
fn replaying_expert_actions_reproduces_the_expert_trajectory() {
    let sb = Sandbox::new();
    for env in ENVS {
        let (direct_obs, actions) = direct_expert_episode(env, 11);
        let actions_path = sb.write(&format!("{env}-actions.csv"), &action_csv(env, &actions));
        let trace = sb.join(&format!("{env}-trace.csv"));
        sb.llpm(&[
            "sim",
            "replay",
            "--env",
            env,
            "--seed",
            "11",
            "--actions",
            actions_path.to_str().unwrap(),
            "--out",
            trace.to_str().unwrap(),
        ])
        .ok();
        let (header, rows) = read_csv(&trace);
        let replay_obs = columns_f32(&header, &rows, "obs.");
        assert_eq!(
            replay_obs, direct_obs,
            "{env}: replay differs from the direct run"
        );
        let state_cols = header.iter().filter(|h| h.starts_with("state.")).count();
        let spec_states = AnyEnv::from_config(&EnvConfig::named(env).unwrap())
            .unwrap()
            .spec()
            .state_dim();
        assert_eq!(state_cols, spec_states);
        assert_eq!(header[0], "step");
        assert_eq!(
            &header[header.len() - 3..],
            ["task_reward", "terminated", "truncated"]
        );
        let last = rows.last().unwrap();
        assert!(
            last[last.len() - 2..].contains(&"1".to_string()),
            "{env}: the episode ends"
        );
        // And the dataset `llpm expert` writes for the same seed holds the same observations.
        let out = sb.join(env);
        sb.llpm(&[
            "expert",
            "--env",
            env,
            "-k",
            "1",
            "--seed",
            "11",
            "--out",
            out.to_str().unwrap(),
        ])
        .ok();
        let data = ExpertDataset::read(out.join("observations.npz")).unwrap();
        assert_eq!(data.observations(), direct_obs.concat());
    }
}

#[test]
fn replay_from_a_saved_state_continues_the_trace_exactly() {
    let sb = Sandbox::new();
    let pattern: Vec<Vec<f32>> = (0..40).map(|t| vec![((t * 7 / 3) % 3) as f32]).collect();
    sb.write("all.csv", &action_csv("acrobot", &pattern));
    sb.write("first.csv", &action_csv("acrobot", &pattern[..20]));
    sb.write("second.csv", &action_csv("acrobot", &pattern[20..]));
    let replay = |extra: &[&str]| {
        let mut args = vec!["sim", "replay", "--env", "acrobot"];
        args.extend_from_slice(extra);
        sb.llpm(&args).ok().to_string()
    };
    replay(&[
        "--seed",
        "5",
        "--episode",
        "2",
        "--actions",
        "all.csv",
        "--out",
        "all-out.csv",
    ]);
    replay(&[
        "--seed",
        "5",
        "--episode",
        "2",
        "--actions",
        "first.csv",
        "--out",
        "first-out.csv",
        "--save-state",
        "mid.csv",
    ]);
    replay(&[
        "--state",
        "mid.csv",
        "--actions",
        "second.csv",
        "--out",
        "second-out.csv",
    ]);
    replay(&[
        "--state",
        "mid.csv",
        "--actions",
        "second.csv",
        "--out",
        "second-again.csv",
    ]);
    let (header, all) = read_csv(&sb.join("all-out.csv"));
    let (_, second) = read_csv(&sb.join("second-out.csv"));
    assert_eq!(all.len(), 41);
    assert_eq!(second.len(), 21);
    // Same states and observations; same rewards and flags after the start row (whose reward
    // and flags are 0 by definition); only the trace's own step column restarts.
    let n = header.len();
    assert_eq!(all[20][1..n - 3], second[0][1..n - 3], "{header:?}");
    for (a, b) in all[21..].iter().zip(&second[1..]) {
        assert_eq!(a[1..], b[1..], "{header:?}");
    }
    let (state_header, state_rows) = read_csv(&sb.join("mid.csv"));
    assert_eq!(
        state_header,
        ["theta1", "theta2", "dtheta1", "dtheta2", "step"]
    );
    assert_eq!(state_rows.len(), 1);
    let bytes = |p: &str| std::fs::read(sb.join(p)).unwrap();
    assert_eq!(bytes("second-out.csv"), bytes("second-again.csv"));
}

#[test]
fn bad_action_and_state_files_name_the_file_line_and_column() {
    let sb = Sandbox::new();
    let cases: [(&str, &str, &str, &[&str]); 8] = [
        (
            "car",
            "nonnumeric.csv",
            "accel,steer\n0.1,0\n0.2,abc\n",
            &["line 3, column 2 (`steer`)", "`abc` is not a number"],
        ),
        (
            "car",
            "width.csv",
            "accel,steer\n0.1,0\n0.2\n",
            &["line 3:", "1 cells, expected 2"],
        ),
        ("car", "empty.csv", "", &["line 1:", "empty"]),
        (
            "car",
            "header-only.csv",
            "accel,steer\n",
            &["line 2:", "no action rows"],
        ),
        (
            "car",
            "missing.csv",
            "accel\n0.1\n",
            &["line 1:", "missing column `steer`"],
        ),
        (
            "car",
            "unknown.csv",
            "accel,steer,brake\n0,0,0\n",
            &["line 1, column 3 (`brake`)", "unknown column"],
        ),
        (
            "car",
            "nan.csv",
            "steer,accel\n0,0\n0,nan\n",
            &["line 3, column 2 (`accel`)", "not a finite number"],
        ),
        (
            "acrobot",
            "discrete.csv",
            "torque_index\n1\n0\n3\n",
            &[
                "line 4, column 1 (`torque_index`)",
                "not an integer in 0..3",
            ],
        ),
    ];
    for (env, name, text, wants) in cases {
        sb.write(name, text);
        let run = sb.llpm(&[
            "sim",
            "replay",
            "--env",
            env,
            "--seed",
            "0",
            "--actions",
            name,
            "--out",
            "o.csv",
        ]);
        let err = run.failed();
        assert!(err.contains(name), "{name}: {err}");
        for want in wants {
            assert!(err.contains(want), "{name}: expected {want:?} in: {err}");
        }
        assert!(!sb.join("o.csv").exists(), "{name}: no trace on error");
    }
    sb.write("ok.csv", "torque_index\n1\n");
    sb.write(
        "bad-state.csv",
        "theta1,theta2,dtheta1,dtheta2,step\n0,0,x,0,0\n",
    );
    let run = sb.llpm(&[
        "sim",
        "replay",
        "--env",
        "acrobot",
        "--state",
        "bad-state.csv",
        "--actions",
        "ok.csv",
        "--out",
        "o.csv",
    ]);
    let err = run.failed();
    assert!(
        err.contains("bad-state.csv") && err.contains("line 2, column 3 (`dtheta1`)"),
        "{err}"
    );
    sb.write(
        "two-states.csv",
        "theta1,theta2,dtheta1,dtheta2,step\n0,0,0,0,0\n0,0,0,0,0\n",
    );
    let run = sb.llpm(&[
        "sim",
        "replay",
        "--env",
        "acrobot",
        "--state",
        "two-states.csv",
        "--actions",
        "ok.csv",
        "--out",
        "o.csv",
    ]);
    assert!(
        run.failed().contains("line 3: a second state row"),
        "{}",
        run.stderr
    );
}

#[test]
fn config_files_and_sets_build_the_env_and_bad_keys_are_named() {
    let sb = Sandbox::new();
    // Extra tables belong to other commands and are ignored; [env] is strict.
    sb.write(
        "c.toml",
        "[env]\nname = \"car\"\n[env.car]\nparams = \"hardware\"\n[ppo]\nlr = 1e-4\n",
    );
    let report = json(
        sb.llpm(&[
            "eval",
            "--config",
            "c.toml",
            "--set",
            "env.car.path=path-ii",
            "--policy",
            "expert",
            "-n",
            "2",
            "--json",
        ])
        .ok(),
    );
    assert_eq!(report["env"], "car");
    // The file's parameters and the --set path reached the env: the same returns as the
    // shipped config with both, and not those of either default.
    let eval = |args: &[&str]| {
        let mut all = vec!["eval", "--policy", "expert", "-n", "2", "--json"];
        all.extend_from_slice(args);
        json(sb.llpm(&all).ok())
    };
    let shipped = repo_root().join("configs/car-hardware-ii.toml");
    let same = eval(&["--config", shipped.to_str().unwrap()]);
    assert_eq!(same["env"], "car");
    assert_eq!(
        report["task_return"], same["task_return"],
        "{report}\n{same}"
    );
    assert_eq!(report["length"], same["length"], "{report}\n{same}");
    for defaults in [
        ["--env", "car", "--set", "env.car.path=path-ii"],
        ["--env", "car", "--set", "env.car.params=hardware"],
    ] {
        let other = eval(&defaults);
        assert_ne!(
            report["task_return"], other["task_return"],
            "{defaults:?} gives the same returns"
        );
    }
    let run = sb.llpm(&[
        "eval",
        "--config",
        "c.toml",
        "--set",
        "env.car.bogus=1",
        "--policy",
        "random",
    ]);
    assert!(run.failed().contains("bogus"), "{}", run.stderr);
    let run = sb.llpm(&["eval", "--config", "missing.toml", "--policy", "random"]);
    assert!(run.failed().contains("missing.toml"), "{}", run.stderr);
    let run = sb.llpm(&["eval", "--policy", "random"]);
    assert!(run.failed().contains("--env"), "{}", run.stderr);
}

#[test]
fn bench_reports_sequential_and_rayon_rates() {
    let sb = Sandbox::new();
    for env in ENVS {
        let out = sb
            .llpm(&[
                "sim",
                "bench",
                "--env",
                env,
                "--envs",
                "4",
                "--steps",
                "50",
                "--threads",
                "2",
            ])
            .ok()
            .to_string();
        assert!(
            out.starts_with(&format!("bench {env}: 4 envs x 50 steps = 200 env steps")),
            "{out}"
        );
        // Each row's rate and time per step are positive and agree with each other.
        for row in ["sequential (1 thread)", "rayon (2 threads)"] {
            let line = out
                .lines()
                .find(|l| l.starts_with(row))
                .unwrap_or_else(|| panic!("no row {row:?}:\n{out}"));
            let numbers: Vec<f64> = line[row.len()..]
                .split_whitespace()
                .filter_map(|w| w.trim_start_matches('(').trim_end_matches('x').parse().ok())
                .collect();
            let (rate, ns) = (numbers[0], numbers[1]);
            assert!(rate > 0.0 && ns > 0.0, "{line}");
            let product = rate * ns * 1e-9;
            assert!(
                (product - 1.0).abs() < 0.01,
                "{line}: rate × time per step = {product}"
            );
        }
    }
}

#[test]
fn eval_with_env_takes_the_shipped_scores_and_reports_a_normalized_score() {
    let sb = Sandbox::new();
    let score = |policy: &str| {
        let out = sb.llpm(&[
            "eval", "--env", "car", "--policy", policy, "-n", "3", "--seed", "100", "--json",
        ]);
        let report = json(out.ok());
        report["normalized_score"]
            .as_f64()
            .unwrap_or_else(|| panic!("no normalized score for --env car: {report}"))
    };
    let (random, expert) = (score("random"), score("expert"));
    // configs/car.toml's [scores] are the 0 and 1 of the score.
    assert!(random.abs() < 0.5, "random policy scored {random}");
    assert!((expert - 1.0).abs() < 0.2, "the expert scored {expert}");
}

#[test]
fn a_panic_prints_an_internal_error_line_and_exits_non_zero_in_main_and_in_threads() {
    let sb = Sandbox::new();
    let args = ["eval", "--env", "car", "--policy", "random", "-n", "1"];
    for (fault, thread) in [("1", None), ("thread", Some("thread `llpm-fault`"))] {
        let run = sb.llpm_with_env(
            &[("LLPM_FAULT_PANIC", fault), ("RUST_BACKTRACE", "0")],
            &args,
        );
        assert_eq!(run.code, Some(101), "{fault}: {run:?}");
        let err = &run.stderr;
        let line = err
            .lines()
            .find(|l| l.starts_with("error: internal error: "))
            .unwrap_or_else(|| panic!("{fault}: no `error: internal error:` line in\n{err}"));
        assert!(
            line.contains("(test-only fault injection) at src/panic_hook.rs:"),
            "{fault}: {line}"
        );
        if let Some(thread) = thread {
            assert!(line.contains(thread), "{fault}: {line}");
        }
        assert!(err.contains("please report"), "{fault}: {err}");
        assert!(err.contains("RUST_BACKTRACE=1"), "{fault}: {err}");
        assert!(!err.contains("panicked at"), "the default hook ran: {err}");
        assert_eq!(err.matches("internal error").count(), 1, "{fault}: {err}");
    }
    // RUST_BACKTRACE keeps its meaning.
    let run = sb.llpm_with_env(&[("LLPM_FAULT_PANIC", "1"), ("RUST_BACKTRACE", "1")], &args);
    assert_eq!(run.code, Some(101), "{run:?}");
    assert!(run.stderr.contains("backtrace:\n"), "{}", run.stderr);
    assert!(!run.stderr.contains("note: run with"), "{}", run.stderr);
    // Unset, nothing happens.
    sb.llpm(&args).ok();
}
