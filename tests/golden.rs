//! Bit identity with runs recorded before the redesign: each case in `tests/golden/` is a
//! short `llpm train` whose `metrics.csv` (all but the wall-clock columns) and
//! `policy.safetensors` (every tensor, every recorded metadata entry) must come out the
//! same, to the bit. See `tests/golden/README.md`.

mod util;

use std::path::Path;

use llpm_nn::TensorFile;
use util::{read_csv, repo_root, Sandbox};

/// (folder, env, method, seed, extra arguments) of each recorded run.
const CASES: [(&str, &str, &str, u64, &[&str]); 5] = [
    (
        "car-llpm",
        "car",
        "llpm",
        3,
        &[
            "--set",
            "train.eval_episodes=3",
            "--set",
            "proxy.updates=200",
        ],
    ),
    (
        "hopper-gaifo",
        "hopper-standing",
        "gaifo",
        4,
        &[
            "--set",
            "train.eval_episodes=2",
            "--set",
            "actors.processes=false",
        ],
    ),
    (
        "acrobot-true",
        "acrobot",
        "true-reward",
        5,
        &["--set", "train.eval_episodes=2"],
    ),
    (
        "walker-lyap",
        "walker-standing",
        "lyap-risk",
        6,
        &[
            "--set",
            "train.eval_episodes=2",
            "--set",
            "proxy.updates=200",
        ],
    ),
    (
        "quadrotor-quadratic",
        "quadrotor",
        "quadratic",
        7,
        &["--set", "train.eval_episodes=2"],
    ),
];

/// Set (to anything) to record the runs instead of comparing them: for a change that is meant
/// to change results, on the recording CPU family (see tests/golden/README.md).
const RECORD: &str = "LLPM_RECORD_GOLDEN";

/// Columns that measure the machine, not the run.
const WALL_CLOCK: [&str; 2] = ["wall_s", "fps"];
/// Columns that do not depend on floating point.
const EXACT_ON_ANY_CPU: [&str; 8] = [
    "iteration",
    "env_steps",
    "episodes",
    "batches_accepted",
    "batches_remote",
    "batches_rejected",
    "batches_stale",
    "actor_restarts",
];

/// True on the CPU family the runs were recorded on.
fn same_cpu_family() -> bool {
    std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|info| info.contains(" avx512f "))
}

fn compare_metrics(case: &str, golden: &Path, new: &Path, all_columns: bool) {
    let (gh, grows) = read_csv(golden);
    let (nh, nrows) = read_csv(new);
    // Columns added since the recording come after the recorded ones, which keep their places.
    assert_eq!(
        &nh[..gh.len().min(nh.len())],
        &gh[..],
        "{case}: metrics.csv header"
    );
    assert_eq!(nrows.len(), grows.len(), "{case}: metrics.csv rows");
    for (i, (g, n)) in grows.iter().zip(&nrows).enumerate() {
        for (c, name) in gh.iter().enumerate() {
            let compared = if all_columns {
                !WALL_CLOCK.contains(&name.as_str())
            } else {
                EXACT_ON_ANY_CPU.contains(&name.as_str())
            };
            if compared {
                assert_eq!(n[c], g[c], "{case}: metrics.csv row {i}, column {name}");
            }
        }
    }
}

fn compare_policy(case: &str, golden: &Path, new: &Path) {
    let g = TensorFile::open(golden).unwrap();
    let n = TensorFile::open(new).unwrap();
    let names: Vec<&str> = g.names().collect();
    assert_eq!(n.names().collect::<Vec<_>>(), names, "{case}: tensor names");
    for name in names {
        let (gt, nt) = (g.tensor(name).unwrap(), n.tensor(name).unwrap());
        assert_eq!(nt.shape, gt.shape, "{case}: shape of {name}");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&nt.data), bits(&gt.data), "{case}: values of {name}");
    }
    for (key, value) in g.metadata_map() {
        assert_eq!(
            n.metadata(key),
            Some(value.as_str()),
            "{case}: metadata {key}"
        );
    }
}

#[test]
fn short_runs_give_the_bits_recorded_before_the_redesign() {
    let exact = same_cpu_family();
    if !exact {
        eprintln!(
            "this CPU has no AVX-512, unlike the recording machine: comparing only the columns that do not depend on floating point"
        );
    }
    let sb = Sandbox::new();
    for (case, env, method, seed, extra) in CASES {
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
            case,
            "--steps",
            "4096",
            "--actors",
            "2",
            "--set",
            "actors.steps_per_env=64",
        ];
        args.extend_from_slice(extra);
        sb.llpm(&args).ok();
        let golden = repo_root().join("tests/golden").join(case);
        let new = sb.join(case);
        if std::env::var_os(RECORD).is_some() {
            for file in ["metrics.csv", "policy.safetensors"] {
                std::fs::copy(new.join(file), golden.join(file)).unwrap();
            }
            eprintln!("{case}: recorded");
            continue;
        }
        compare_metrics(
            case,
            &golden.join("metrics.csv"),
            &new.join("metrics.csv"),
            exact,
        );
        if exact {
            compare_policy(
                case,
                &golden.join("policy.safetensors"),
                &new.join("policy.safetensors"),
            );
        }
    }
}
