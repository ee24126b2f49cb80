//! Helpers of the CLI tests: run the `llpm` binary in a temp dir with a bounded wait, read
//! CSV traces, call python3 with numpy.

#![allow(dead_code)]

mod ports;
pub mod python;
#[allow(unused_imports)] // not every test binary starts servers
pub use ports::{free_port, free_ports};
pub use python::python3;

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

/// Runs the tests' python3 (see [`python3`]) as `-c script args...` and returns its stdout.
pub fn python(script: &str, args: &[&Path]) -> String {
    python_args(&["-c".as_ref(), script.as_ref()], args)
}

/// Runs the python3 script file `path` (e.g. `tools/run_policy_numpy.py`) with `args`, as
/// [`python`].
pub fn python_file(path: &Path, args: &[&Path]) -> String {
    python_args(&[path.as_os_str()], args)
}

fn python_args(first: &[&std::ffi::OsStr], args: &[&Path]) -> String {
    let out = Command::new(python3())
        .args(first)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running the tests' python3: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "python3 failed: {stderr}");
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// Parses a JSON document, panicking with it on error.
pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}):\n{text}"))
}

/// An `llpm` process running in the background: its output is collected as it comes, it can
/// be waited for with a bound, and it is killed (with its actor children) if the test ends
/// first.
pub struct Background {
    child: Option<Child>,
    name: String,
    stdout: std::sync::Arc<std::sync::Mutex<String>>,
    stderr: std::sync::Arc<std::sync::Mutex<String>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

fn drain_into<R: Read + Send + 'static>(
    mut pipe: R,
    into: std::sync::Arc<std::sync::Mutex<String>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = pipe.read(&mut buf) {
            if n == 0 {
                break;
            }
            into.lock()
                .unwrap()
                .push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    })
}

impl Sandbox {
    /// Starts `llpm args...` in the dir without waiting for it.
    pub fn spawn_llpm<S: AsRef<std::ffi::OsStr>>(&self, args: &[S]) -> Background {
        self.spawn_llpm_with_env(args, &[])
    }

    /// [`Self::spawn_llpm`] with extra environment variables.
    pub fn spawn_llpm_with_env<S: AsRef<std::ffi::OsStr>>(
        &self,
        args: &[S],
        envs: &[(&str, &str)],
    ) -> Background {
        self.spawn_program(Path::new(env!("CARGO_BIN_EXE_llpm")), args, envs)
    }

    /// Starts `program args...` in the dir (with `CI=1`) without waiting for it.
    pub fn spawn_program<S: AsRef<std::ffi::OsStr>>(
        &self,
        program: &Path,
        args: &[S],
        envs: &[(&str, &str)],
    ) -> Background {
        let mut child = Command::new(program)
            .args(args)
            .envs(envs.iter().copied())
            .current_dir(self.path())
            .env("CI", "1")
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawning llpm");
        let stdout = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let stderr = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let readers = vec![
            drain_into(child.stdout.take().expect("piped"), stdout.clone()),
            drain_into(child.stderr.take().expect("piped"), stderr.clone()),
        ];
        Background {
            child: Some(child),
            name: args
                .iter()
                .map(|a| a.as_ref().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(" "),
            stdout,
            stderr,
            readers,
        }
    }
}

impl Background {
    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("running").id()
    }

    /// True while the process has not exited.
    pub fn is_running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Everything printed to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Waits until `find` returns `Some` on the stderr printed so far; panics after `timeout`.
    pub fn wait_for<T>(
        &mut self,
        what: &str,
        timeout: Duration,
        find: impl Fn(&str) -> Option<T>,
    ) -> T {
        let start = Instant::now();
        loop {
            if let Some(found) = find(&self.stderr()) {
                return found;
            }
            if let Some(status) = self
                .child
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten())
            {
                panic!(
                    "`llpm {}` exited ({status}) before {what}:\n{}",
                    self.name,
                    self.stderr()
                );
            }
            assert!(
                start.elapsed() < timeout,
                "`llpm {}`: no {what} within {timeout:?}:\n{}",
                self.name,
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The run id that `llpm train` logs when its actor processes start.
    pub fn run_id(&mut self) -> String {
        self.wait_for("run id in the log", TIMEOUT, |err| {
            let at = err.find("(run ")? + 5;
            let id = err.get(at..at + 16)?;
            id.chars()
                .all(|c| c.is_ascii_hexdigit())
                .then(|| id.to_string())
        })
    }

    /// Process ids of the direct children (the actor processes of a learner).
    pub fn children(&self) -> Vec<u32> {
        let pid = self.pid();
        let path = format!("/proc/{pid}/task/{pid}/children");
        std::fs::read_to_string(&path)
            .unwrap_or_default()
            .split_whitespace()
            .filter_map(|p| p.parse().ok())
            .collect()
    }

    /// Sends `signal` (e.g. "KILL", "INT") to the process.
    pub fn signal(&self, signal: &str) {
        kill(self.pid(), signal);
    }

    /// Waits for the process to exit within `timeout` and returns its output.
    pub fn finish(mut self, timeout: Duration) -> Run {
        let mut child = self.child.take().expect("running");
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().expect("waiting for llpm") {
                break status;
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "`llpm {}` did not exit within {timeout:?}:\n{}",
                    self.name,
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // Actor children inherit the pipes: do not wait for them forever.
        let deadline = Instant::now() + Duration::from_secs(20);
        for r in self.readers.drain(..) {
            while !r.is_finished() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            if r.is_finished() {
                let _ = r.join();
            }
        }
        Run {
            code: status.code(),
            stdout: self.stdout.lock().unwrap().clone(),
            stderr: self.stderr(),
        }
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let pid = child.id();
            let path = format!("/proc/{pid}/task/{pid}/children");
            let kids = std::fs::read_to_string(path).unwrap_or_default();
            let _ = child.kill();
            let _ = child.wait();
            for kid in kids.split_whitespace() {
                if let Ok(kid) = kid.parse() {
                    kill(kid, "KILL");
                }
            }
        }
    }
}

/// `kill -SIGNAL pid`.
pub fn kill(pid: u32, signal: &str) {
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .status()
        .expect("running kill");
    assert!(status.success(), "kill -{signal} {pid} failed");
}

/// Runs tools/mcap_check.py on `file` with `--expect TOPIC=COUNT` for each of `expect` and
/// returns its JSON summary ({topic: count}).
pub fn mcap_check(file: &Path, expect: &[(&str, usize)]) -> serde_json::Value {
    mcap_check_with(file, expect, false)
}

/// As [`mcap_check`]; `unfinished` accepts a file without its summary (a crashed writer),
/// counting the messages of its complete chunks.
pub fn mcap_check_with(
    file: &Path,
    expect: &[(&str, usize)],
    unfinished: bool,
) -> serde_json::Value {
    let script = repo_root().join("tools/mcap_check.py");
    let mut cmd = Command::new(python3());
    cmd.arg(&script).arg(file);
    if unfinished {
        cmd.arg("--allow-unfinished");
    }
    for (topic, n) in expect {
        cmd.arg("--expect").arg(format!("{topic}={n}"));
    }
    let out = cmd.output().expect("running python3 tools/mcap_check.py");
    assert!(
        out.status.success(),
        "tools/mcap_check.py {file:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "tools/mcap_check.py printed no JSON ({e}):\n{}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}
