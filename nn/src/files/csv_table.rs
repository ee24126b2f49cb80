//! [`CsvTable`]: a CSV file as a header and rows of trimmed text cells, each row with its
//! line number, so that the caller's errors can name the file, line and column.

use std::path::{Path, PathBuf};

use crate::error::CsvError;

/// One line of a CSV file: its trimmed cells and its 1-based line number.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvRow {
    line: u64,
    cells: csv::StringRecord,
}

impl CsvRow {
    /// The 1-based line the row starts on.
    pub fn line(&self) -> u64 {
        self.line
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the row has no cells (never true for a row of a [`CsvTable`]).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Cell `column` (0-based), trimmed.
    pub fn get(&self, column: usize) -> Option<&str> {
        self.cells.get(column)
    }

    /// The cells, trimmed, in file order.
    pub fn cells(&self) -> impl DoubleEndedIterator<Item = &str> + '_ {
        self.cells.iter()
    }
}

/// A CSV file read whole: the first line as the header, the others as rows of text cells.
///
/// Blank lines and lines whose first cell starts with `#` are skipped, a UTF-8 byte-order
/// mark is dropped, cells are trimmed and may be quoted (`"a, b"` is one cell). Rows may
/// differ in length: checking widths and parsing cells is the caller's, with
/// [`CsvTable::line_error`], [`CsvTable::cell_error`] and [`CsvTable::finite_f64`] giving
/// errors that name the file, the line and the column.
///
/// # Examples
/// ```
/// use llpm_nn::files::CsvTable;
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("t.csv");
/// std::fs::write(&path, "# two states\nx, v\n\n1.5, -2\n3, nan\n")?;
/// let table = CsvTable::read(&path)?;
/// let header = table.header().expect("a header line");
/// assert_eq!(header.cells().collect::<Vec<_>>(), ["x", "v"]);
/// assert_eq!(header.line(), 2);
/// let rows = table.rows();
/// assert_eq!((rows.len(), rows[0].line()), (2, 4));
/// assert_eq!(table.finite_f64(&rows[0], 1)?, -2.0);
/// let err = table.finite_f64(&rows[1], 1).unwrap_err();
/// assert!(err.to_string().ends_with("line 5, column 2 (`v`): `nan` is not a finite number"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    path: PathBuf,
    header: Option<CsvRow>,
    rows: Vec<CsvRow>,
}

impl CsvTable {
    /// Reads the CSV file at `path`.
    ///
    /// # Errors
    /// [`CsvError::Io`] if the file cannot be read, [`CsvError::At`] naming the line (and
    /// cell) that is not valid UTF-8 or not valid CSV.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| CsvError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&bytes, path)
    }

    /// Parses the contents of a CSV file already in memory; `path` names it in errors.
    ///
    /// # Errors
    /// [`CsvError::At`] naming the line (and cell) that is not valid UTF-8 or not valid CSV.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Self, CsvError> {
        let text = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
        let mut table = Self {
            path: path.to_path_buf(),
            header: None,
            rows: Vec::new(),
        };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .from_reader(text);
        // The parser's own line numbers skip blank and comment lines: count them here.
        let mut lines = LineCounter::new(text);
        let mut cells = csv::StringRecord::new();
        loop {
            let more = reader.read_record(&mut cells);
            // The parser stops just past the first byte of the record's line end.
            let last_line = lines.line_of(reader.position().byte().saturating_sub(1));
            match more {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(table.csv_error(last_line, &e)),
            }
            let inner_newlines = cells.as_slice().bytes().filter(|&b| b == b'\n').count();
            let line = last_line - inner_newlines as u64;
            cells.trim();
            let blank = cells.len() == 1 && cells[0].is_empty();
            if blank || cells.get(0).is_some_and(|c| c.starts_with('#')) {
                continue;
            }
            let row = CsvRow {
                line,
                cells: std::mem::take(&mut cells),
            };
            match table.header {
                None => table.header = Some(row),
                Some(_) => table.rows.push(row),
            }
        }
        Ok(table)
    }

    /// The file the table was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The first line that is neither blank nor a comment; `None` for a file without one.
    pub fn header(&self) -> Option<&CsvRow> {
        self.header.as_ref()
    }

    /// The lines after the header that are neither blank nor comments.
    pub fn rows(&self) -> &[CsvRow] {
        &self.rows
    }

    /// An error about line `line` as a whole: `{path}: line {line}: {message}`.
    pub fn line_error(&self, line: u64, message: impl Into<String>) -> CsvError {
        CsvError::At {
            path: self.path.clone(),
            line,
            column: None,
            column_name: None,
            message: message.into(),
        }
    }

    /// An error about cell `column` (0-based) of line `line`, naming the column by its
    /// 1-based number and its header cell: `{path}: line {line}, column {c} (`name`): ...`.
    pub fn cell_error(&self, line: u64, column: usize, message: impl Into<String>) -> CsvError {
        CsvError::At {
            path: self.path.clone(),
            line,
            column: Some(column + 1),
            column_name: self
                .header
                .as_ref()
                .and_then(|h| h.get(column))
                .map(str::to_string),
            message: message.into(),
        }
    }

    /// Cell `column` (0-based) of `row` as a finite f64.
    ///
    /// # Errors
    /// [`CsvError::At`] naming the line and column: the cell is missing, is not a number,
    /// or is not finite (`nan`, `inf`).
    pub fn finite_f64(&self, row: &CsvRow, column: usize) -> Result<f64, CsvError> {
        let Some(cell) = row.get(column) else {
            return Err(self.cell_error(
                row.line,
                column,
                format!("missing cell (the line has {} cells)", row.len()),
            ));
        };
        let value: f64 = cell
            .parse()
            .map_err(|_| self.cell_error(row.line, column, format!("`{cell}` is not a number")))?;
        if !value.is_finite() {
            return Err(self.cell_error(
                row.line,
                column,
                format!("`{cell}` is not a finite number"),
            ));
        }
        Ok(value)
    }

    /// A [`CsvError`] for what the CSV parser reported about (the record ending on) `line`.
    fn csv_error(&self, line: u64, e: &csv::Error) -> CsvError {
        match e.kind() {
            csv::ErrorKind::Utf8 { err, .. } => {
                self.cell_error(line, err.field(), "not valid UTF-8 text")
            }
            _ => self.line_error(line, format!("not valid CSV: {e}")),
        }
    }
}

