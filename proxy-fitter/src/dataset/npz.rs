//! NPZ expert files: a zip of `observations.npy` (f32 `[N, obs_dim]`) and
//! `traj_lengths.npy` (i64 `[K]`), as `numpy.savez` writes them.

use std::io::{Cursor, Read, Write};
use std::path::Path;

use llpm_nn::files::write_atomic;

use super::npy::{self, NpyArray};
use super::MAX_DATASET_VALUES;
use crate::DatasetError;

/// Most bytes one `.npy` entry may decompress to: [`MAX_DATASET_VALUES`] f64 values and a
/// header of up to 1 MiB.
const MAX_ENTRY_BYTES: u64 = (1 << 20) + 8 * MAX_DATASET_VALUES as u64;

/// Parses the two arrays of an NPZ expert file's bytes; `path` names it in errors.
pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<(NpyArray, NpyArray), DatasetError> {
    parse_limited(bytes, path, MAX_ENTRY_BYTES)
}

/// [`parse`], with entries that decompress to more than `limit` bytes refused; the size an
/// entry declares is not trusted for more than a first allocation of at most 1 MiB.
pub(crate) fn parse_limited(
    bytes: &[u8],
    path: &Path,
    limit: u64,
) -> Result<(NpyArray, NpyArray), DatasetError> {
    let file = Cursor::new(bytes);
    let zip_err = |e: zip::result::ZipError| DatasetError::Zip {
        path: path.into(),
        reason: e.to_string(),
    };
    let mut archive = zip::ZipArchive::new(file).map_err(zip_err)?;
    let mut load = |name: &str| -> Result<NpyArray, DatasetError> {
        let bad = |reason: String| DatasetError::BadArray {
            path: path.into(),
            name: name.into(),
            reason,
        };
        let entry = match archive.by_name(&format!("{name}.npy")) {
            Ok(e) => e,
            Err(zip::result::ZipError::FileNotFound) => {
                return Err(DatasetError::MissingArray {
                    path: path.into(),
                    name: name.into(),
                })
            }
            Err(e) => return Err(zip_err(e)),
        };
        let first = entry.size().min(limit).min(1 << 20);
        let mut bytes = Vec::with_capacity(first as usize);
        entry
            .take(limit.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|e| bad(format!("cannot be read: {e}")))?;
        if bytes.len() as u64 > limit {
            return Err(bad(format!(
                "decompresses to more than {limit} bytes (at most {limit} are read)"
            )));
        }
        npy::decode(&bytes).map_err(bad)
    };
    let obs = load("observations")?;
    let lengths = load("traj_lengths")?;
    Ok((obs, lengths))
}

/// Writes an NPZ expert file atomically (stored, uncompressed, as `numpy.savez` does).
pub(crate) fn write(
    path: &Path,
    observations: &[f32],
    obs_dim: usize,
    traj_lengths: &[usize],
) -> Result<(), DatasetError> {
    let obs_bytes: Vec<u8> = observations.iter().flat_map(|v| v.to_le_bytes()).collect();
    let len_bytes: Vec<u8> = traj_lengths
        .iter()
        .flat_map(|&v| (v as i64).to_le_bytes())
        .collect();
    let rows = observations.len() / obs_dim.max(1);
    let arrays = [
        (
            "observations.npy",
            npy::encode("<f4", &[rows, obs_dim], &obs_bytes),
        ),
        (
            "traj_lengths.npy",
            npy::encode("<i8", &[traj_lengths.len()], &len_bytes),
        ),
    ];
    write_atomic(path, |file| {
        let mut zip = zip::ZipWriter::new(file);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(arrays[0].1.len() > u32::MAX as usize / 2);
        for (name, bytes) in &arrays {
            zip.start_file(*name, options)
                .map_err(std::io::Error::other)?;
            zip.write_all(bytes)?;
        }
        zip.finish().map_err(std::io::Error::other)?;
        Ok(())
    })?;
    Ok(())
}
