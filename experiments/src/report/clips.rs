//! The report's clips: for each env, one episode of its best finished run's policy (the
//! highest normalized score; the first such run in the report's order), drawn by
//! `llpm eval --video`'s writer into `clip_ENV.gif` beside report.md, small (200 pixels, a
//! frame every few steps, at most about 100 frames), and the section of report.md that
//! shows them. Runs without a policy file (a grid's record keeps none) give no clip, and
//! without any clip the section is empty.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use llpm_core::episodes::EpisodePolicy;
use llpm_core::eval::load_policy;
use llpm_core::video::{write_video, VideoOptions};
use llpm_sim::{AnyEnv, EnvConfig};

use super::aggregate::{env_rank, RunRecord};

/// Frame side of a clip (pixels), and about how many frames it has at most.
const CLIP_SIZE_PX: usize = 200;
const CLIP_FRAMES: usize = 100;

/// Writes a clip per env into `dir`; returns report.md's section and the files written.
pub fn clips(runs: &[RunRecord], dir: &Path) -> (String, Vec<PathBuf>) {
    let mut envs: Vec<&str> = runs.iter().map(|r| r.env.as_str()).collect();
    envs.sort_by_key(|e| (env_rank(e), *e));
    envs.dedup();
    let mut rows = String::new();
    let mut files = Vec::new();
    for env in envs {
        let best = runs
            .iter()
            .filter(|r| r.env == env && r.status() == "finished")
            .filter(|r| r.dir.join("policy.safetensors").is_file())
            .filter_map(|r| r.score().map(|s| (s, r)))
            .fold(None::<(f64, &RunRecord)>, |best, (s, r)| match best {
                Some((b, _)) if b >= s => best,
                _ => Some((s, r)),
            });
        let Some((score, run)) = best else {
            continue;
        };
        let path = dir.join(format!("clip_{env}.gif"));
        match clip(run, &path) {
            Ok((frames, every)) => {
                let name = path
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                rows += &format!(
                    "| {env} | `{}` | {score:.3} | {frames} frames, 1 per {every} steps | [![{env}]({name})]({name}) |\n",
                    run.dir.display()
                );
                files.push(path);
            }
            Err(e) => tracing::warn!("no clip of {env}: {e:#}"),
        }
    }
    if rows.is_empty() {
        return (String::new(), files);
    }
    let section = format!(
        "\n## Episode clips\n\nEpisode 0 of seed 0 of each env's best run (`llpm eval --env ENV --policy RUN/policy.safetensors --video clip.gif` draws it whole):\n\n| env | run | score | clip | |\n|---|---|---|---|---|\n{rows}"
    );
    (section, files)
}

/// One episode of `run`'s policy into `path`: the frames written and the steps per frame.
fn clip(run: &RunRecord, path: &Path) -> Result<(usize, usize)> {
    let config = run.dir.join("config.toml");
    let text = std::fs::read_to_string(&config).with_context(|| format!("reading {config:?}"))?;
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("parsing {config:?}"))?;
    let env_table = table
        .get("env")
        .cloned()
        .with_context(|| format!("{config:?} has no [env] table"))?;
    let env_config: EnvConfig = env_table
        .try_into()
        .with_context(|| format!("{config:?}: [env]"))?;
    let env = AnyEnv::from_config(&env_config).with_context(|| format!("{config:?}: [env]"))?;
    let spec = llpm_sim::Env::spec(&env);
    let policy = load_policy(&run.dir.join("policy.safetensors"), spec)?;
    let every = spec.max_episode_steps.div_ceil(CLIP_FRAMES).max(1);
    let options = VideoOptions {
        episodes: 1,
        size_px: CLIP_SIZE_PX,
        every,
    };
    let written = write_video(&env, EpisodePolicy::Trained(&policy), 0, path, &options)?;
    Ok((written.frames, every))
}
