//! Reports of runs: plots of learning curves and of fitted proxy landscapes, as PNG.

mod draw;
mod landscape;
mod learning_curve;

pub use draw::FONT_PATHS;
pub use landscape::{landscape, landscape_of_env};
pub use learning_curve::learning_curve;
