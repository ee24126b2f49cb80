//! [`AnyEnv`] and [`AnyExpert`]: every env and expert behind one enum, built by name from an
//! [`EnvConfig`], dispatched by `match` (no trait objects in the step loop).

use crate::acrobot::{Acrobot, AcrobotExpert};
use crate::car::{Car, StanleyExpert};
use crate::config::{EnvConfig, EnvName};
use crate::env::{Env, Expert};
use crate::error::{ActionError, ConfigError, StateError};
use crate::quadrotor::{Quadrotor, QuadrotorLqr};
use crate::spec::{EnvSpec, StepInfo};
use crate::standing::{Standing, StandingExpert};
use crate::vec_env::VecEnv;

/// Any llpm env. `VecEnv<AnyEnv>` steps with one `match` per env step.
///
/// # Examples
/// ```
/// use llpm_sim::{AnyEnv, AnyExpert, Env, EnvConfig, Expert};
/// let mut env = AnyEnv::from_config(&EnvConfig::named("quadrotor")?)?;
/// let mut expert = AnyExpert::for_env(&env);
/// let spec = env.spec().clone();
/// let (mut obs, mut act) = (vec![0.0f32; spec.obs_dim()], vec![0.0f32; spec.action_dim()]);
/// env.reset(Some(7), &mut obs);
/// expert.act(&env, &obs, &mut act);
/// let info = env.step(&act, &mut obs)?;
/// assert!(info.task_reward > 0.0 && info.task_reward <= 1.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyEnv {
    /// [`Acrobot`].
    Acrobot(Acrobot),
    /// [`Car`].
    Car(Car),
    /// [`Quadrotor`].
    Quadrotor(Quadrotor),
    /// [`Standing`]: `hopper-standing` or `walker-standing` (see [`Standing::robot`]).
    Standing(Standing),
}

macro_rules! dispatch {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            AnyEnv::Acrobot($e) => $body,
            AnyEnv::Car($e) => $body,
            AnyEnv::Quadrotor($e) => $body,
            AnyEnv::Standing($e) => $body,
        }
    };
}

impl AnyEnv {
    /// Builds the env `config.name` with its options.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid option.
    pub fn from_config(config: &EnvConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(match config.name {
            EnvName::Acrobot => AnyEnv::Acrobot(Acrobot::new()),
            EnvName::Car => AnyEnv::Car(Car::from_config(&config.car)?),
            EnvName::Quadrotor => AnyEnv::Quadrotor(Quadrotor::from_config(&config.quadrotor)?),
            EnvName::HopperStanding => AnyEnv::Standing(Standing::hopper(&config.hopper)?),
            EnvName::WalkerStanding => AnyEnv::Standing(Standing::walker(&config.walker)?),
        })
    }

    /// Which env this is.
    pub fn name(&self) -> EnvName {
        match self {
            AnyEnv::Acrobot(_) => EnvName::Acrobot,
            AnyEnv::Car(_) => EnvName::Car,
            AnyEnv::Quadrotor(_) => EnvName::Quadrotor,
            AnyEnv::Standing(s) => s.robot().env_name(),
        }
    }
}

impl Env for AnyEnv {
    fn spec(&self) -> &EnvSpec {
        dispatch!(self, e => e.spec())
    }
    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]) {
        dispatch!(self, e => e.reset(seed, obs_out))
    }
    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError> {
        dispatch!(self, e => e.step(action, obs_out))
    }
    fn observe_into(&self, obs_out: &mut [f32]) {
        dispatch!(self, e => e.observe_into(obs_out))
    }
    fn state_into(&self, out: &mut [f64]) {
        dispatch!(self, e => e.state_into(out))
    }
    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        dispatch!(self, e => e.set_state(state))
    }
}

/// The expert of each env: [`AcrobotExpert`], [`StanleyExpert`], [`QuadrotorLqr`],
/// [`StandingExpert`].
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyExpert {
    /// Energy-based swing-up for Acrobot.
    Acrobot(AcrobotExpert),
    /// Stanley + P speed control for the car.
    Car(StanleyExpert),
    /// LQR about hover for the quadrotor.
    Quadrotor(QuadrotorLqr),
    /// PD posture control with torso-pitch feedback for Hopper and Walker standing.
    Standing(StandingExpert),
}

impl AnyExpert {
    /// The expert for `env`, tuned for its parameters.
    pub fn for_env(env: &AnyEnv) -> Self {
        match env {
            AnyEnv::Acrobot(_) => AnyExpert::Acrobot(AcrobotExpert::default()),
            AnyEnv::Car(c) => AnyExpert::Car(StanleyExpert::for_env(c)),
            AnyEnv::Quadrotor(q) => AnyExpert::Quadrotor(QuadrotorLqr::new(q)),
            AnyEnv::Standing(s) => AnyExpert::Standing(StandingExpert::for_env(s)),
        }
    }
}

impl Expert<AnyEnv> for AnyExpert {
    /// # Panics
    /// If the expert was made for another kind of env (use [`AnyExpert::for_env`]), or
    /// `action_out` has the wrong length.
    fn act(&mut self, env: &AnyEnv, obs: &[f32], action_out: &mut [f32]) {
        match (self, env) {
            (AnyExpert::Acrobot(x), AnyEnv::Acrobot(e)) => x.act(e, obs, action_out),
            (AnyExpert::Car(x), AnyEnv::Car(e)) => x.act(e, obs, action_out),
            (AnyExpert::Quadrotor(x), AnyEnv::Quadrotor(e)) => x.act(e, obs, action_out),
            (AnyExpert::Standing(x), AnyEnv::Standing(e)) if x.robot() == e.robot() => {
                x.act(e, obs, action_out)
            }
            (_, e) => panic!("AnyExpert used on a {} env it was not made for", e.name()),
        }
    }
}

impl VecEnv<AnyEnv> {
    /// `num_envs` copies of the env `config` describes; env `i` is seeded from
    /// `(seed, ENV_STREAM, i)` at [`VecEnv::reset`].
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config, or `num_envs == 0`.
    pub fn from_config(
        config: &EnvConfig,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        if num_envs == 0 {
            return Err(ConfigError::Field {
                field: "num_envs",
                value: "0".into(),
                expected: "at least 1",
            });
        }
        let env = AnyEnv::from_config(config)?;
        Ok(VecEnv::new(vec![env; num_envs], seed))
    }
}
