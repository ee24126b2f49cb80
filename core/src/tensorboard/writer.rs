//! [`EventWriter`]: one TensorBoard event file — TFRecord records (length, masked CRC-32C of
//! the length, the `Event`, masked CRC-32C of the event), the `file_version` event first,
//! scalars and images after it, flushed after each call. Buffers are kept, so writing a
//! metrics row allocates nothing once the first one is written.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;

use super::columns::for_each_column;
use super::crc32c::masked_crc32c;
use super::proto::{file_version_event, image_value, scalar_value, summary_event, Image};

/// An open event file.
pub struct EventWriter {
    out: BufWriter<File>,
    path: PathBuf,
    /// The summary being built and the event around it.
    summary: Vec<u8>,
    event: Vec<u8>,
}

impl EventWriter {
    /// Creates `dir` if needed and a new event file in it, named as TensorFlow names them
    /// (`events.out.tfevents.SECONDS.llpm.PID`), and writes its `file_version` event.
    ///
    /// # Errors
    /// If the directory or the file cannot be made or written.
    pub fn create(dir: &Path) -> io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let secs = wall_time().floor() as u64;
        let path = dir.join(format!(
            "events.out.tfevents.{secs}.llpm.{}",
            std::process::id()
        ));
        Self::create_file(&path)
    }

    /// A new event file at exactly `path` (see [`EventWriter::create`]).
    ///
    /// # Errors
    /// If the file cannot be created or written.
    pub fn create_file(path: &Path) -> io::Result<Self> {
        let out = BufWriter::new(File::create(path)?);
        let mut writer = Self {
            out,
            path: path.to_path_buf(),
            summary: Vec::with_capacity(4096),
            event: Vec::with_capacity(4096),
        };
        // Flushed with the first scalars or image.
        file_version_event(&mut writer.event, wall_time());
        writer.write_event()?;
        Ok(writer)
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// One event at `step` holding every field of `row` (a struct of numbers, such as
    /// [`crate::train::MetricsRow`]) as a scalar tagged with the field's name, as float32
    /// (TensorBoard's `simple_value`); then a flush.
    ///
    /// # Errors
    /// If `row` is not a struct of numbers, or the write fails.
    pub fn scalars<T: Serialize>(&mut self, step: u64, row: &T) -> io::Result<()> {
        self.summary.clear();
        let summary = &mut self.summary;
        for_each_column(row, |tag, v| scalar_value(summary, tag, v as f32))
            .map_err(io::Error::other)?;
        summary_event(&mut self.event, wall_time(), step as i64, &self.summary);
        self.write_event()?;
        self.out.flush()
    }

    /// One event at `step` holding the PNG `png` as an image tagged `tag`; then a flush.
    ///
    /// # Errors
    /// If `png` is not a PNG, or the write fails.
    pub fn png(&mut self, step: u64, tag: &str, png: &[u8]) -> io::Result<()> {
        let (width, height, colorspace) = png_header(png).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidData, format!("{tag}: not a PNG"))
        })?;
        self.summary.clear();
        let image = Image {
            height,
            width,
            colorspace,
            encoded: png,
        };
        image_value(&mut self.summary, tag, &image);
        summary_event(&mut self.event, wall_time(), step as i64, &self.summary);
        self.write_event()?;
        self.out.flush()
    }

    /// Flushes and syncs the file.
    ///
    /// # Errors
    /// If the flush or sync fails.
    pub fn finish(mut self) -> io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_all()
    }

    /// Frames `self.event` as one TFRecord.
    fn write_event(&mut self) -> io::Result<()> {
        let len = (self.event.len() as u64).to_le_bytes();
        self.out.write_all(&len)?;
        self.out.write_all(&masked_crc32c(&len).to_le_bytes())?;
        self.out.write_all(&self.event)?;
        self.out
            .write_all(&masked_crc32c(&self.event).to_le_bytes())
    }
}

/// Seconds since the Unix epoch.
fn wall_time() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A PNG's width, height and TensorBoard colorspace (1 grey, 2 grey + alpha, 3 RGB, 4 RGBA)
/// from its IHDR chunk.
fn png_header(png: &[u8]) -> Option<(u32, u32, u32)> {
    if png.len() < 26 || &png[..8] != b"\x89PNG\r\n\x1a\n" || &png[12..16] != b"IHDR" {
        return None;
    }
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
    let colorspace = match png[25] {
        0 => 1,
        4 => 2,
        2 | 3 => 3,
        6 => 4,
        _ => return None,
    };
    Some((be(16), be(20), colorspace))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The records of an event file: each one's data, with both CRCs checked.
    fn records(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut rest = bytes;
        while !rest.is_empty() {
            let len = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
            let crc = u32::from_le_bytes(rest[8..12].try_into().unwrap());
            assert_eq!(crc, masked_crc32c(&rest[..8]));
            let data = &rest[12..12 + len];
            let crc = u32::from_le_bytes(rest[12 + len..16 + len].try_into().unwrap());
            assert_eq!(crc, masked_crc32c(data));
            out.push(data.to_vec());
            rest = &rest[16 + len..];
        }
        out
    }

    #[derive(Serialize)]
    struct Row {
        a: u64,
        b: f64,
    }

    #[test]
    fn a_file_is_framed_records_opening_with_its_version() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(&dir.path().join("tb")).unwrap();
        w.scalars(7, &Row { a: 1, b: 0.5 }).unwrap();
        let path = w.path().to_path_buf();
        w.finish().unwrap();
        assert!(path
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("events.out.tfevents."));
        let recs = records(&std::fs::read(&path).unwrap());
        assert_eq!(recs.len(), 2);
        assert!(recs[0].ends_with(b"\x1a\x0dbrain.Event:2"));
        // step 7, then the summary (field 5) with two values.
        assert_eq!(&recs[1][9..11], &[0x10, 7]);
        assert_eq!(recs[1][11], 0x2A);
    }

    #[test]
    fn a_png_header_gives_its_size_and_colours() {
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
        png.extend_from_slice(&640u32.to_be_bytes());
        png.extend_from_slice(&480u32.to_be_bytes());
        png.extend_from_slice(&[8, 6, 0, 0, 0]);
        assert_eq!(png_header(&png), Some((640, 480, 4)));
        png[25] = 2;
        assert_eq!(png_header(&png), Some((640, 480, 3)));
        assert_eq!(png_header(b"GIF89a"), None);
    }
}
