//! `llpm eval --video FILE.gif`: episodes drawn by [`llpm_sim::render`] (the drawing the
//! Python package's `render_mode="rgb_array"` returns), one frame per env step, written as an
//! animated GIF.
//!
//! The frames use the renderer's palette only, so each is stored exactly (an index per
//! pixel, the palette as the GIF's global colour table); each frame after the first stores
//! only the rectangle that changed (disposal "keep"). A frame lasts the env's control period
//! (at least 2 cs, GIF's shortest reliable delay: Hopper and Walker, 8 ms a step, play 2.5×
//! slower than real time). MP4 is not offered: no well-kept pure-Rust H.264 encoder exists
//! (the `openh264` crate compiles Cisco's C++ codec from source, and still needs an MP4
//! muxer), and these flat drawings compress well as GIF; `ffmpeg -i v.gif v.mp4` converts.
#![cfg(feature = "train")]

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use llpm_sim::render::{color, Canvas, Renderer};
use llpm_sim::{AnyEnv, Env};
use serde::Serialize;

use crate::episodes::{watch_episode, EpisodePolicy};

/// The `--video` options of `llpm eval`.
#[derive(Debug, Clone, Args)]
pub struct VideoArgs {
    /// Also draw the first episodes into an animated GIF, one frame per env step (`.gif`;
    /// MP4 is not offered: `ffmpeg -i FILE.gif FILE.mp4` converts).
    #[arg(long, value_name = "FILE.gif")]
    pub video: Option<PathBuf>,
    /// How many episodes (the first ones, back to back) `--video` draws.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub video_episodes: usize,
    /// Width and height of `--video`'s frames in pixels.
    #[arg(long, default_value_t = 400, value_name = "PIXELS")]
    pub video_size: usize,
}

/// How a clip is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VideoOptions {
    /// Episodes drawn, the first ones of the run.
    pub episodes: usize,
    /// Frame width and height (pixels).
    pub size_px: usize,
    /// A frame every `every` env steps (1: every step).
    pub every: usize,
}

/// What a written video holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VideoWritten {
    /// The file.
    pub path: PathBuf,
    /// Frames written.
    pub frames: usize,
    /// Env steps of the episodes drawn.
    pub steps: usize,
    /// Size of the file (bytes).
    pub bytes: u64,
}

/// Runs `llpm eval`'s `--video`, if asked for: the first episodes of `policy` on `env` with
/// the run's `seed` (episode `k` exactly as `llpm eval` ran it).
///
/// # Errors
/// As [`write_video`].
pub fn run(
    args: &VideoArgs,
    env: &AnyEnv,
    policy: EpisodePolicy<'_>,
    seed: u64,
) -> Result<Option<VideoWritten>> {
    let Some(path) = &args.video else {
        return Ok(None);
    };
    let options = VideoOptions {
        episodes: args.video_episodes,
        size_px: args.video_size,
        every: 1,
    };
    let written = write_video(env, policy, seed, path, &options)?;
    tracing::info!(
        "{} frames of {} env steps into {} ({} bytes)",
        written.frames,
        written.steps,
        path.display(),
        written.bytes
    );
    Ok(Some(written))
}

/// Draws episodes `0..options.episodes` of `policy` on `env` (seeded as `llpm eval --seed
/// seed` seeds them) into the GIF `path`: a frame after every `options.every`-th step.
///
/// # Errors
/// A path that does not end in `.gif` (`.mp4`: not offered, saying why), no episodes or a
/// zero size, a failed episode, or a file that cannot be written.
pub fn write_video(
    env: &AnyEnv,
    policy: EpisodePolicy<'_>,
    seed: u64,
    path: &Path,
    options: &VideoOptions,
) -> Result<VideoWritten> {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("gif") => {}
        Some(e) if e.eq_ignore_ascii_case("mp4") => bail!(
            "{path:?}: MP4 is not offered (no well-kept pure-Rust H.264 encoder); write a .gif \
             and convert it, e.g. `ffmpeg -i video.gif video.mp4`"
        ),
        _ => bail!("{path:?}: a video is an animated GIF, expected a file name ending in .gif"),
    }
    if options.episodes == 0 || options.size_px == 0 || options.every == 0 {
        bail!("a video needs at least 1 episode, 1 pixel and a frame every step or more");
    }
    let size = u16::try_from(options.size_px)
        .with_context(|| format!("a frame of {} pixels, at most 65535", options.size_px))?;
    let file = File::create(path).with_context(|| format!("creating {path:?}"))?;
    let delay_s = env.spec().dt_s * options.every as f64;
    let mut gif = GifWriter::new(BufWriter::new(file), size, delay_s)
        .with_context(|| format!("writing {path:?}"))?;
    let mut renderer = Renderer::new(options.size_px, options.size_px);
    let mut steps = 0;
    let mut failed: Option<anyhow::Error> = None;
    for k in 0..options.episodes {
        let episode = watch_episode(env, policy, seed, k, |env, t| {
            if t == 0 {
                renderer.reset(env);
                return;
            }
            renderer.record(env);
            if t % options.every == 0 && failed.is_none() {
                if let Err(e) = gif.frame(renderer.render(env)) {
                    failed = Some(e.into());
                }
            }
        })?;
        steps += episode.length;
    }
    if let Some(e) = failed {
        return Err(e.context(format!("writing {path:?}")));
    }
    let frames = gif.frames;
    let mut out = gif.finish().with_context(|| format!("writing {path:?}"))?;
    out.flush().with_context(|| format!("writing {path:?}"))?;
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    Ok(VideoWritten {
        path: path.to_path_buf(),
        frames,
        steps,
        bytes,
    })
}

