//! The `[env]` table: [`EnvConfig`] and [`EnvName`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::car::CarConfig;
use crate::error::ConfigError;
use crate::quadrotor::QuadrotorConfig;
use crate::standing::{Robot, StandingConfig};

/// Which simulator to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EnvName {
    /// Gymnasium Acrobot-v1 ([`crate::Acrobot`]).
    #[default]
    Acrobot,
    /// Car path tracking ([`crate::Car`]), options in `[env.car]`.
    Car,
    /// Quadrotor hover ([`crate::Quadrotor`]), options in `[env.quadrotor]`.
    Quadrotor,
    /// Hopper-v5 standing ([`crate::Standing`]), options in `[env.hopper]`.
    HopperStanding,
    /// Walker2d-v5 standing ([`crate::Standing`]), options in `[env.walker]`.
    WalkerStanding,
}

impl EnvName {
    /// Every name, in order.
    pub const ALL: [EnvName; 5] = [
        EnvName::Acrobot,
        EnvName::Car,
        EnvName::Quadrotor,
        EnvName::HopperStanding,
        EnvName::WalkerStanding,
    ];

    /// The name as written in configs and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            EnvName::Acrobot => "acrobot",
            EnvName::Car => "car",
            EnvName::Quadrotor => "quadrotor",
            EnvName::HopperStanding => "hopper-standing",
            EnvName::WalkerStanding => "walker-standing",
        }
    }
}

impl fmt::Display for EnvName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for EnvName {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EnvName::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| ConfigError::UnknownEnv(s.to_string()))
    }
}

/// Environment options: the `[env]` table.
///
/// ```toml
/// [env]
/// name = "car"
/// [env.car]
/// params = "hardware"      # sim | hardware
/// path = "path-ii"         # pythonrobotics | path-i | path-ii
/// delay_steps = 1
/// obs_noise_std = [0.01, 0.02, 0.01, 0.01]
/// ```
///
/// # Examples
/// ```
/// use llpm_sim::{AnyEnv, Env, EnvConfig, EnvName};
/// let config: EnvConfig = toml::from_str("name = \"car\"\n[car]\nparams = \"hardware\"\npath = \"path-i\"\n")?;
/// assert_eq!(config.name, EnvName::Car);
/// let env = AnyEnv::from_config(&config)?;
/// assert_eq!(env.spec().obs_dim(), 4);
/// assert_eq!(env.spec().dt_s, 0.5);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Env name: `acrobot`, `car`, `quadrotor`, `hopper-standing` or `walker-standing`.
    pub name: EnvName,
    /// Car options, used when `name = "car"`.
    pub car: CarConfig,
    /// Quadrotor options, used when `name = "quadrotor"`.
    pub quadrotor: QuadrotorConfig,
    /// Hopper options, used when `name = "hopper-standing"`.
    pub hopper: StandingConfig,
    /// Walker options, used when `name = "walker-standing"`.
    pub walker: StandingConfig,
    /// Wall seconds the training's actors wait after each vectorised step without using the
    /// CPU: a slow simulator or a real-time robot, so that collection is bound by waiting (as
    /// on a fleet of machines), not by this machine's cores. 0: none. At most 1 s.
    #[serde(skip_serializing_if = "is_zero")]
    pub step_wall_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl EnvConfig {
    /// The default config of the env called `name`.
    ///
    /// # Errors
    /// [`ConfigError::UnknownEnv`] for an unknown name.
    pub fn named(name: &str) -> Result<Self, ConfigError> {
        Ok(Self {
            name: name.parse()?,
            ..Self::default()
        })
    }

    /// Checks the options of the selected env.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.step_wall_s.is_finite() && (0.0..=1.0).contains(&self.step_wall_s)) {
            return Err(ConfigError::Field {
                field: "step_wall_s",
                value: self.step_wall_s.to_string(),
                expected: "seconds from 0 to 1",
            });
        }
        match self.name {
            EnvName::Acrobot => Ok(()),
            EnvName::Car => self.car.validate(),
            EnvName::Quadrotor => self.quadrotor.validate(),
            EnvName::HopperStanding => self.hopper.validate(Robot::Hopper),
            EnvName::WalkerStanding => self.walker.validate(Robot::Walker),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_names_are_rejected() {
        assert!(toml::from_str::<EnvConfig>("nmae = \"car\"").is_err());
        assert!(toml::from_str::<EnvConfig>("name = \"cat\"").is_err());
        assert!(toml::from_str::<EnvConfig>("[car]\ndelay = 2").is_err());
        assert!("cat".parse::<EnvName>().is_err());
        assert_eq!("quadrotor".parse::<EnvName>().unwrap(), EnvName::Quadrotor);
        assert_eq!(
            "walker-standing".parse::<EnvName>().unwrap(),
            EnvName::WalkerStanding
        );
        assert!(toml::from_str::<EnvConfig>("[hopper]\nnoise = 0.1").is_err());
        let c: EnvConfig =
            toml::from_str("name = \"hopper-standing\"\n[hopper]\nreset_noise = 0.05").unwrap();
        assert_eq!(c.name, EnvName::HopperStanding);
        assert_eq!(c.hopper.reset_noise, 0.05);
        assert_eq!(c.hopper.max_episode_steps, 1000);
        assert!(toml::from_str::<EnvConfig>("[walker]\nnoise = 0.1").is_err());
        let c: EnvConfig = toml::from_str("[walker]\nctrl_weight = 0.5").unwrap();
        assert_eq!(c.walker.ctrl_weight, 0.5);
        assert_eq!(c.hopper, StandingConfig::default());
    }

    #[test]
    fn empty_table_gives_defaults_and_round_trips() {
        let c: EnvConfig = toml::from_str("").unwrap();
        assert_eq!(c, EnvConfig::default());
        let c = EnvConfig::named("car").unwrap();
        let back: EnvConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn out_of_range_values_name_the_field() {
        let mut c = EnvConfig::named("car").unwrap();
        c.car.delay_steps = 99;
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("car.delay_steps"), "{err}");
    }
}
