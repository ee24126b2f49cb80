//! Stage 1 of a training run: the run directory — its files' names, the resolved config, and
//! the expert demonstrations (state only) the run learns from.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use llpm_proxy::{DatasetFormat, ExpertDataset};
use llpm_sim::{AnyEnv, Env, EnvSpec};

use crate::config::RunConfig;
use crate::expert::demonstrations;
use crate::files::write_atomic;

/// Where the expert trajectories of a new run come from.
#[derive(Debug, Clone)]
pub enum ExpertSource {
    /// A dataset written by `llpm expert` (a directory, or an NPZ/CSV file).
    Path(PathBuf),
    /// Run the env's built-in expert.
    BuiltIn,
}

/// Where a run starts from.
#[derive(Debug, Clone)]
pub enum Start {
    /// A new run with expert data from this source.
    New(ExpertSource),
    /// Continue the run in `run_dir` from `checkpoints/latest.safetensors` (its config,
    /// expert data and proxy are read from the run directory).
    Resume,
}

/// The files of a run directory.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The directory.
    pub root: PathBuf,
}

impl RunDir {
    /// The run directory at `root`.
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
        }
    }

    /// A file or folder of the run.
    pub fn join(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// `config.toml`: the resolved run config.
    pub fn config(&self) -> PathBuf {
        self.join("config.toml")
    }

    /// `expert/observations.npz`: the demonstrations the run learns from.
    pub fn expert(&self) -> PathBuf {
        self.join("expert/observations.npz")
    }

    /// `proxy.safetensors`: the fitted reward model.
    pub fn proxy(&self) -> PathBuf {
        self.join("proxy.safetensors")
    }

    /// `checkpoints/latest.safetensors`.
    pub fn checkpoint(&self) -> PathBuf {
        checkpoint_path(&self.root)
    }

    /// `metrics.csv`.
    pub fn metrics(&self) -> PathBuf {
        self.join("metrics.csv")
    }

    /// `summary.json`: written last, when the run has finished.
    pub fn summary(&self) -> PathBuf {
        self.join("summary.json")
    }
}

/// The exit status of `llpm train` on a run directory another process holds, or where a new
/// run would overwrite a finished one (`EX_TEMPFAIL`; nothing was written): `llpm experiment`
/// skips such a cell instead of failing it.
pub const BUSY_EXIT_CODE: u8 = 75;

/// A new run was asked for in a run directory that holds a finished one (its `summary.json`):
/// it would overwrite that run's config, demonstrations and policy. (`--resume` continues a
/// finished run to a larger budget.)
#[derive(Debug, thiserror::Error)]
#[error(
    "run directory {0:?} holds a finished run ({1:?} exists); a new run there would overwrite \
     it: choose another --run-dir, continue it with `llpm train --resume`, or move it away to \
     train it again"
)]
pub struct RunDirFinished(pub PathBuf, pub PathBuf);

/// Another `llpm train` holds the run directory's lock.
#[derive(Debug, thiserror::Error)]
#[error(
    "run directory {0:?} is in use by another llpm train (it holds the lock on {1:?}); \
     wait for it or choose another --run-dir"
)]
pub struct RunDirBusy(pub PathBuf, pub PathBuf);

/// The exclusive lock a training holds on its run directory for its whole life, so that two
/// processes (two grids over one `--out`, a scheduler that starts a cell twice) never write
/// one run at once. Released when dropped or when the process ends, however it ends.
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

impl RunDir {
    /// Creates the directory and takes its lock (`lock`, an empty file).
    ///
    /// # Errors
    /// [`RunDirBusy`] when another process holds it; I/O failures with the file named.
    pub fn lock(&self) -> Result<RunLock> {
        std::fs::create_dir_all(&self.root).with_context(|| format!("creating {:?}", self.root))?;
        let path = self.join("lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {path:?}"))?;
        match file.try_lock() {
            Ok(()) => Ok(RunLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => {
                Err(RunDirBusy(self.root.clone(), path).into())
            }
            Err(std::fs::TryLockError::Error(e)) => {
                Err(anyhow::Error::new(e).context(format!("locking {path:?}")))
            }
        }
    }
}

/// The checkpoint of a run directory.
pub fn checkpoint_path(run_dir: &Path) -> PathBuf {
    run_dir.join("checkpoints/latest.safetensors")
}

/// What stage 1 leaves for the next: the env and the demonstrations.
pub struct Prepared {
    /// The run's env (a prototype: the actors build their own).
    pub env: AnyEnv,
    /// Its spec.
    pub spec: EnvSpec,
    /// The expert demonstrations.
    pub dataset: ExpertDataset,
}

/// Creates the run directory, writes the resolved config (a new run) and gets the expert
/// demonstrations: from the run directory when resuming, else from `start`'s source, saved
/// into the run directory.
///
/// # Errors
/// An invalid config, unreadable or misshapen expert data, or I/O failures, with the file
/// named.
pub fn prepare(config: &RunConfig, start: &Start, dir: &RunDir) -> Result<Prepared> {
    config.validate()?;
    // Checked under the lock: another process (a second grid over one --out) may have finished
    // this run since whoever started this one looked.
    if matches!(start, Start::New(_)) && dir.summary().exists() {
        return Err(RunDirFinished(dir.root.clone(), dir.summary()).into());
    }
    for folder in [dir.root.clone(), dir.join("checkpoints")] {
        std::fs::create_dir_all(&folder).with_context(|| format!("creating {folder:?}"))?;
    }
    if let Start::New(_) = start {
        let resolved = toml::to_string(config).context("serialising the resolved config")?;
        write_atomic(dir.config(), |w| w.write_all(resolved.as_bytes()))?;
    }
    let env = AnyEnv::from_config(&config.env).context("building the env")?;
    let spec = env.spec().clone();
    let k = config.train.trajectories;
    let saved = dir.expert();
    let dataset = match start {
        Start::Resume => ExpertDataset::read(&saved)
            .with_context(|| format!("reading the run's expert data {saved:?}"))?,
        Start::New(ExpertSource::BuiltIn) => {
            demonstrations(&env, config.seed, k, config.train.expert_failures, || {})?.0
        }
        Start::New(ExpertSource::Path(path)) => {
            let all = crate::expert::read_expert(path, &spec)?;
            all.take_trajectories(k)
                .with_context(|| format!("taking {k} trajectories of {path:?}"))?
        }
    };
    if let Start::New(_) = start {
        std::fs::create_dir_all(dir.join("expert"))?;
        dataset.write(&saved, DatasetFormat::Npz, &spec.obs_names)?;
    }
    Ok(Prepared { env, spec, dataset })
}
