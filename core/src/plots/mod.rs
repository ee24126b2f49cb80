//! The training's own plots: the fitted proxy's landscape over the expert data and the
//! learning curve of `metrics.csv`, drawn into the run directory; the study layer's figures
//! use the same drawing helpers.
#![cfg(feature = "train")]

pub mod draw;
mod landscape;
mod learning_curve;

pub use draw::FONT_PATHS;
pub use landscape::{landscape, landscape_of_env, landscape_svg};
pub use learning_curve::learning_curve;
