//! The per-env run configs llpm ships (`configs/NAME.toml`), compiled in so that the binary
//! and the Python package resolve an env name anywhere, to the same text.

/// (env name, config text) of every shipped config.
const SHIPPED: [(&str, &str); 5] = [
    ("acrobot", include_str!("../../configs/acrobot.toml")),
    ("car", include_str!("../../configs/car.toml")),
    ("quadrotor", include_str!("../../configs/quadrotor.toml")),
    (
        "hopper-standing",
        include_str!("../../configs/hopper-standing.toml"),
    ),
    (
        "walker-standing",
        include_str!("../../configs/walker-standing.toml"),
    ),
];

/// The shipped config text of env `name` (as on the command line), if llpm ships one.
pub fn shipped_config(name: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EnvName;

    #[test]
    fn every_env_has_a_shipped_config_naming_it() {
        for env in EnvName::ALL {
            let text = shipped_config(env.as_str()).unwrap_or_else(|| panic!("{env:?}"));
            assert!(
                text.contains(&format!("name = \"{}\"", env.as_str())),
                "{env:?}"
            );
        }
        assert_eq!(shipped_config("cartpole"), None);
    }
}
