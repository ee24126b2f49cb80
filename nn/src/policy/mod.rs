//! [`Policy`]: an actor network, its action head and the observation normaliser it was
//! trained with, self-described in one safetensors file that any framework can run.

mod acting;
mod action;
mod file;
#[cfg(test)]
mod tests;

pub use acting::{Policy, PolicyScratch};
pub use action::PolicyAction;
