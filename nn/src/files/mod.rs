//! Files written and read whole: [`write_atomic`] replaces a file so that a reader sees the
//! old contents or the new ones, never a part; [`CsvTable`] reads a CSV file into text cells
//! that keep their line numbers, so that a caller's errors name the file, line and column.

mod atomic;
mod csv_table;

pub use crate::error::{AtomicWriteError, CsvError};
pub use atomic::{write_atomic, write_atomic_private};
pub use csv_table::{CsvRow, CsvTable};
