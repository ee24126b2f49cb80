//! CSV expert files: a header `traj,<obs names…>`, then one row per observation whose
//! first cell is the trajectory index; rows of one trajectory are contiguous.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use crate::atomic::write_atomic;
use crate::DatasetError;

/// Reads a CSV expert file into (observations row-major, obs_dim, trajectory lengths).
pub(crate) fn read(path: &Path) -> Result<(Vec<f32>, usize, Vec<usize>), DatasetError> {
    let io = |source| DatasetError::Io {
        path: path.into(),
        source,
    };
    let csv_err = |line: usize, column: usize, reason: String| DatasetError::Csv {
        path: path.into(),
        line,
        column,
        reason,
    };
    let reader = BufReader::new(std::fs::File::open(path).map_err(io)?);
    let mut lines = reader.lines().enumerate();
    let header = loop {
        match lines.next() {
            None => {
                return Err(csv_err(
                    1,
                    0,
                    "file is empty (expected a header `traj,...`)".into(),
                ))
            }
            Some((_, line)) => {
                let line = line.map_err(io)?;
                if !line.trim().is_empty() {
                    break line;
                }
            }
        }
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names[0] != "traj" {
        return Err(csv_err(
            1,
            1,
            format!("first column is `{}`, expected `traj`", names[0]),
        ));
    }
    let obs_dim = names.len() - 1;
    if obs_dim == 0 {
        return Err(csv_err(1, 0, "header has no observation columns".into()));
    }
    let mut observations = Vec::new();
    let mut lengths: Vec<usize> = Vec::new();
    let mut current: Option<i64> = None;
    let mut seen = std::collections::BTreeSet::new();
    for (index, line) in lines {
        let line = line.map_err(io)?;
        let number = index + 1;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != obs_dim + 1 {
            return Err(csv_err(
                number,
                0,
                format!(
                    "{} cells, expected {} (traj + {obs_dim} observations)",
                    cells.len(),
                    obs_dim + 1
                ),
            ));
        }
        let traj: i64 = cells[0].parse().map_err(|_| {
            csv_err(
                number,
                1,
                format!("`{}` is not an integer trajectory index", cells[0]),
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
        for (col, cell) in cells[1..].iter().enumerate() {
            let value: f32 = cell
                .parse()
                .map_err(|_| csv_err(number, col + 2, format!("`{cell}` is not a number")))?;
            observations.push(value);
        }
    }
    if lengths.is_empty() {
        return Err(csv_err(2, 0, "no data rows after the header".into()));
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
    write_atomic(path, |file| {
        let mut out = std::io::BufWriter::new(file);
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
        out.flush()
    })
    .map_err(|source| DatasetError::Io {
        path: path.into(),
        source,
    })
}
