//! Files the system reads and writes itself: numeric CSV tables read against expected column
//! names with errors that name the file, line and column (on [`llpm_nn::files::CsvTable`]),
//! and fresh names for logs. Atomic writes are [`llpm_nn::files::write_atomic`] (and
//! [`llpm_nn::files::write_atomic_private`] for keys, mode 0600).

use std::path::Path;

use anyhow::{anyhow, Error, Result};
use llpm_nn::files::CsvTable;
pub use llpm_nn::files::{write_atomic, write_atomic_private};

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
/// # Errors
/// Errors name the file, the line and (for a cell) the column: an empty file, an unknown,
/// duplicate or missing column, a row of the wrong width, a cell that is not a finite number.
pub fn read_numeric_csv(path: &Path, names: &[String], prefix: &str) -> Result<NumericCsv> {
    let table = CsvTable::read(path)?;
    let expected = names.join(", ");
    let Some(header) = table.header() else {
        return Err(table
            .line_error(
                1,
                format!("the file is empty, expected a header naming the columns {expected}"),
            )
            .into());
    };
    let header_line = header.line();
    let mut columns: Vec<Option<usize>> = vec![None; names.len()];
    let mut order = Vec::with_capacity(header.len());
    for (c, cell) in header.cells().enumerate() {
        let bare = cell.strip_prefix(prefix).unwrap_or(cell);
        let Some(j) = names.iter().position(|n| n == bare) else {
            let message = format!("unknown column, expected the columns {expected}");
            return Err(table.cell_error(header_line, c, message).into());
        };
        if columns[j].is_some() {
            return Err(table
                .cell_error(header_line, c, "column named twice")
                .into());
        }
        columns[j] = Some(c + 1);
        order.push(j);
    }
    if let Some(j) = columns.iter().position(Option::is_none) {
        let cells: Vec<&str> = header.cells().collect();
        let message = format!(
            "missing column `{}` (the header names {}; expected {expected})",
            names[j],
            cells.join(", ")
        );
        return Err(table.line_error(header_line, message).into());
    }
    let columns: Vec<usize> = columns.into_iter().map(|c| c.unwrap_or(0)).collect();
    let (mut values, mut lines) = (Vec::new(), Vec::new());
    let mut row = vec![0.0f64; names.len()];
    for record in table.rows() {
        if record.len() != header.len() {
            let cells: Vec<&str> = header.cells().collect();
            let message = format!(
                "{} cells, expected {} (one per header column: {})",
                record.len(),
                header.len(),
                cells.join(", ")
            );
            return Err(table.line_error(record.line(), message).into());
        }
        for (c, &j) in order.iter().enumerate() {
            row[j] = table.finite_f64(record, c)?;
        }
        values.extend_from_slice(&row);
        lines.push(record.line());
    }
    Ok(NumericCsv {
        values,
        lines,
        columns,
        header_line,
    })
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
}
