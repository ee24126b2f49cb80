//! A small MJCF reader for the subset Gymnasium's Hopper and Walker2d use.
//!
//! Supported: `<compiler angle inertiafromgeom>`, `<option timestep integrator gravity>`,
//! nested `<default class>` with `joint`/`geom`/`motor` defaults, `<worldbody>` with a plane
//! geom and a body tree (`pos`, `quat` about y, `childclass`), `slide`/`hinge` joints,
//! `capsule` geoms (`size` or `fromto`, `pos`, `quat` about y, density, contact attributes),
//! and `<actuator><motor>`. Visual-only content (`visual`, `asset`, `light`, `camera`,
//! `rgba`, `material`) is ignored. Anything else is an error naming the element or attribute.

mod defaults;
mod document;
mod elements;
mod values;
