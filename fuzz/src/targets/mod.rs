//! The targets, a file each; [`by_name`] builds one.

mod envs;
mod npz;
mod policy;
mod rollout;
mod rollout_header;

use std::path::Path;

use crate::target::Target;

/// Every target's name, as `--target` takes it.
pub const NAMES: [&str; 4] = ["rollout", "rollout-header", "policy", "npz"];

/// The target called `name`; `scratch` is a directory a target may write files into (for
/// decoders that read a path).
pub fn by_name(name: &str, scratch: &Path) -> Option<Box<dyn Target>> {
    Some(match name {
        "rollout" => Box::new(rollout::Rollout::new()),
        "rollout-header" => Box::new(rollout_header::RolloutHeaderTarget::new()),
        "policy" => Box::new(policy::PolicyTarget::new()),
        "npz" => Box::new(npz::Npz::new(scratch)),
        _ => return None,
    })
}
