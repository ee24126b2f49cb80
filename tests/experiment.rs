//! End-to-end tests of `llpm experiment` and `llpm report DIR`: a tiny grid (car, two methods
//! and a variant that fails, one trajectory count, two seeds, 4096 steps) runs two cells at
//! a time, a second invocation skips every cell, `--retry-failed` reruns the failed ones, a
//! grid of other configs leaves the directories alone, `--list` prints
//! commands that reproduce a cell bit for bit, SIGINT stops a grid that the next invocation
//! resumes, bad grid files are refused naming the key, and the report writes its table,
//! CSV and figures.

mod util;

use std::path::Path;
use std::time::Duration;

use util::{json, read_csv, Sandbox};

/// The tiny budget of tests/train.rs: 2 actors × 4 envs × 64 steps = 512 steps per
/// iteration, 8 iterations, a short proxy fit, 3 evaluation episodes.
const TINY: &str = r#"
envs = ["car"]
methods = ["llpm", "quadratic"]
trajectories = [2]
seeds = [1, 2]
set = ["actors.actors=2", "actors.steps_per_env=64", "train.eval_episodes=3", "proxy.updates=200"]

[steps]
car = 4096

# A cell that fails at run time (its signing key does not exist); the config itself is valid.
[variants.broken]
methods = ["quadratic"]
set = ['transport.signing_key="no-such.key"']
"#;

/// The finished cells of [`TINY`] and its failing one.
const FINISHED: [&str; 4] = [
    "out/car/llpm/k2/seed1",
    "out/car/llpm/k2/seed2",
    "out/car/quadratic/k2/seed1",
    "out/car/quadratic/k2/seed2",
];
const BROKEN: [&str; 2] = [
    "out/car/quadratic+broken/k2/seed1",
    "out/car/quadratic+broken/k2/seed2",
];

/// A summary without what differs between two runs of the same bits (wall time, waits).
fn comparable(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("{dir:?}/summary.json: {e}"));
    let mut s = json(&text);
    let o = s.as_object_mut().unwrap();
    o.remove("train_seconds");
    o.remove("wall_seconds");
    o.remove("phases");
    let t = o["transport"].as_object_mut().unwrap();
    t.remove("wait_s");
    t.remove("wait_cpu_s");
    s
}

