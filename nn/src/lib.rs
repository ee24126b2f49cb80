//! llpm-nn: small, fast multilayer perceptrons on faer, in f32.
//! Forward, backward, Adam, init, normaliser, policy heads; safetensors, exact state, files.
//! A leaf: knows no reinforcement learning.
//!
//! Batches are flat row-major `[batch][features]` slices throughout (one sample after the
//! other, as rollouts lay them out); parameters, gradients and optimizer moments are one flat
//! `Vec<f32>` each, in PyTorch `nn.Linear` order (see [`Mlp`]).
#![warn(missing_docs)]

mod activation;
mod adam;
mod backward;
mod categorical;
mod clip;
mod error;
pub mod files;
mod gaussian;
mod init;
mod limits;
mod mlp;
mod mlp_file;
pub mod mutation;
mod policy;
#[cfg(test)]
mod robustness;
mod running_norm;
mod sampling;
mod schedule;
mod scratch;
mod state;
mod tensor_file;

pub use activation::Activation;
pub use adam::{Adam, AdamConfig};
pub use categorical::Categorical;
pub use clip::{clip_grad_norm, grad_norm};
pub use error::TensorFileError;
pub use faer::Par;
pub use gaussian::DiagGaussian;
pub use init::Init;
pub use limits::{
    check_layer_sizes, check_log_std, check_obs_clip, MAX_ABS_LOG_STD, MAX_LAYERS, MAX_LAYER_WIDTH,
};
pub use mlp::{Linear, Mlp};
pub use mlp_file::{load_mlp, save_mlp};
pub use policy::{Policy, PolicyAction, PolicyScratch};
pub use running_norm::RunningNorm;
pub use schedule::LrSchedule;
pub use scratch::MlpScratch;
pub use state::{StateReader, StateWriter, MAX_STEPS};
pub use tensor_file::{Tensor, TensorFile};
