//! CSV expert files: a header `traj,<obs names…>`, then one row per observation whose
//! first cell is the trajectory index; rows of one trajectory are contiguous. Read with
//! [`CsvTable`]: blank lines and `#` comment lines are skipped, cells trimmed.

use std::io::Write;
use std::path::Path;

use llpm_nn::files::{write_atomic, CsvError, CsvTable};

use super::MAX_DATASET_VALUES;
use crate::DatasetError;

/// Parses a CSV expert file's bytes into (observations row-major, obs_dim, trajectory lengths):
/// every value a finite f32, at most [`MAX_DATASET_VALUES`] of them.
pub(crate) fn parse(
    bytes: &[u8],
    path: &Path,
) -> Result<(Vec<f32>, usize, Vec<usize>), DatasetError> {
    let csv_err = |line: u64, column: usize, reason: String| DatasetError::Csv {
        path: path.into(),
        line: line as usize,
        column,
        reason,
    };
    let table = CsvTable::parse(bytes, path).map_err(|e| match e {
        CsvError::Io { path, source } => DatasetError::Io { path, source },
        CsvError::At {
            line,
            column,
            message,
            ..
        } => csv_err(line, column.unwrap_or(0), message),
    })?;
    let Some(header) = table.header() else {
        return Err(csv_err(
            1,
            0,
            "file is empty (expected a header `traj,...`)".into(),
        ));
    };
    let first = header.get(0).unwrap_or_default();
    if first != "traj" {
        return Err(csv_err(
            header.line(),
            1,
            format!("first column is `{first}`, expected `traj`"),
        ));
    }
    let obs_dim = header.len() - 1;
    if obs_dim == 0 {
        return Err(csv_err(
            header.line(),
            0,
            "header has no observation columns".into(),
        ));
    }
    let mut observations = Vec::new();
    let mut lengths: Vec<usize> = Vec::new();
    let mut current: Option<i64> = None;
    let mut seen = std::collections::BTreeSet::new();
    for row in table.rows() {
        let number = row.line();
        if row.len() != obs_dim + 1 {
            return Err(csv_err(
                number,
                0,
                format!(
                    "{} cells, expected {} (traj + {obs_dim} observations)",
                    row.len(),
                    obs_dim + 1
                ),
            ));
        }
        let mut cells = row.cells();
        let traj_cell = cells.next().unwrap_or_default();
        let traj: i64 = traj_cell.parse().map_err(|_| {
            csv_err(
                number,
                1,
                format!("`{traj_cell}` is not an integer trajectory index"),
            )
        })?;
        if current != Some(traj) {
            if !seen.insert(traj) {
                return Err(csv_err(
                    number,
                    1,
                    format!("trajectory {traj} appears again after other rows; rows of one trajectory must be contiguous"),
                ));
            }
            current = Some(traj);
            lengths.push(0);
        }
        *lengths.last_mut().expect("pushed above") += 1;
        if observations.len() + obs_dim > MAX_DATASET_VALUES {
            return Err(csv_err(
                number,
                0,
                "more than 2^28 observation values (the most a dataset may hold)".into(),
            ));
        }
        for (col, cell) in cells.enumerate() {
            let value: f32 = cell
                .parse()
                .map_err(|_| csv_err(number, col + 2, format!("`{cell}` is not a number")))?;
            if !value.is_finite() {
                let reason = format!("`{cell}` is not a finite f32 number");
                return Err(csv_err(number, col + 2, reason));
            }
            observations.push(value);
        }
    }
    if lengths.is_empty() {
        return Err(csv_err(
            header.line() + 1,
            0,
            "no data rows after the header".into(),
        ));
    }
    Ok((observations, obs_dim, lengths))
}

/// Writes a CSV expert file atomically, with `names` as the observation column names.
pub(crate) fn write(
    path: &Path,
    observations: &[f32],
    obs_dim: usize,
    traj_lengths: &[usize],
    names: &[String],
) -> Result<(), DatasetError> {
    write_atomic(path, |out| {
        write!(out, "traj")?;
        for name in names {
            write!(out, ",{name}")?;
        }
        writeln!(out)?;
        let mut rows = observations.chunks_exact(obs_dim);
        for (traj, &len) in traj_lengths.iter().enumerate() {
            for row in rows.by_ref().take(len) {
                write!(out, "{traj}")?;
                for v in row {
                    write!(out, ",{v}")?;
                }
                writeln!(out)?;
            }
        }
        Ok(())
    })?;
    Ok(())
}
