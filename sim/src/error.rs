//! Error types of llpm-sim.

/// An action passed to [`crate::Env::step`] or [`crate::VecEnv::step`] was not valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    /// The action slice has the wrong number of entries.
    #[error("action has {got} entries, expected {expected}")]
    Len {
        /// Entries received.
        got: usize,
        /// Entries the action space needs.
        expected: usize,
    },
    /// An entry is NaN or infinite.
    #[error("action entry {index} is {value}, expected a finite number")]
    NotFinite {
        /// Position of the bad entry.
        index: usize,
        /// The value found.
        value: f32,
    },
    /// A discrete action is not an integer in `0..n`.
    #[error("discrete action {value} is not an integer in 0..{n}")]
    Discrete {
        /// The value found.
        value: f32,
        /// Number of discrete actions.
        n: usize,
    },
    /// A [`crate::VecEnv`] action for one env was bad.
    #[error("env {env}: {source}")]
    InEnv {
        /// Index of the env in the VecEnv.
        env: usize,
        /// What was wrong.
        #[source]
        source: Box<ActionError>,
    },
}

/// A state passed to [`crate::Env::set_state`] was not valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// The state slice has the wrong number of entries.
    #[error("state has {got} entries, expected {expected}")]
    Len {
        /// Entries received.
        got: usize,
        /// Entries the env's state needs (`spec().state_names.len()`).
        expected: usize,
    },
    /// An entry is NaN or infinite, or out of its range.
    #[error("state entry `{name}` is {value}, expected {expected}")]
    Value {
        /// Name of the entry (from `spec().state_names`).
        name: String,
        /// The value found.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

/// An env configuration (the `[env]` table) could not be turned into an env.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field has a value out of its range.
    #[error("env.{field} = {value}: expected {expected}")]
    Field {
        /// Dotted key below `[env]`, e.g. `car.delay_steps`.
        field: &'static str,
        /// The value found, formatted.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A waypoint file embedded in the crate could not be parsed.
    #[error("path data {name}: line {line}: {message}")]
    PathData {
        /// Name of the path.
        name: &'static str,
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// An env name that is not known.
    #[error("unknown env `{0}`, expected one of: acrobot, car, quadrotor, hopper-standing, walker-standing")]
    UnknownEnv(String),
}

impl ConfigError {
    /// Checks each `(key, value)` with `ok`; the first that fails is a [`ConfigError::Field`]
    /// naming the key, its value and `expected`.
    pub(crate) fn check_fields<T: Copy + ToString>(
        fields: &[(&'static str, T)],
        ok: impl Fn(T) -> bool,
        expected: &'static str,
    ) -> Result<(), ConfigError> {
        match fields.iter().find(|(_, value)| !ok(*value)) {
            Some(&(field, value)) => Err(ConfigError::Field {
                field,
                value: value.to_string(),
                expected,
            }),
            None => Ok(()),
        }
    }
}

/// The buffers passed to [`crate::VecEnv::step`] or [`crate::VecEnv::reset`] have wrong sizes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VecEnvError {
    /// One of the flat buffers has the wrong length.
    #[error("buffer `{buffer}` has {got} entries, expected {expected}")]
    BufferLen {
        /// Name of the buffer (`actions`, `obs`, ...).
        buffer: &'static str,
        /// Entries received.
        got: usize,
        /// Entries expected (`E × dim`).
        expected: usize,
    },
    /// An action was bad.
    #[error(transparent)]
    Action(#[from] ActionError),
}
