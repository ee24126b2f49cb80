//! Reports of runs: plots of learning curves and of fitted proxy landscapes.

pub mod plots;
