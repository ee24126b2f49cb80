//! Pictures of env states: a small software rasterizer into an RGB buffer ([`Canvas`]:
//! lines, filled discs and convex polygons, one palette), a world-to-pixel [`View`], the
//! [`Draw`] trait every env implements (what it shows: the car its pose, path and trace;
//! Acrobot its two links; the quadrotor its position and attitude; Hopper and Walker their
//! capsules at the bodies' world poses), and the [`Renderer`] that keeps a canvas and a trace.
//!
//! `llpm eval --video` and the Python package's `render_mode="rgb_array"` both draw with it,
//! so the same state gives the same pixels. Nothing here runs unless a picture is asked for.

mod acrobot;
mod any_env;
mod canvas;
mod car;
pub mod color;
mod quadrotor;
mod renderer;
mod standing;
mod view;

pub use canvas::{Canvas, Rgb, MAX_POLYGON_VERTICES};
pub use renderer::{Draw, Pen, Renderer, REFERENCE_SIZE_PX};
pub use view::View;
