//! The tests' own Python: a virtual environment under the build's target directory
//! (`<target>/py-venv`), made on first use from the machine's `python3` with pinned numpy and
//! mcap, and reused afterwards. So `cargo test` needs nothing but `python3` on the machine.
//! Shared by the root tests and `transport/tests` (included by path); std only.

#![allow(dead_code)]

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The packages the tests use, pinned: numpy (to read the datasets llpm writes, and the
/// numpy policy runner), mcap (the official MCAP reader) and eclipse-zenoh (the Python Zenoh
/// of `tools/car_bridge.py`, the simulated car that `llpm car --backend zenoh` drives;
/// 1.10.0 speaks the protocol of the Rust zenoh 1.10 llpm links).
pub const PY_PACKAGES: [&str; 3] = ["numpy==2.2.6", "mcap==1.3.1", "eclipse-zenoh==1.10.0"];

/// The target directory of the running test binary (`<target>/<profile>/deps/<test>`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    exe.ancestors()
        .nth(3)
        .expect("a test binary lives in <target>/<profile>/deps")
        .to_path_buf()
}

/// The python3 of the tests' virtual environment, creating it if needed (under a file lock,
/// so that parallel tests and test binaries make it once).
///
/// # Panics
/// With the command and its output if python3 is missing or the environment cannot be made
/// (for example without access to the package index on the first run).
pub fn python3() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| venv("py-venv", &PY_PACKAGES))
}

/// The python3 of the virtual environment `<target>/NAME` with `packages` (pinned)
/// installed: made from the machine's `python3` on first use, under the file lock
/// `<target>/NAME.lock`, and made again only when the package list changes. The lock is held
/// until this returns.
///
/// # Panics
/// As [`python3`].
pub fn venv(name: &str, packages: &[&str]) -> PathBuf {
    let target = target_dir();
    let venv = target.join(name);
    let python = venv.join("bin").join("python3");
    let stamp = venv.join("llpm-packages.txt");
    let want = packages.join("\n");
    std::fs::create_dir_all(&target).expect("creating the target directory");
    let lock = File::create(target.join(format!("{name}.lock"))).expect("creating the venv lock");
    lock.lock().expect("locking the venv lock");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(want.as_str()) && python.exists() {
        return python;
    }
    eprintln!("making the tests' Python environment {venv:?} ({want})");
    run(Command::new("python3")
        .args(["-m", "venv", "--clear"])
        .arg(&venv));
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(packages));
    std::fs::write(&stamp, &want).expect("writing the environment's stamp");
    python
}

/// Runs `cmd`, returning its stdout.
///
/// # Panics
/// With the command and its output if it cannot start or fails.
pub fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("the tests need python3 on PATH: running {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
