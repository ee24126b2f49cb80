//! Helpers of the CLI tests: run the `llpm` binary in a temp dir with a bounded wait, read
//! CSV traces, call python3 with numpy.

#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long one `llpm` invocation may take before the test fails.
pub const TIMEOUT: Duration = Duration::from_secs(120);

/// The repository root (where `configs/` lives).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A temp dir to run `llpm` in; removed on drop.
pub struct Sandbox {
    dir: tempfile::TempDir,
}

/// The result of one `llpm` run.
#[derive(Debug)]
pub struct Run {
    /// Exit code (`None` if killed by a signal).
    pub code: Option<i32>,
    /// Everything printed to stdout.
    pub stdout: String,
    /// Everything printed to stderr.
    pub stderr: String,
}

impl Run {
    /// Panics with the output unless the run succeeded; returns stdout.
    pub fn ok(&self) -> &str {
        assert_eq!(
            self.code,
            Some(0),
            "llpm failed:\n{}\n{}",
            self.stdout,
            self.stderr
        );
        &self.stdout
    }

    /// Panics unless the run failed with a non-zero exit code; returns stderr.
    pub fn failed(&self) -> &str {
        assert!(
            matches!(self.code, Some(c) if c != 0),
            "llpm should have failed, got {:?}:\n{}\n{}",
            self.code,
            self.stdout,
            self.stderr
        );
        &self.stderr
    }
}

/// Kills the child if the test panics while it runs.
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Sandbox {
    /// A fresh, empty temp dir.
    pub fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("creating a temp dir"),
        }
    }

    /// The dir's path.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// `path()/name`.
    pub fn join(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes `text` to `path()/name` and returns the path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.join(name);
        std::fs::write(&path, text).expect("writing a test file");
        path
    }

    /// Runs `llpm args...` in the dir (with `CI=1`, so no progress bars), waiting at most
    /// [`TIMEOUT`].
    pub fn llpm<S: AsRef<std::ffi::OsStr>>(&self, args: &[S]) -> Run {
        self.llpm_with_env(&[], args)
    }

    /// As [`Sandbox::llpm`], with extra environment variables (e.g. `RAYON_NUM_THREADS`).
    pub fn llpm_with_env<S: AsRef<std::ffi::OsStr>>(
        &self,
        vars: &[(&str, &str)],
        args: &[S],
    ) -> Run {
        let child = Command::new(env!("CARGO_BIN_EXE_llpm"))
            .args(args)
            .current_dir(self.path())
            .env("CI", "1")
            .env_remove("RUST_LOG")
            .envs(vars.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawning llpm");
        let mut child = KillOnDrop(child);
        // Drain the pipes on threads so a chatty child cannot block on a full pipe.
        let mut out = child.0.stdout.take().expect("piped stdout");
        let mut err = child.0.stderr.take().expect("piped stderr");
        let out = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        let err = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        let shown: Vec<String> = args
            .iter()
            .map(|a| a.as_ref().to_string_lossy().into_owned())
            .collect();
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.0.try_wait().expect("waiting for llpm") {
                break status;
            }
            assert!(
                start.elapsed() < TIMEOUT,
                "llpm {shown:?} did not exit within {TIMEOUT:?}"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        Run {
            code: status.code(),
            stdout: out.join().expect("stdout reader"),
            stderr: err.join().expect("stderr reader"),
        }
    }
}

/// A CSV file as its header and its rows of cells.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {path:?}: {e}"));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or_else(|| panic!("{path:?} is empty"))
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// The columns of a CSV table whose names start with `prefix`, parsed as f32, row by row.
pub fn columns_f32(header: &[String], rows: &[Vec<String>], prefix: &str) -> Vec<Vec<f32>> {
    let idx: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with(prefix))
        .collect();
    assert!(
        !idx.is_empty(),
        "no column starts with {prefix:?} in {header:?}"
    );
    rows.iter()
        .map(|r| {
            idx.iter()
                .map(|&i| r[i].parse().expect("a number"))
                .collect()
        })
        .collect()
}

/// Runs `python3 -c script args...` and returns its stdout; panics with a clear message if
/// python3 or numpy is missing (the tests require them, as CI installs them).
pub fn python(script: &str, args: &[&Path]) -> String {
    python_args(&["-c".as_ref(), script.as_ref()], args)
}

/// Runs the python3 script file `path` (e.g. `tools/run_policy_numpy.py`) with `args`, as
/// [`python`].
pub fn python_file(path: &Path, args: &[&Path]) -> String {
    python_args(&[path.as_os_str()], args)
}

fn python_args(first: &[&std::ffi::OsStr], args: &[&Path]) -> String {
    let out = Command::new("python3")
        .args(first)
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!("this test needs python3 with numpy (pip install numpy): running python3: {e}")
        });
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("No module named 'numpy'") {
        panic!("this test needs python3 with numpy: pip install numpy");
    }
    assert!(out.status.success(), "python3 failed: {stderr}");
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// Parses a JSON document, panicking with it on error.
pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}):\n{text}"))
}