fn modified(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

#[test]
fn a_grid_runs_skips_retries_lists_and_reports() {
    let sb = Sandbox::new();
    sb.write("tiny.toml", TINY);

    // 1. Every cell runs; the broken ones fail without stopping the others.
    let first = sb.llpm(&["experiment", "tiny.toml", "--out", "out", "--jobs", "2"]);
    let out = first.ok();
    assert!(
        out.contains("4 of 6 cells finished (0 before this run, 4 now), 2 failed"),
        "{out}\n{}",
        first.stderr
    );
    // The grid's own wall time.
    let took = out.split("; this run took ").nth(1).unwrap_or_default();
    assert!(
        took.lines().next().is_some_and(|t| t.ends_with('s')),
        "{out}"
    );
    for cell in FINISHED {
        let dir = sb.join(cell);
        let summary = comparable(&dir);
        assert_eq!(summary["iterations"], 8, "{cell}");
        assert!(dir.join("stdout.txt").is_file() && dir.join("stderr.txt").is_file());
        assert!(!dir.join("failed.txt").exists(), "{cell}");
    }
    for cell in BROKEN {
        let failed = std::fs::read_to_string(sb.join(cell).join("failed.txt"))
            .unwrap_or_else(|e| panic!("{cell}/failed.txt: {e}"));
        assert!(
            failed.starts_with("exit status 1: error:") && failed.contains("no-such.key"),
            "{failed}"
        );
        assert!(!sb.join(cell).join("summary.json").exists());
    }
    let config = std::fs::read_to_string(sb.join(BROKEN[0]).join("config.toml")).unwrap();
    assert!(config.contains("variant = \"broken\""), "{config}");

    // 2. A second invocation skips the finished cells and leaves the failed ones.
    let stamps: Vec<_> = FINISHED
        .iter()
        .map(|c| modified(&sb.join(c).join("summary.json")))
        .collect();
    let failed_stamp = modified(&sb.join(BROKEN[0]).join("failed.txt"));
    let again = sb.llpm(&["experiment", "tiny.toml", "--out", "out"]);
    let out = again.ok();
    assert!(
        out.contains("4 of 6 cells finished (4 before this run, 0 now), 2 failed"),
        "{out}\n{}",
        again.stderr
    );
    for (cell, stamp) in FINISHED.iter().zip(&stamps) {
        assert_eq!(
            modified(&sb.join(cell).join("summary.json")),
            *stamp,
            "{cell} ran again"
        );
    }
    assert_eq!(
        modified(&sb.join(BROKEN[0]).join("failed.txt")),
        failed_stamp
    );

    // 3. --retry-failed runs the failed cells again (and they fail again).
    let retry = sb.llpm(&["experiment", "tiny.toml", "--out", "out", "--retry-failed"]);
    assert!(
        retry.ok().contains("(4 before this run, 0 now), 2 failed"),
        "{}",
        retry.stdout
    );
    let log = std::fs::read_to_string(sb.join(BROKEN[0]).join("stderr.txt")).unwrap();
    assert_eq!(log.matches("# llpm experiment:").count(), 2, "{log}");

    // 3b. A grid asking for other configs in the same directories overwrites nothing.
    sb.write("changed.toml", &TINY.replace("car = 4096", "car = 8192"));
    let changed = sb.llpm(&["experiment", "changed.toml", "--out", "out"]);
    assert!(
        changed
            .ok()
            .contains("0 of 6 cells finished (0 before this run, 0 now), 6 failed"),
        "{}",
        changed.stdout
    );
    assert!(
        changed
            .stderr
            .contains("`train.total_steps` is 4096 there, the grid asks for 8192"),
        "{}",
        changed.stderr
    );
    for (cell, stamp) in FINISHED.iter().zip(&stamps) {
        assert_eq!(
            modified(&sb.join(cell).join("summary.json")),
            *stamp,
            "{cell} ran again"
        );
    }

    // 4. --list: nothing for the finished cells, a train command for each unfinished one;
    // one of them, run by a shell, reproduces the grid's cell bit for bit.
    let listed = sb.llpm(&["experiment", "tiny.toml", "--out", "out", "--list"]);
    let lines: Vec<&str> = listed.ok().lines().collect();
    assert_eq!(
        lines.len(),
        2,
        "only the failed cells are unfinished: {lines:?}"
    );
    assert!(
        lines.iter().all(|l| l.contains("quadratic+broken")),
        "{lines:?}"
    );
    let fresh = sb.llpm(&["experiment", "tiny.toml", "--out", "elsewhere", "--list"]);
    let lines: Vec<String> = fresh.ok().lines().map(String::from).collect();
    assert_eq!(lines.len(), 6, "{lines:?}");
    let line = &lines[0];
    assert!(
        line.contains(" train --env car --method llpm --trajectories 2 --seed 1 --steps 4096 --run-dir elsewhere/car/llpm/k2/seed1 --set actors.actors=2"),
        "{line}"
    );
    let quoted = lines.iter().find(|l| l.contains("broken")).unwrap();
    assert!(
        quoted.contains("'transport.signing_key=\"no-such.key\"'"),
        "{quoted}"
    );
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg(line)
        .current_dir(sb.path())
        .env("CI", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "{line}");
    assert_eq!(
        comparable(&sb.join("elsewhere/car/llpm/k2/seed1")),
        comparable(&sb.join(FINISHED[0])),
        "the listed command trains the same bits as the grid's cell"
    );

    // 5. The report: one CSV row per run, a table per env, figures that parse.
    let report = sb.llpm(&["report", "out"]);
    assert!(
        report
            .ok()
            .contains("6 runs (4 finished, 0 with the fit rejected, 2 failed otherwise)"),
        "{}\n{}",
        report.stdout,
        report.stderr
    );
    let (header, rows) = read_csv(&sb.join("out/report/results.csv"));
    assert_eq!(
        header[..7],
        [
            "env",
            "method",
            "variant",
            "row",
            "trajectories",
            "seed",
            "status"
        ]
    );
    assert_eq!(rows.len(), 6, "{rows:?}");
    let status: Vec<&str> = rows.iter().map(|r| r[6].as_str()).collect();
    assert_eq!(
        status.iter().filter(|s| **s == "finished").count(),
        4,
        "{status:?}"
    );
    assert_eq!(
        status.iter().filter(|s| **s == "failed").count(),
        2,
        "{status:?}"
    );
    let md = std::fs::read_to_string(sb.join("out/report/report.md")).unwrap();
    assert!(md.contains("## car"), "{md}");
    assert!(md.contains("| method | k = 2 |"), "{md}");
    let scores: Vec<&str> = ["| llpm | ", "| quadratic | "]
        .iter()
        .map(|row| {
            md.lines()
                .find(|l| l.starts_with(row) && l.contains(" ± "))
                .unwrap_or_else(|| panic!("no `{row}` with a score in\n{md}"))
        })
        .collect();
    // The better of the two in bold, the other not.
    assert_eq!(
        scores.iter().filter(|l| l.contains("**")).count(),
        1,
        "{scores:?}"
    );
    assert!(md.contains("| quadratic+broken | – (2 failed) |"), "{md}");
    // Every cell has seeds 1 and 2, so the table names them once.
    assert!(md.contains("every cell over seeds 1, 2"), "{md}");
    // Whether llpm's runs meet issue 13's bar (≥ 0.9 each, no fit rejected).
    assert!(
        md.contains("car: llpm meets the bar") || md.contains("car: **llpm misses the bar**"),
        "{md}"
    );
    assert!(md.contains("2 failed"), "{md}");
    assert!(
        md.contains("Wall time: the 4 finished runs that record it took"),
        "{md}"
    );
    assert!(md.contains("car: llpm "), "no comparison sentence in\n{md}");
    // Its only variant is quadratic's: no llpm ablation figure.
    assert!(!sb.join("out/report/fig2_ablations.png").exists());
    for figure in [
        "fig2_score_vs_trajectories",
        "fig3_learning_curves",
        "fig1b_landscape_car",
    ] {
        let png = std::fs::read(sb.join(&format!("out/report/{figure}.png"))).unwrap();
        assert_eq!(
            png[..8],
            [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a],
            "{figure}.png"
        );
        let svg = std::fs::read_to_string(sb.join(&format!("out/report/{figure}.svg"))).unwrap();
        let root = svg
            .trim_start()
            .trim_start_matches(|c| c != '<')
            .split_whitespace()
            .next()
            .unwrap_or_default()
            .to_string();
        assert_eq!(
            root,
            "<svg",
            "{figure}.svg starts {:?}",
            &svg[..svg.len().min(80)]
        );
        assert!(
            svg.trim_end().ends_with("</svg>"),
            "{figure}.svg is cut short"
        );
    }

    // 6. `--certify` first certifies every finished run with a fitted V (llpm, quadratic),
    // and the report gets a section on them.
    assert!(!md.contains("Stability certificate"), "{md}");
    let certified = sb.llpm(&["report", "out", "--certify"]);
    certified.ok();
    let md = std::fs::read_to_string(sb.join("out/report/report.md")).unwrap();
    assert!(md.contains("## Stability certificate"), "{md}");
    for row in ["| car | llpm | 2 | ", "| car | quadratic | 2 | "] {
        assert!(md.contains(row), "no `{row}` in\n{md}");
    }
    let cert = json(
        &std::fs::read_to_string(sb.join("out/car/llpm/k2/seed1/certify/certify.json")).unwrap(),
    );
    assert_eq!(cert["episodes"], 20);
    let (decreased, held) = (
        cert["decrease_fraction"].as_f64().unwrap(),
        cert["hold_fraction"].as_f64().unwrap(),
    );
    assert!(
        0.0 < decreased && decreased <= held && held <= 1.0,
        "{cert}"
    );
    assert!(
        cert["roa_level"].as_f64().unwrap() >= cert["v_goal"].as_f64().unwrap(),
        "{cert}"
    );
    let png = std::fs::read(sb.join("out/car/llpm/k2/seed1/certify/certify.png")).unwrap();
    assert_eq!(png[..4], [0x89, b'P', b'N', b'G']);
    let err = sb.llpm(&["certify", "out"]).failed().to_owned();
    assert!(
        err.contains("config.toml") && err.contains("run directory"),
        "{err}"
    );

    // The report finds runs by their own files: the listed run under elsewhere/ is one run.
    let other = sb.llpm(&["report", "elsewhere"]);
    assert!(
        other
            .ok()
            .contains("1 runs (1 finished, 0 with the fit rejected, 0 failed otherwise)"),
        "{}",
        other.stdout
    );
    // `llpm report` still has its car-paths subcommand.
    let help = sb.llpm(&["report", "car-paths", "--help"]);
    assert!(help.ok().contains("--out"), "{}", help.stdout);

    // 7. tools/grid_records.sh keeps what the report reads: the report of the record is the
    // report of the grid, and the grid resumes from the record without rerunning a cell.
    let records = std::process::Command::new("bash")
        .arg(util::repo_root().join("tools/grid_records.sh"))
        .args([sb.join("out"), sb.join("rec")])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&records.stdout);
    assert!(
        records.status.success() && said.contains("the record of 6 run(s)"),
        "{said}{}",
        String::from_utf8_lossy(&records.stderr)
    );
    let kept = sb.join("rec/car/llpm/k2/seed2");
    assert!(!kept.join("policy.safetensors").exists() && !kept.join("train.mcap").exists());
    // Fig. 1(b)'s cell (llpm, the largest k, the lowest seed) keeps its V and its expert.
    assert!(sb.join("rec/car/llpm/k2/seed1/proxy.safetensors").is_file());
    assert!(sb
        .join("rec/car/llpm/k2/seed1/expert/observations.npz")
        .is_file());
    assert!(!kept.join("proxy.safetensors").exists());
    let (header, rows) = read_csv(&kept.join("metrics.csv"));
    assert_eq!(header, ["env_steps", "wall_s", "normalized_score"]);
    assert_eq!(
        rows.len(),
        read_rows(&sb.join(FINISHED[1]).join("metrics.csv"))
    );
    sb.llpm(&["report", "rec"]).ok();
    let without_dir = |path: &str| {
        let (header, rows) = read_csv(&sb.join(path));
        let dir = header.iter().position(|h| h == "dir").unwrap();
        rows.into_iter()
            .map(|mut r| {
                r.remove(dir);
                r
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        without_dir("rec/report/results.csv"),
        without_dir("out/report/results.csv")
    );
    let tables = |path: &str| {
        std::fs::read_to_string(sb.join(path))
            .unwrap()
            .lines()
            .skip(1)
            .collect::<Vec<_>>()
            .join("\n")
    };
    // The runs' own report has a clip per env; the record keeps no policy, so it has none.
    let full = tables("out/report/report.md");
    let (full, clips) = full
        .split_once("\n\n## Episode clips")
        .expect("the runs' report shows a clip per env");
    assert!(clips.contains("clip_car.gif"), "{clips}");
    assert!(sb.join("out/report/clip_car.gif").is_file());
    assert_eq!(tables("rec/report/report.md"), full);
    assert!(sb.join("rec/report/fig1b_landscape_car.svg").is_file());
    let resumed = sb.llpm(&["experiment", "tiny.toml", "--out", "rec"]);
    let out = resumed.ok();
    assert!(
        out.contains("4 of 6 cells finished (4 before this run, 0 now), 2 failed"),
        "{out}\n{}",
        resumed.stderr
    );
}

#[test]
fn sigint_stops_the_grid_and_the_next_run_resumes() {
    let sb = Sandbox::new();
    // Each actor step waits 2 ms: 64 steps ≈ 0.13 s per iteration, 40 iterations per cell.
    sb.write(
        "slow.toml",
        r#"
envs = ["car"]
methods = ["quadratic"]
trajectories = [2]
seeds = [1, 2]
set = ["actors.actors=2", "actors.steps_per_env=64", "train.eval_episodes=3", "env.step_wall_s=0.002"]
[steps]
car = 20480
"#,
    );
    let mut grid = sb.spawn_llpm(&["experiment", "slow.toml", "--out", "out"]);
    let cell = sb.join("out/car/quadratic/k2/seed1");
    let start = std::time::Instant::now();
    while read_rows(&cell.join("metrics.csv")) < 3 {
        assert!(
            grid.is_running() && start.elapsed() < Duration::from_secs(60),
            "the first cell wrote no metrics rows:\n{}",
            grid.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    grid.signal("INT");
    let stopped = grid.finish(Duration::from_secs(60));
    assert_eq!(
        stopped.code,
        Some(130),
        "{}\n{}",
        stopped.stdout,
        stopped.stderr
    );
    assert!(
        stopped
            .stderr
            .contains("interrupted car/quadratic k=2 seed 1"),
        "{}",
        stopped.stderr
    );
    assert!(cell.join("checkpoints/latest.safetensors").is_file());
    assert!(
        !cell.join("summary.json").exists(),
        "SIGINT came too late to test anything"
    );
    assert!(
        !cell.join("failed.txt").exists(),
        "an interrupted cell is not a failed one"
    );
    assert!(
        !sb.join("out/car/quadratic/k2/seed2").exists(),
        "the grid stopped"
    );
    let done_before = read_rows(&cell.join("metrics.csv"));
    assert!(done_before < 40, "{done_before}");

    let resumed = sb.llpm(&["experiment", "slow.toml", "--out", "out"]);
    assert!(
        resumed
            .ok()
            .contains("2 of 2 cells finished (0 before this run, 2 now), 0 failed"),
        "{}\n{}",
        resumed.stdout,
        resumed.stderr
    );
    let log = std::fs::read_to_string(cell.join("stderr.txt")).unwrap();
    assert!(
        log.contains(" train --resume out/car/quadratic/k2/seed1"),
        "{log}"
    );
    assert_eq!(
        read_rows(&cell.join("metrics.csv")),
        40,
        "the resumed run went on to the end"
    );
    assert_eq!(comparable(&cell)["iterations"], 40);
}

fn read_rows(metrics: &Path) -> usize {
    match std::fs::read_to_string(metrics) {
        Ok(text) => text.lines().count().saturating_sub(1),
        Err(_) => 0,
    }
}

#[test]
fn a_run_directory_another_process_holds_is_refused_by_train_and_skipped_by_the_grid() {
    let sb = Sandbox::new();
    sb.write(
        "two.toml",
        TINY.replace(
            r#"methods = ["llpm", "quadratic"]"#,
            r#"methods = ["llpm"]"#,
        )
        .split("# A cell that fails")
        .next()
        .unwrap(),
    );
    // Hold the lock of one cell's run directory, as a running `llpm train` there does.
    let busy = sb.join("out/car/llpm/k2/seed1");
    std::fs::create_dir_all(&busy).unwrap();
    let lock = std::fs::File::create(busy.join("lock")).unwrap();
    lock.lock().unwrap();

    // A second training there stops before it writes anything, with status 75.
    let refused = sb.llpm(&[
        "train",
        "--env",
        "car",
        "--steps",
        "4096",
        "--run-dir",
        "out/car/llpm/k2/seed1",
    ]);
    assert_eq!(refused.code, Some(75), "{}", refused.stderr);
    assert!(
        refused.stderr.contains("is in use by another llpm train")
            && refused.stderr.contains("seed1"),
        "{}",
        refused.stderr
    );
    let left: Vec<_> = std::fs::read_dir(&busy).unwrap().collect();
    assert_eq!(left.len(), 1, "only the lock file: {left:?}");

    // The grid leaves that cell to its owner: not failed, not finished; the other runs.
    let grid = sb.llpm(&["experiment", "two.toml", "--out", "out"]);
    let out = grid.ok();
    assert!(
        out.contains(
            "1 of 2 cells finished (0 before this run, 1 now), 0 failed, 1 left to another process"
        ),
        "{out}\n{}",
        grid.stderr
    );
    assert!(!busy.join("failed.txt").exists() && !busy.join("summary.json").exists());
    assert!(sb.join("out/car/llpm/k2/seed2/summary.json").is_file());

    // Once the lock is released the next invocation runs it.
    drop(lock);
    let again = sb.llpm(&["experiment", "two.toml", "--out", "out"]);
    let out = again.ok();
    assert!(
        out.contains("2 of 2 cells finished (1 before this run, 1 now), 0 failed"),
        "{out}"
    );
}

#[test]
fn a_cell_another_grid_finished_meanwhile_is_not_trained_again() {
    use llpm_experiment::experiment::{list, run, Grid, RunOptions};
    let sb = Sandbox::new();
    let text = TINY
        .replace(
            r#"methods = ["llpm", "quadratic"]"#,
            r#"methods = ["llpm"]"#,
        )
        .replace("seeds = [1, 2]", "seeds = [1, 2, 3]");
    let text = text.split("# A cell that fails").next().unwrap();
    let path = sb.write("three.toml", text);
    let grid = Grid::parse(text, &path).unwrap();
    let out = sb.join("out");
    let llpm_bin = Path::new(env!("CARGO_BIN_EXE_llpm"));
    let lines = list(&grid, &out, llpm_bin).unwrap();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(
        lines[1].contains("seed2") && lines[2].contains("seed3"),
        "{lines:?}"
    );

    // The grid's cells run through a wrapper that plays a second grid over the same --out:
    // while the grid runs seed 1, the other finishes seed 2 (queued here, not yet started);
    // and it finishes seed 3 after the grid has looked at it and is starting it.
    let calls = sb.join("calls.log");
    let wrapper = sb.write(
        "llpm-wrapper",
        &format!(
            "#!/bin/sh\necho \"$*\" >> {calls:?}\ncase \"$*\" in\n*seed1*) CI=1 {seed2} > {other:?} 2>&1 ;;\n*seed3*) CI=1 {seed3} > {other:?} 2>&1 ;;\nesac\nexec {bin:?} \"$@\"\n",
            seed2 = lines[1],
            seed3 = lines[2],
            other = sb.join("other.log"),
            bin = llpm_bin,
        ),
    );
    std::fs::set_permissions(
        &wrapper,
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    let summary = |seed: u32| out.join(format!("car/llpm/k2/seed{seed}/summary.json"));
    let options = RunOptions {
        jobs: 1,
        retry_failed: false,
        program: wrapper,
    };
    let outcome = run(&grid, &out, &options).unwrap();
    let calls = std::fs::read_to_string(&calls).unwrap();
    let other = std::fs::read_to_string(sb.join("other.log")).unwrap_or_default();
    assert!(
        (1..=3).all(|s| summary(s).is_file()),
        "every cell finished: {outcome:?}\n{calls}\n{other}"
    );
    // Seed 2 was never started: the grid looked again just before starting it.
    assert_eq!(calls.lines().count(), 2, "cells started: {calls}");
    assert!(calls.lines().all(|l| !l.contains("seed2")), "{calls}");
    // Seed 3's `llpm train` found the finished run under its lock and refused to overwrite it;
    // the grid counts it finished elsewhere, not failed.
    let seed3 = out.join("car/llpm/k2/seed3");
    let stderr = std::fs::read_to_string(seed3.join("stderr.txt")).unwrap();
    assert!(stderr.contains("holds a finished run"), "{stderr}");
    assert_eq!(
        (outcome.finished, outcome.skipped, outcome.busy),
        (1, 2, 0),
        "{outcome:?}"
    );
    assert!(outcome.failed.is_empty(), "{outcome:?}");
    assert!(!seed3.join("failed.txt").exists());

    // By hand, too: a new run in a finished run's directory is refused and changes nothing.
    let before = std::fs::read(summary(2)).unwrap();
    let config_before = std::fs::read(out.join("car/llpm/k2/seed2/config.toml")).unwrap();
    let again = sb.llpm(&[
        "train",
        "--env",
        "car",
        "--seed",
        "7",
        "--run-dir",
        "out/car/llpm/k2/seed2",
    ]);
    assert_eq!(again.code, Some(75), "{}", again.stderr);
    assert!(
        again.stderr.contains("holds a finished run") && again.stderr.contains("seed2"),
        "{}",
        again.stderr
    );
    assert_eq!(std::fs::read(summary(2)).unwrap(), before);
    assert_eq!(
        std::fs::read(out.join("car/llpm/k2/seed2/config.toml")).unwrap(),
        config_before
    );
}

#[test]
fn every_shipped_grid_file_makes_valid_cells_and_timing_toml_is_the_paper_grids() {
    use llpm_experiment::experiment::Grid;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    let mut files: Vec<_> = ["", "tuning"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap())
        .map(|e| e.unwrap().path())
        // The crate's own manifest (experiments/ is the llpm-experiment crate) is no grid.
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("Cargo.toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    let out = Path::new("out");
    let mut configs = std::collections::BTreeMap::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let grid = Grid::parse(&text, file).unwrap_or_else(|e| panic!("{file:?}: {e}"));
        let cells = grid.cells(out).unwrap_or_else(|e| panic!("{file:?}: {e}"));
        assert!(!cells.is_empty(), "{file:?}");
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        for cell in cells {
            let config = cell
                .expected_config()
                .unwrap_or_else(|e| panic!("{file:?}, cell {}: {e:#}", cell.label()));
            if name == "paper.toml" || name == "timing.toml" {
                let key = (cell.dir.clone(), name == "timing.toml");
                configs.insert(key, toml::to_string(&config).unwrap());
            }
        }
    }
    // timing.toml's cells are the paper grid's (same directories, same configs), so that
    // their wall times measure the paper grid.
    let timing: Vec<_> = configs.iter().filter(|((_, t), _)| *t).collect();
    assert_eq!(timing.len(), 30);
    for ((dir, _), config) in timing {
        let paper = configs
            .get(&(dir.clone(), false))
            .unwrap_or_else(|| panic!("{dir:?} is not a cell of paper.toml"));
        assert_eq!(paper, config, "{dir:?}");
    }
}

#[test]
fn listing_into_a_pipe_its_reader_closes_ends_quietly() {
    use std::io::BufRead;
    let sb = Sandbox::new();
    // 2000 command lines, far more than a pipe holds: the writes after the reader has gone fail.
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/paper.toml");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_llpm"))
        .args(["experiment", "--list", "--out", "out"])
        .arg(&paper)
        .current_dir(sb.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains(" train --env car "), "{first}");
    // The reader is dropped here, as `| head -1` exits.
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("llpm experiment --list did not end within 60 s of its reader closing");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(141), "{stderr}");
    assert!(!stderr.contains("internal error"), "{stderr}");
}

#[test]
fn bad_grid_files_are_refused_naming_the_file_and_key() {
    let sb = Sandbox::new();
    let good = "envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\nseeds = [1]\n";
    let cases = [
        (format!("{good}seed = 3\n"), "unknown field `seed`"),
        (good.replace("\"llpm\"", "\"lpm\""), "`methods`: unknown method \"lpm\", expected one of llpm, llpm-paper, gaifo, quadratic, lyap-risk, true-reward"),
        (good.replace("\"car\"", "\"cart\""), "`envs`: unknown env \"cart\""),
        (good.replace("[2]", "[]"), "`trajectories`: empty list"),
        (format!("{good}[variants.v]\nmethods = []\n"), "`variants.v.methods`: empty list"),
        (format!("{good}[steps]\nacrobot = 10\n"), "`steps.acrobot`"),
        (format!("{good}set = [\"ppo.lrr=1\"]\n"), "`set`"),
    ];
    for (text, expected) in cases {
        sb.write("bad.toml", &text);
        let run = sb.llpm(&["experiment", "bad.toml", "--out", "out"]);
        let err = run.failed();
        assert!(err.contains("bad.toml"), "{err}");
        assert!(err.contains(expected), "expected {expected:?} in {err}");
        assert!(!sb.join("out").exists(), "nothing runs from a bad grid");
    }
    let run = sb.llpm(&["report", "nothing-here"]);
    assert!(run.failed().contains("nothing-here"), "{}", run.stderr);
}