/// An animated GIF of square frames in the renderer's palette, each after the first stored as
/// the rectangle that changed.
struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    size: u16,
    delay_cs: u16,
    frames: usize,
    /// The palette indices of the last frame and of the current one.
    previous: Vec<u8>,
    current: Vec<u8>,
    /// The changed rectangle's indices.
    patch: Vec<u8>,
}

impl<W: Write> GifWriter<W> {
    fn new(out: W, size: u16, delay_s: f64) -> Result<Self, gif::EncodingError> {
        let palette: Vec<u8> = color::PALETTE.iter().flatten().copied().collect();
        let mut encoder = gif::Encoder::new(out, size, size, &palette)?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let n = usize::from(size) * usize::from(size);
        Ok(Self {
            encoder,
            size,
            delay_cs: (delay_s * 100.0).round().clamp(2.0, 65535.0) as u16,
            frames: 0,
            previous: vec![0; n],
            current: vec![0; n],
            patch: Vec::with_capacity(n),
        })
    }

    /// Appends `canvas` (of the writer's size) as the next frame.
    fn frame(&mut self, canvas: &Canvas) -> Result<(), gif::EncodingError> {
        let n = usize::from(self.size);
        debug_assert_eq!((canvas.width(), canvas.height()), (n, n));
        let mut last = (color::BACKGROUND, 0u8);
        for (index, px) in self.current.iter_mut().zip(canvas.pixels().chunks_exact(3)) {
            let rgb = [px[0], px[1], px[2]];
            if rgb != last.0 {
                last = (rgb, color::palette_index(rgb).unwrap_or(0));
            }
            *index = last.1;
        }
        // The rectangle of changed pixels (all of the first frame; one pixel if none changed,
        // so that every step keeps its frame).
        let (mut x0, mut y0, mut x1, mut y1) = (n, n, 0, 0);
        if self.frames == 0 {
            (x0, y0, x1, y1) = (0, 0, n, n);
        } else {
            for (y, (row, old)) in self
                .current
                .chunks_exact(n)
                .zip(self.previous.chunks_exact(n))
                .enumerate()
            {
                if let Some(first) = (0..n).find(|&x| row[x] != old[x]) {
                    let last = (0..n).rev().find(|&x| row[x] != old[x]).unwrap_or(first);
                    (x0, x1) = (x0.min(first), x1.max(last + 1));
                    (y0, y1) = (y0.min(y), y + 1);
                }
            }
            if x0 >= x1 {
                (x0, y0, x1, y1) = (0, 0, 1, 1);
            }
        }
        self.patch.clear();
        for row in self.current.chunks_exact(n).take(y1).skip(y0) {
            self.patch.extend_from_slice(&row[x0..x1]);
        }
        let frame = gif::Frame {
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            buffer: Cow::Borrowed(&self.patch),
            ..gif::Frame::default()
        };
        self.encoder.write_frame(&frame)?;
        std::mem::swap(&mut self.previous, &mut self.current);
        self.frames += 1;
        Ok(())
    }

    /// Ends the file and hands back the writer.
    fn finish(self) -> Result<W, gif::EncodingError> {
        self.encoder.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episodes::PolicyKind;
    use llpm_sim::EnvConfig;

    #[test]
    fn a_video_is_a_gif_and_mp4_is_refused_saying_why() {
        let env = AnyEnv::from_config(&EnvConfig::named("acrobot").unwrap()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let options = VideoOptions {
            episodes: 1,
            size_px: 32,
            every: 50,
        };
        let policy = EpisodePolicy::Builtin(PolicyKind::Expert);
        let e = write_video(&env, policy, 0, &dir.path().join("v.mp4"), &options).unwrap_err();
        assert!(format!("{e:#}").contains("MP4 is not offered"), "{e:#}");
        let e = write_video(&env, policy, 0, &dir.path().join("v.avi"), &options).unwrap_err();
        assert!(format!("{e:#}").contains("ending in .gif"), "{e:#}");
        let w = write_video(&env, policy, 0, &dir.path().join("v.gif"), &options).unwrap();
        assert_eq!(w.frames, w.steps / 50);
        let bytes = std::fs::read(dir.path().join("v.gif")).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        assert_eq!(bytes.len() as u64, w.bytes);
    }
}