/// 1-based line numbers of byte offsets into a text, for offsets that never decrease.
struct LineCounter<'a> {
    text: &'a [u8],
    counted_to: usize,
    newlines: u64,
}

impl<'a> LineCounter<'a> {
    fn new(text: &'a [u8]) -> Self {
        Self {
            text,
            counted_to: 0,
            newlines: 0,
        }
    }

    /// The line holding byte `at` (at least the last line seen).
    fn line_of(&mut self, at: u64) -> u64 {
        let at = usize::try_from(at).map_or(self.text.len(), |at| at.min(self.text.len()));
        if at > self.counted_to {
            let seen = &self.text[self.counted_to..at];
            self.newlines += seen.iter().filter(|&&b| b == b'\n').count() as u64;
            self.counted_to = at;
        }
        self.newlines + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(bytes: &[u8]) -> Result<CsvTable, CsvError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        std::fs::write(&path, bytes).unwrap();
        CsvTable::read(&path)
    }

    fn cells(row: &CsvRow) -> Vec<&str> {
        row.cells().collect()
    }

    #[test]
    fn header_and_rows_keep_their_lines_past_comments_blanks_and_a_bom() {
        let text = concat!(
            "\u{feff}# comment, with \"a quote\n",
            "  a ,b,\"c, d\"\n\n   \n",
            "  # indented\n",
            "1, 2 ,3\r\n4,5\n"
        );
        let t = read(text.as_bytes()).unwrap();
        let header = t.header().unwrap();
        assert_eq!((header.line(), cells(header)), (2, vec!["a", "b", "c, d"]));
        let rows: Vec<_> = t.rows().iter().map(|r| (r.line(), cells(r))).collect();
        assert_eq!(rows, [(6, vec!["1", "2", "3"]), (7, vec!["4", "5"])]);
        assert_eq!(t.rows()[1].get(2), None);
        assert!(t.path().ends_with("t.csv"));

        let lines = |text: &str| -> Vec<u64> {
            let t = read(text.as_bytes()).unwrap();
            t.header()
                .into_iter()
                .chain(t.rows())
                .map(CsvRow::line)
                .collect()
        };
        assert_eq!(lines("\n\na\n\n\nb"), [3, 6]);
        assert_eq!(lines("a\r\n\r\nb\r\nc"), [1, 3, 4]);
        assert_eq!(lines("a,\"two\nlines\"\nb\n"), [1, 3]);
        assert_eq!(lines("# x \"open quote\n#\na\n"), [3]);
    }

    #[test]
    fn an_empty_file_has_no_header() {
        for text in ["", "\n\n", "# only a comment\n", "\u{feff}"] {
            let t = read(text.as_bytes()).unwrap();
            assert!(t.header().is_none() && t.rows().is_empty(), "{text:?}");
        }
        let t = read(b"a,b\n").unwrap();
        assert!(t.header().is_some() && t.rows().is_empty());
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let t = read(b"x,v\n1,x\n2,inf\n3\n").unwrap();
        let rows = t.rows();
        let msg = |r: Result<f64, CsvError>| r.unwrap_err().to_string();
        assert!(msg(t.finite_f64(&rows[0], 1))
            .ends_with("t.csv\": line 2, column 2 (`v`): `x` is not a number"));
        assert!(msg(t.finite_f64(&rows[1], 1))
            .ends_with("line 3, column 2 (`v`): `inf` is not a finite number"));
        assert!(msg(t.finite_f64(&rows[2], 1))
            .ends_with("line 4, column 2 (`v`): missing cell (the line has 1 cells)"));
        assert_eq!(t.finite_f64(&rows[1], 0).unwrap(), 2.0);
        assert!(t
            .line_error(4, "1 cells, expected 2")
            .to_string()
            .ends_with("t.csv\": line 4: 1 cells, expected 2"));
        assert!(t
            .cell_error(9, 5, "odd")
            .to_string()
            .ends_with("line 9, column 6: odd"));

        let err = read(b"a,b\n1,\xff\n").unwrap_err();
        assert!(
            err.to_string()
                .ends_with("line 2, column 2 (`b`): not valid UTF-8 text"),
            "{err}"
        );
        let dir = tempfile::tempdir().unwrap();
        let err = CsvTable::read(dir.path().join("absent.csv")).unwrap_err();
        assert!(matches!(err, CsvError::Io { .. }) && err.to_string().contains("absent.csv"));
    }
}
