//! llpm-fuzz: a structured-mutation fuzzer for llpm's decoders, on stable Rust.
//! Each [`Target`] gives valid seed inputs; seeded mutations aim at their structure, and
//! the driver counts rejections, acceptances, panics, aborts and hangs, saving each finding.
#![warn(missing_docs)]

pub mod crash;
pub mod driver;
pub mod mutate;
pub mod safetensors;
pub mod target;
pub mod targets;

pub use driver::{replay, run, Options, Summary};
pub use mutate::Mutator;
pub use target::{Field, Rejection, Shape, Target};
