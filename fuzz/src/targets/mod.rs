//! The targets, a file each; [`by_name`] builds one.

mod envs;
mod npz;
mod policy;
mod rollout;
mod rollout_header;
mod weights;

use std::path::Path;

use crate::target::Target;

/// Every target's name, as `--target` takes it.
pub const NAMES: [&str; 5] = ["rollout", "rollout-header", "policy", "npz", "weights"];

/// The target called `name`; `scratch` is a directory a target may write files into (for
/// decoders that read a path).
pub fn by_name(name: &str, scratch: &Path) -> Option<Box<dyn Target>> {
    Some(match name {
        "rollout" => Box::new(rollout::Rollout::new()),
        "rollout-header" => Box::new(rollout_header::RolloutHeaderTarget::new()),
        "policy" => Box::new(policy::PolicyTarget::new()),
        "npz" => Box::new(npz::Npz::new(scratch)),
        "weights" => Box::new(weights::Weights::new()),
        _ => return None,
    })
}
