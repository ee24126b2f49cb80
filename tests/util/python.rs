//! The tests' own Python: a virtual environment under the build's target directory
//! (`<target>/py-venv`), made on first use from the machine's `python3` with pinned numpy and
//! mcap, and reused afterwards. So `cargo test` needs nothing but `python3` on the machine.
//! Shared by the root tests and `transport/tests` (included by path); std only.

#![allow(dead_code)]

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};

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
/// installed: made from the machine's `python3` (3.11 or newer) on first use, under the file
/// lock `<target>/NAME.lock`, and made again only when the package list changes. The lock is
/// held until this returns. pip honours `PIP_FIND_LINKS` and `PIP_NO_INDEX`: the offline route
/// is a wheelhouse of the pinned packages (README, "Tests offline").
///
/// # Panics
/// With one message naming what is missing (python3, its venv module, or the packages: the
/// first run downloads them) and, the first time in a test binary, pip's own last lines; a
/// later call for the same environment in the same binary panics with the short message only.
pub fn venv(name: &str, packages: &[&str]) -> PathBuf {
    static FAILED: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());
    if let Some((_, why)) = FAILED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .find(|(n, _)| n == name)
    {
        panic!("{why} (as reported above)");
    }
    match make_venv(name, packages) {
        Ok(python) => python,
        Err((why, detail)) => {
            FAILED
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((name.to_owned(), why.clone()));
            panic!("{why}\n{detail}");
        }
    }
}

/// [`venv`]'s work; an error is (what is missing, the tool's last lines).
fn make_venv(name: &str, packages: &[&str]) -> Result<PathBuf, (String, String)> {
    let target = target_dir();
    let venv = target.join(name);
    let python = venv.join("bin").join("python3");
    let stamp = venv.join("llpm-packages.txt");
    let want = packages.join("\n");
    std::fs::create_dir_all(&target).expect("creating the target directory");
    let lock = File::create(target.join(format!("{name}.lock"))).expect("creating the venv lock");
    lock.lock().expect("locking the venv lock");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(want.as_str()) && python.exists() {
        return Ok(python);
    }
    let version = Command::new("python3")
        .args(["-c", "import sys; print('%d.%d' % sys.version_info[:2])"])
        .output()
        .map_err(|e| {
            (
                format!("the tests need python3 (3.11 or newer) on PATH: {e}"),
                String::new(),
            )
        })?;
    let version = String::from_utf8_lossy(&version.stdout).trim().to_owned();
    let numbers: Vec<u32> = version.split('.').filter_map(|n| n.parse().ok()).collect();
    if numbers.len() != 2 || (numbers[0], numbers[1]) < (3, 11) {
        return Err((
            format!("the tests need python3 3.11 or newer on PATH; found {version:?}"),
            String::new(),
        ));
    }
    eprintln!("making the tests' Python environment {venv:?} ({want})");
    let made = Command::new("python3")
        .args(["-m", "venv", "--clear"])
        .arg(&venv)
        .output()
        .expect("python3 ran a moment ago");
    if !made.status.success() {
        return Err((
            format!(
                "python3 {version} cannot make a virtual environment at {venv:?}: its venv module \
                 (and ensurepip) is missing (Debian, Ubuntu: apt-get install python3-venv)"
            ),
            last_lines(&made.stderr),
        ));
    }
    let installed = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(packages)
        .output()
        .expect("the new environment's python3");
    if !installed.status.success() {
        let offline = std::env::var_os("PIP_FIND_LINKS").is_none();
        return Err((
            format!(
                "pip could not install {} into {venv:?}{}",
                packages.join(" "),
                if offline {
                    ": the first test run downloads them from the Python package index; \
                     offline, point pip at a wheelhouse that holds them: PIP_FIND_LINKS=DIR \
                     PIP_NO_INDEX=1 (README, \"Tests offline\")"
                } else {
                    ": PIP_FIND_LINKS is set; does its wheelhouse hold all of them?"
                }
            ),
            last_lines(&installed.stderr),
        ));
    }
    std::fs::write(&stamp, &want).expect("writing the environment's stamp");
    Ok(python)
}

/// The last 12 lines of a tool's output, for a failure message.
fn last_lines(out: &[u8]) -> String {
    let text = String::from_utf8_lossy(out);
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(12)..].join("\n")
}

/// Installs a fresh build of the Python package at `package` (the repository's `python/`)
/// into the environment of `python`, without its dependencies (the environment has them
/// pinned); its cargo build goes to `<target>/py-pkg-cargo`, shared by every test that
/// installs it, and maturin is found on the environment's PATH.
///
/// # Panics
/// As [`run`].
pub fn install_llpm_package(python: &Path, package: &Path) {
    let bin = python.parent().expect("<venv>/bin/python3").to_path_buf();
    let mut paths = vec![bin];
    paths.extend(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    ));
    run(Command::new(python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--no-deps",
            "--no-build-isolation",
            "--force-reinstall",
        ])
        .arg(package)
        .env("PATH", std::env::join_paths(paths).expect("a PATH"))
        .env("CARGO_TARGET_DIR", target_dir().join("py-pkg-cargo")));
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
