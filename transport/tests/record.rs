//! The official Python `mcap` reader reads what the recorder writes, finished or not.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use llpm_transport::record::{now_ns, Recorder};
use serde_json::json;

const CHECK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tools/mcap_check.py");

/// A path in cargo's temp dir for integration tests (kept after the run for inspection).
fn temp_path(name: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("record-{name}.mcap"));
    let _ = std::fs::remove_file(&path);
    path
}

/// The tests' own Python environment, with the official mcap reader (see the root's
/// `tests/util/python.rs`).
#[path = "../../tests/util/python.rs"]
mod python;

/// Fails (never skips) when the tests' Python cannot import the mcap reader.
fn require_python_mcap() {
    let out = Command::new(python::python3())
        .args(["-c", "import mcap.reader, mcap.stream_reader"])
        .output()
        .expect("running the tests' python3");
    assert!(
        out.status.success(),
        "the tests' Python has no mcap reader: {}",
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

fn check(file: &Path, args: &[&str]) -> Output {
    Command::new(python::python3())
        .arg(CHECK)
        .arg(file)
        .args(args)
        .output()
        .expect("run python3 tools/mcap_check.py")
}

/// Runs the check, asserts success and returns its {topic: count}.
fn check_ok(file: &Path, args: &[&str]) -> serde_json::Value {
    let out = check(file, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "mcap_check.py {args:?} failed: {stderr}"
    );
    serde_json::from_slice(&out.stdout).expect("mcap_check.py prints JSON")
}

/// Writes 5 messages on /obs and 3 on /act, flushing after the first 4 and 2 and at no other
/// time: the automatic flush (after 1 s by default) is pushed out of reach, so that a slow
/// machine cannot flush the last two messages, or split the first chunk, by itself.
fn record(path: &Path) -> Recorder {
    let mut rec = Recorder::create(path, "llpm").expect("create");
    rec.set_flush_interval(Duration::from_secs(24 * 3600));
    let schema = json!({"type": "object", "properties": {"step": {"type": "integer"}}});
    let obs = rec.channel("/obs", "Obs", &schema).expect("obs");
    let act = rec.channel("/act", "Act", &schema).expect("act");
    for step in 0..4 {
        rec.write(obs, now_ns(), &json!({"step": step}))
            .expect("obs");
    }
    for step in 0..2 {
        rec.write(act, now_ns(), &json!({"step": step}))
            .expect("act");
    }
    rec.flush().expect("flush");
    rec.write(obs, now_ns(), &json!({"step": 4})).expect("obs");
    rec.write(act, now_ns(), &json!({"step": 2})).expect("act");
    rec
}

#[test]
fn python_mcap_reads_finished_and_crashed_recordings() {
    require_python_mcap();

    let finished = temp_path("finished");
    record(&finished).finish().expect("finish");
    let counts = check_ok(&finished, &["--expect", "/obs=5", "--expect", "/act=3"]);
    assert_eq!(counts, json!({"/obs": 5, "/act": 3}));
    let wrong = check(&finished, &["--expect", "/obs=6"]);
    assert!(!wrong.status.success(), "a wrong expected count must fail");
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("/obs"));

    let crashed = temp_path("crashed");
    std::mem::forget(record(&crashed)); // a crash: the last 2 messages were not flushed
    let counts = check_ok(
        &crashed,
        &[
            "--allow-unfinished",
            "--expect",
            "/obs=4",
            "--expect",
            "/act=2",
        ],
    );
    assert_eq!(counts, json!({"/obs": 4, "/act": 2}));
    let strict = check(&crashed, &[]);
    assert!(
        !strict.status.success(),
        "an unfinished file fails without --allow-unfinished"
    );

    // Killed in the middle of writing a chunk: cut the finished file inside its second chunk.
    let bytes = std::fs::read(&finished).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("indexed");
    assert_eq!(
        summary.chunk_indexes.len(),
        2,
        "the explicit flush and finish make one chunk each"
    );
    let second_chunk = &summary.chunk_indexes[1];
    let cut_at = second_chunk.chunk_start_offset + second_chunk.chunk_length / 2;
    let cut = temp_path("cut");
    std::fs::write(&cut, &bytes[..cut_at as usize]).expect("write cut file");
    let counts = check_ok(&cut, &["--allow-unfinished", "--expect", "/obs=4"]);
    assert_eq!(counts, json!({"/obs": 4, "/act": 2}));
}
