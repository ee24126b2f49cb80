//! Every env llpm ships, built with its default options: the shapes the targets use.

use llpm_sim::{AnyEnv, EnvConfig, EnvName};

/// Each env of [`EnvName::ALL`], with its default options.
pub(super) fn all() -> Vec<AnyEnv> {
    EnvName::ALL
        .iter()
        .map(|&name| {
            let config = EnvConfig {
                name,
                ..EnvConfig::default()
            };
            AnyEnv::from_config(&config).expect("the default env configs are valid")
        })
        .collect()
}
