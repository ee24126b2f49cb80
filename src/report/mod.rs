//! Reports of runs: plots of learning curves, of fitted proxy landscapes and of the paths a
//! car drove, as PNG; and the report of a whole experiment (`llpm report DIR`: the runs found
//! and grouped in [`aggregate`], the tables in [`markdown`] and [`results_csv`], the figures in [`figures`], all
//! written by [`experiment::report`]).

pub mod aggregate;
mod car_paths;
mod certify;
mod draw;
pub mod experiment;
pub mod figures;
mod landscape;
mod learning_curve;
pub mod markdown;
pub mod results_csv;

pub use car_paths::{car_paths, method_color, PathPanel};
pub use certify::certify_plot;
pub use draw::FONT_PATHS;
pub use landscape::{landscape, landscape_of_env, landscape_svg};
pub use learning_curve::learning_curve;
