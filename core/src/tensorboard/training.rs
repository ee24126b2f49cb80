//! [`TensorBoard`]: a training's event file, `RUN_DIR/tensorboard/events.out.tfevents.*` —
//! every metrics column as a scalar per iteration (step = env steps trained), the run's
//! figures as images at the end. A failure to write warns once and ends the events, never
//! the training.

use std::io;
use std::path::{Path, PathBuf};

use super::writer::EventWriter;
use crate::train::MetricsRow;

/// Fault injection for tests: write the events to this file instead (`/dev/full` makes every
/// flush fail).
pub const FAULT_TENSORBOARD_FILE_ENV: &str = "LLPM_FAULT_TENSORBOARD_FILE";

/// The TensorBoard events of one training session (a resumed run adds a file).
pub struct TensorBoard {
    writer: Option<EventWriter>,
    dir: PathBuf,
}

impl std::fmt::Debug for TensorBoard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TensorBoard")
            .field("dir", &self.dir)
            .field("writing", &self.writer.is_some())
            .finish()
    }
}

impl TensorBoard {
    /// A new event file in `dir` (`RUN_DIR/tensorboard`); on failure, a warning and no
    /// events.
    pub fn open(dir: &Path) -> Self {
        let created = match std::env::var_os(FAULT_TENSORBOARD_FILE_ENV) {
            Some(path) => EventWriter::create_file(Path::new(&path)),
            None => EventWriter::create(dir),
        };
        let mut tb = Self {
            writer: None,
            dir: dir.to_path_buf(),
        };
        match created {
            Ok(w) => tb.writer = Some(w),
            Err(e) => tb.warn(&e),
        }
        tb
    }

    /// The iteration's metrics row, every column a scalar at step `row.env_steps`.
    pub fn scalars(&mut self, row: &MetricsRow) {
        self.write(|w| w.scalars(row.env_steps, row));
    }

    /// The PNG file `path` as the image `tag` at `step`; a missing file (a plot that was not
    /// drawn, already warned about) is skipped.
    pub fn png_file(&mut self, step: u64, tag: &str, path: &Path) {
        if self.writer.is_none() {
            return;
        }
        let Ok(png) = std::fs::read(path) else {
            return;
        };
        self.write(|w| w.png(step, tag, &png));
    }

    /// Flushes and syncs the file (a failure warns).
    pub fn finish(mut self) {
        if let Some(w) = self.writer.take() {
            if let Err(e) = w.finish() {
                self.warn(&e);
            }
        }
    }

    fn write(&mut self, f: impl FnOnce(&mut EventWriter) -> io::Result<()>) {
        let Some(w) = self.writer.as_mut() else {
            return;
        };
        if let Err(e) = f(w) {
            self.writer = None;
            self.warn(&e);
        }
    }

    fn warn(&self, e: &io::Error) {
        tracing::warn!(
            "TensorBoard: writing the events in {}: {e}; no more events for this run (the training goes on)",
            self.dir.display()
        );
    }
}
