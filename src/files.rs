//! Files the CLI reads and writes itself: atomic writes, and numeric CSV tables read against
//! expected column names with errors that name the file, line and column.

use std::io::Write;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Error, Result};

/// Writes `path` atomically: `fill` writes into a temp file in the same directory, which is
/// then renamed over `path`.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("creating a temporary file in {dir:?} for {path:?}"))?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w).with_context(|| format!("writing {path:?}"))?;
        w.flush().with_context(|| format!("writing {path:?}"))?;
    }
    #[cfg(unix)]
    {
        // A temp file is private (0600); the result gets the usual mode of a new file.
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .with_context(|| format!("setting the permissions of {path:?}"))?;
    }
    tmp.as_file()
        .sync_all()
        .with_context(|| format!("syncing {path:?}"))?;
    tmp.persist(path)
        .with_context(|| format!("renaming the temporary file to {path:?}"))?;
    Ok(())
}

/// A numeric CSV table, its columns put in the order of the names asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericCsv {
    /// Values row-major `[rows][names.len()]`, column `j` holding `names[j]`.
    pub values: Vec<f64>,
    /// 1-based line of each row in the file.
    pub lines: Vec<u64>,
    /// 1-based column in the file of each name.
    pub columns: Vec<usize>,
    /// 1-based line of the header.
    pub header_line: u64,
}

impl NumericCsv {
    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.lines.len()
    }
}

/// The error `{path}: line L[, column C (`name`)]: message`.
pub fn csv_error(
    path: &Path,
    line: u64,
    column: Option<(usize, &str)>,
    message: impl std::fmt::Display,
) -> Error {
    match column {
        Some((c, name)) => anyhow!("{path:?}: line {line}, column {c} (`{name}`): {message}"),
        None => anyhow!("{path:?}: line {line}: {message}"),
    }
}

/// Reads a CSV file whose header names exactly the columns `names`, in any order (a header
/// cell may also carry `prefix`, e.g. `state.x` for `x`), and whose every other line is a row
/// of finite numbers, one per header column. Blank lines and lines starting with `#` are
/// skipped; cells are trimmed.
///
/// Errors name the file, the line and (for a cell) the column: an empty file, an unknown,
/// duplicate or missing column, a row of the wrong width, a cell that is not a finite number.
pub fn read_numeric_csv(path: &Path, names: &[String], prefix: &str) -> Result<NumericCsv> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {path:?}"))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut records = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(i, l)| {
            (
                i as u64 + 1,
                l.split(',').map(str::trim).collect::<Vec<_>>(),
            )
        });
    let expected = names.join(", ");
    let Some((header_line, header)) = records.next() else {
        bail!(csv_error(
            path,
            1,
            None,
            format!("the file is empty, expected a header naming the columns {expected}")
        ));
    };
    let mut columns: Vec<Option<usize>> = vec![None; names.len()];
    let mut order = Vec::with_capacity(header.len());
    for (c, &cell) in header.iter().enumerate() {
        let bare = cell.strip_prefix(prefix).unwrap_or(cell);
        let Some(j) = names.iter().position(|n| n == bare) else {
            bail!(csv_error(
                path,
                header_line,
                Some((c + 1, cell)),
                format!("unknown column, expected the columns {expected}")
            ));
        };
        if columns[j].is_some() {
            bail!(csv_error(
                path,
                header_line,
                Some((c + 1, cell)),
                "column named twice"
            ));
        }
        columns[j] = Some(c + 1);
        order.push(j);
    }
    if let Some(j) = columns.iter().position(Option::is_none) {
        bail!(csv_error(
            path,
            header_line,
            None,
            format!(
                "missing column `{}` (the header names {}; expected {expected})",
                names[j],
                header.join(", ")
            )
        ));
    }
    let columns: Vec<usize> = columns.into_iter().map(|c| c.unwrap_or(0)).collect();

    let (mut values, mut lines) = (Vec::new(), Vec::new());
    let mut row = vec![0.0f64; names.len()];
    for (line, record) in records {
        if record.len() != header.len() {
            bail!(csv_error(
                path,
                line,
                None,
                format!(
                    "{} cells, expected {} (one per header column: {})",
                    record.len(),
                    header.len(),
                    header.join(", ")
                )
            ));
        }
        for (c, (cell, &j)) in record.iter().zip(&order).enumerate() {
            let at = Some((c + 1, header[c]));
            let value: f64 = cell
                .parse()
                .map_err(|_| csv_error(path, line, at, format!("`{cell}` is not a number")))?;
            if !value.is_finite() {
                bail!(csv_error(
                    path,
                    line,
                    at,
                    format!("`{cell}` is not a finite number")
                ));
            }
            row[j] = value;
        }
        values.extend_from_slice(&row);
        lines.push(line);
    }
    Ok(NumericCsv {
        values,
        lines,
        columns,
        header_line,
    })
}

/// `path` if nothing is there yet, else `stem-2.ext`, `stem-3.ext`, …: the first free name,
/// so that a log never overwrites an earlier one.
pub fn fresh_path(path: &Path) -> std::path::PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    (2..)
        .map(|n| path.with_file_name(format!("{stem}-{n}{ext}")))
        .find(|p| !p.exists())
        .expect("some name is free")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    fn read(text: &str) -> Result<NumericCsv> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        std::fs::write(&path, text).unwrap();
        read_numeric_csv(&path, &names(&["a", "b"]), "act.")
    }

    fn err(text: &str) -> String {
        format!("{:#}", read(text).unwrap_err())
    }

    #[test]
    fn columns_in_any_order_with_prefix_comments_and_blank_lines() {
        let t = read("# actions\nb, act.a\n\n1, 2\n3,4.5\n").unwrap();
        assert_eq!(t.values, vec![2.0, 1.0, 4.5, 3.0]);
        assert_eq!(t.lines, vec![4, 5]);
        assert_eq!(t.columns, vec![2, 1]);
        assert_eq!(t.header_line, 2);
    }

    #[test]
    fn bad_files_name_line_and_column() {
        assert!(err("").contains("line 1: the file is empty"), "{}", err(""));
        let e = err("a,c\n1,2\n");
        assert!(e.contains("line 1, column 2 (`c`): unknown column"), "{e}");
        let e = err("a,a\n");
        assert!(
            e.contains("line 1, column 2 (`a`): column named twice"),
            "{e}"
        );
        let e = err("a\n1\n");
        assert!(e.contains("line 1: missing column `b`"), "{e}");
        let e = err("a,b\n1,2\n3\n");
        assert!(e.contains("line 3: 1 cells, expected 2"), "{e}");
        let e = err("a,b\n1,2\n3,x\n");
        assert!(
            e.contains("line 3, column 2 (`b`): `x` is not a number"),
            "{e}"
        );
        let e = err("a,b\nnan,2\n");
        assert!(
            e.contains("line 2, column 1 (`a`): `nan` is not a finite number"),
            "{e}"
        );
        assert!(e.contains("t.csv"), "{e}");
    }

    #[test]
    fn atomic_write_replaces_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "old").unwrap();
        write_atomic(&path, |w| Ok(write!(w, "new")?)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert!(write_atomic(&path, |_| bail!("no")).is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn fresh_path_never_returns_an_existing_file() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("actor-0.mcap");
        assert_eq!(fresh_path(&first), first);
        std::fs::write(&first, b"x").unwrap();
        let second = fresh_path(&first);
        assert_eq!(second, dir.path().join("actor-0-2.mcap"));
        std::fs::write(&second, b"y").unwrap();
        assert_eq!(fresh_path(&first), dir.path().join("actor-0-3.mcap"));
    }
}
