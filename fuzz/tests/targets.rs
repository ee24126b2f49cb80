//! Every target, 2,000 inputs with seed 0, through the `llpm-fuzz` binary.
//!
//! Every target listed in `STRICT` (all of them, now that the decoders they found panics in
//! are fixed) must find nothing; a new target may start outside it while its findings are
//! being fixed.

use std::process::Command;

use llpm_fuzz::targets::NAMES;

/// Targets whose every panic, abort or hang fails this test.
const STRICT: [&str; 5] = ["rollout", "rollout-header", "policy", "npz", "weights"];

/// Panics, deaths and hangs of a summary.
fn findings_of(count: &dyn Fn(&str) -> u64) -> u64 {
    count("panics") + count("died") + count("hangs")
}

#[test]
fn every_target_runs_2000_inputs_and_the_strict_ones_find_nothing() {
    let crashes = tempfile::tempdir().expect("a temp dir");
    for name in NAMES {
        let out = Command::new(env!("CARGO_BIN_EXE_llpm-fuzz"))
            .args(["--target", name, "--inputs", "2000", "--seed", "0"])
            .arg("--crashes")
            .arg(crashes.path())
            .output()
            .expect("llpm-fuzz runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let summary = stdout
            .lines()
            .find(|l| l.starts_with(&format!("{name} [")))
            .unwrap_or_else(|| {
                panic!(
                    "{name}: no summary; stderr: {}",
                    String::from_utf8_lossy(&out.stderr)
                )
            });
        println!("{summary}");
        let count = |key: &str| -> u64 {
            summary
                .split_whitespace()
                .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("{name}: no {key} in `{summary}`"))
        };
        assert_eq!(count("inputs"), 2000, "{summary}");
        // The mutations must reach past the decoder's first checks: a target whose every
        // input is rejected fuzzes nothing but its magic number.
        let accepted = count("accepted");
        assert!(
            accepted >= 20,
            "{name}: only {accepted} of 2000 inputs accepted, so the mutations do not reach the code past the first checks: {summary}"
        );
        assert_eq!(
            count("rejected") + accepted + findings_of(&count),
            2000,
            "{summary}"
        );
        let findings = findings_of(&count);
        if STRICT.contains(&name) {
            assert_eq!(
                findings,
                0,
                "{summary}\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        } else if findings > 0 {
            println!("  ({name} is not strict yet: {findings} findings, not a failure)");
        }
    }
}

#[test]
fn every_kept_regression_replays_without_a_panic_or_an_abort() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("regressions");
    let mut replayed = 0;
    for entry in std::fs::read_dir(&dir).expect("fuzz/regressions") {
        let path = entry.expect("a directory entry").path();
        if path.extension().is_none_or(|e| e != "bin") {
            continue;
        }
        let out = Command::new(env!("CARGO_BIN_EXE_llpm-fuzz"))
            .arg("--replay")
            .arg(&path)
            .output()
            .expect("llpm-fuzz runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && (stdout.contains("rejected") || stdout.contains("accepted")),
            "{}: {:?}\n{stdout}\n{}",
            path.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        replayed += 1;
    }
    assert!(
        replayed >= 8,
        "only {replayed} regressions in {}",
        dir.display()
    );
}
