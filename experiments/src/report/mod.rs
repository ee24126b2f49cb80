//! Reports of runs: plots of the paths a car drove and of certificates, as PNG; and the report
//! of a whole experiment (`llpm report DIR`: the runs found
//! and grouped in [`aggregate`], the tables in [`markdown`] (the car's driving figures in
//! `driving`) and [`results_csv`], the confidence intervals and paired comparisons in
//! [`stats`], the figures in [`figures`], a clip per env (`clips`), all written by
//! [`experiment::report`]).

pub mod aggregate;
mod car_paths;
mod certify;
mod clips;
mod driving;
pub mod experiment;
pub mod figures;
pub mod markdown;
pub mod results_csv;
pub mod stats;

pub use car_paths::{car_paths, method_color, PathPanel};
pub use certify::certify_plot;
