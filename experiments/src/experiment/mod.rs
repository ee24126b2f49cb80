//! `llpm experiment`: a grid of training runs (envs × methods and their variants ×
//! trajectory counts × seeds) from one TOML file ([`grid`]), each cell a run directory and
//! an `llpm train` command ([`cell`]), run as child processes that survive each other's
//! failures and Ctrl-C ([`run`]), with a progress bar or log lines ([`progress`]).
//! `llpm report DIR` ([`crate::report::experiment`]) aggregates what the cells wrote.

pub mod cell;
pub mod grid;
pub mod progress;
pub mod run;

pub use cell::{Cell, CellState};
pub use grid::{Grid, GridError, Variant};
pub use run::{list, run, ExperimentError, GridOutcome, RunOptions};
