//! Reports of runs: plots of learning curves, of fitted proxy landscapes and of the paths a
//! car drove, as PNG.

mod car_paths;
mod draw;
mod landscape;
mod learning_curve;

pub use car_paths::{car_paths, method_color, PathPanel};
pub use draw::FONT_PATHS;
pub use landscape::{landscape, landscape_of_env};
pub use learning_curve::learning_curve;
