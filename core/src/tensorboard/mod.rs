//! TensorBoard event files, written by hand: [`crc32c`] (TFRecord's masked CRC), [`proto`]
//! (the `Event` and `Summary` messages), [`columns`] (a metrics row's fields as scalars),
//! [`EventWriter`] (one file) and [`TensorBoard`] (a training's, which warns once and goes
//! quiet on a failure instead of stopping the run).

pub mod columns;
pub mod crc32c;
pub mod proto;
mod training;
mod writer;

pub use training::{TensorBoard, FAULT_TENSORBOARD_FILE_ENV};
pub use writer::EventWriter;
