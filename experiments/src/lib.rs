//! llpm-experiment: the study layer — grids of trainings (`llpm experiment`), the report of a
//! grid and its figures (`llpm report`), empirical certificates (`llpm certify`) and the
//! car-path figure. Reads what the product writes; the product never depends on it.

pub mod car_paths;
pub mod certify;
pub mod experiment;
pub mod report;
