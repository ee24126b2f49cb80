//! Bit identity with recorded runs: each case in `tests/golden/<family>/` is a short
//! `llpm train` whose `metrics.csv` (all but the wall-clock columns) and `policy.safetensors`
//! (every tensor, every recorded metadata entry) must come out the same, to the bit, on a CPU
//! of that SIMD dispatch family. Every float is compared on every CPU the test runs on; a CPU
//! of a family without recordings fails the test, naming the family and how to record it.
//! See `tests/golden/README.md` for what "reproducible" means here.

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
/// to change results (see tests/golden/README.md). The test then fails, so that a recording
/// never passes for a comparison.
const RECORD: &str = "LLPM_RECORD_GOLDEN";
/// With [`RECORD`]: the family to record for, instead of this CPU's (the AVX2 recordings are
/// made under emulation: `tools/record_golden_family.sh`).
const RECORD_FAMILY: &str = "LLPM_GOLDEN_FAMILY";

/// A command to run instead of this build's `llpm`, split at whitespace, e.g.
/// `qemu-x86_64 -cpu Haswell /var/tmp/llpm-x86_64-avx2/release/llpm`: how another family's
/// runs are recorded and checked on this machine (`tools/record_golden_family.sh`). With it the
/// cases' actors are threads (`actors.processes=false`, the same bits as processes), since
/// such a wrapper does not follow the processes `llpm train` starts. Set it together with
/// [`RECORD_FAMILY`] (the family it emulates) to compare against that family's recordings.
const RUNNER: &str = "LLPM_GOLDEN_LLPM";

/// Columns that measure the machine, not the run.
const WALL_CLOCK: [&str; 2] = ["wall_s", "fps"];

/// This CPU's SIMD dispatch family, decided as faer 0.24 decides its matrix-product kernels
/// (`faer::linalg::matmul`: AVX-512 if `avx512f`, else AVX2 with FMA, else its portable
/// kernels): what changes a run's floats between CPUs (tests/golden/README.md).
fn cpu_family() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "x86_64-avx512";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return "x86_64-avx2";
        }
        "x86_64-portable"
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH
    }
}

/// The families recorded under tests/golden/.
fn recorded_families() -> Vec<String> {
    std::fs::read_dir(repo_root().join("tests/golden"))
        .map(|dir| {
            dir.filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

fn compare_metrics(case: &str, golden: &Path, new: &Path) {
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
            if !WALL_CLOCK.contains(&name.as_str()) {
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
fn short_runs_give_the_bits_recorded_for_this_cpu_family() {
    let record = std::env::var_os(RECORD).is_some();
    let runner: Option<Vec<String>> = std::env::var(RUNNER)
        .ok()
        .map(|r| r.split_whitespace().map(str::to_owned).collect());
    let family = match std::env::var(RECORD_FAMILY) {
        Ok(f) if record || runner.is_some() => f,
        _ => cpu_family().to_owned(),
    };
    let dir = repo_root().join("tests/golden").join(&family);
    assert!(
        record || dir.join(CASES[0].0).join("metrics.csv").exists(),
        "no golden runs recorded for this CPU's family {family:?} (recorded: {:?}): a run's \
         floats depend on the family (tests/golden/README.md); record them on a machine of \
         this family with `{RECORD}=1 cargo test --release --test golden` and commit {dir:?}",
        recorded_families()
    );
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
        match &runner {
            None => {
                sb.llpm(&args).ok();
            }
            Some(command) => {
                let (program, before) = command.split_first().expect("LLPM_GOLDEN_LLPM is empty");
                let mut all: Vec<&str> = before.iter().map(String::as_str).collect();
                all.extend_from_slice(&args);
                all.extend_from_slice(&["--set", "actors.processes=false"]);
                sb.spawn_program(Path::new(program), &all, &[])
                    .finish(std::time::Duration::from_secs(3600))
                    .ok();
            }
        }
        let golden = dir.join(case);
        let new = sb.join(case);
        if record {
            std::fs::create_dir_all(&golden).unwrap();
            for file in ["metrics.csv", "policy.safetensors"] {
                std::fs::copy(new.join(file), golden.join(file)).unwrap();
            }
            eprintln!("{family}/{case}: recorded");
            continue;
        }
        compare_metrics(case, &golden.join("metrics.csv"), &new.join("metrics.csv"));
        compare_policy(
            case,
            &golden.join("policy.safetensors"),
            &new.join("policy.safetensors"),
        );
    }
    assert!(
        !record,
        "recorded the golden runs of {family} into {dir:?} ({RECORD} is set): rerun without it to compare"
    );
}
