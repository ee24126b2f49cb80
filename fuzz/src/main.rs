//! `llpm-fuzz`: runs one target's inputs, or replays one saved input.
//!
//! ```text
//! cargo run --release -p llpm-fuzz -- --target rollout --inputs 1000000 --seed 0 [--mem-mib 2048]
//! cargo run --release -p llpm-fuzz -- --target rollout --replay fuzz/crashes/rollout-….bin
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use llpm_fuzz::{driver, targets, Options};

/// Fuzz one of llpm's decoders.
#[derive(Debug, Parser)]
#[command(name = "llpm-fuzz")]
struct Args {
    /// The target (one of: rollout, rollout-header, policy, npz); a replay without it takes
    /// the target from the file name.
    #[arg(long)]
    target: Option<String>,
    /// Inputs to run.
    #[arg(long, default_value_t = 100_000)]
    inputs: u64,
    /// Seed of the mutations.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Address-space limit of the process running the target, in MiB.
    #[arg(long, default_value_t = 2048)]
    mem_mib: u64,
    /// Seconds without a finished input after which the input counts as a hang.
    #[arg(long, default_value_t = 10)]
    timeout_s: u64,
    /// Where findings are written.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/crashes"))]
    crashes: PathBuf,
    /// Print how often each rejection reason came up.
    #[arg(long)]
    reasons: bool,
    /// Write the target's seed inputs into this directory (`<target>-seed-<k>.bin`) and stop.
    #[arg(long)]
    write_seeds: Option<PathBuf>,
    /// Run this one saved input in-process and print what the target made of it.
    #[arg(long)]
    replay: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("llpm-fuzz: {err}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<ExitCode, String> {
    let name = match (&args.target, &args.replay) {
        (Some(name), _) => name.clone(),
        (None, Some(file)) => {
            target_of(file).ok_or("cannot tell the target from the file name; pass --target")?
        }
        (None, None) => {
            return Err(format!(
                "--target is required (one of {})",
                targets::NAMES.join(", ")
            ))
        }
    };
    let scratch = scratch_dir();
    std::fs::create_dir_all(&scratch).map_err(|e| format!("{}: {e}", scratch.display()))?;
    let result = (|| {
        let mut target = targets::by_name(&name, &scratch).ok_or_else(|| {
            format!(
                "unknown target `{name}`, expected one of {}",
                targets::NAMES.join(", ")
            )
        })?;
        if let Some(dir) = &args.write_seeds {
            let io = |e: std::io::Error| format!("{}: {e}", dir.display());
            std::fs::create_dir_all(dir).map_err(io)?;
            for (k, seed) in target.seeds().iter().enumerate() {
                std::fs::write(dir.join(format!("{name}-seed-{k}.bin")), seed).map_err(io)?;
            }
            return Ok(ExitCode::SUCCESS);
        }
        if let Some(file) = &args.replay {
            let outcome = driver::replay(target.as_mut(), file, args.mem_mib)
                .map_err(|e| format!("{}: {e}", file.display()))?;
            println!("{outcome}");
            return Ok(ExitCode::SUCCESS);
        }
        let options = Options {
            inputs: args.inputs,
            seed: args.seed,
            mem_mib: args.mem_mib,
            timeout_s: args.timeout_s,
            crashes: args.crashes.clone(),
            reasons: args.reasons,
        };
        let summary = driver::run(target.as_mut(), &options).map_err(|e| e.to_string())?;
        println!("{summary}");
        Ok(if summary.findings() == 0 {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        })
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// The longest target name the file's name starts with, followed by `-`.
fn target_of(file: &Path) -> Option<String> {
    let stem = file.file_name()?.to_str()?;
    targets::NAMES
        .iter()
        .filter(|name| stem.starts_with(&format!("{name}-")))
        .max_by_key(|name| name.len())
        .map(|name| name.to_string())
}

/// A directory for targets that read files: RAM-backed when `/dev/shm` exists.
fn scratch_dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    base.join(format!("llpm-fuzz-{}", std::process::id()))
}
