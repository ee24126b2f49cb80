//! What a policy file says about its inputs and outputs, in its safetensors metadata, so that
//! whoever runs it elsewhere knows what to feed it and what its output commands:
//!
//! | key | value |
//! |---|---|
//! | `llpm.env` | the env's name |
//! | `llpm.obs_names` | the observation entries, comma-separated, in order |
//! | `llpm.action_names` | the action entries, comma-separated, in order |
//! | `llpm.action_low`, `llpm.action_high` | the action box, comma-separated (discrete: `0` and `n − 1`) |
//! | `llpm.action_output` | what the network's output is and how it becomes an action |
//! | `llpm.action_scaling` | JSON: per action entry `{name, quantity, unit, offset, scale}`, the command being `offset + scale × a` |
//! | `llpm.goal_obs` | the equilibrium observation `s*`, comma-separated |
//! | `llpm.target_pose` | standing tasks only: JSON `{qpos entry: value}`, the pose to hold |
//!
//! Files written before these keys existed still load: [`PolicyInfo::read`] leaves what is
//! missing empty.

use llpm_nn::TensorFile;
use llpm_sim::{ActionSpace, EnvSpec, Robot};
use serde::Serialize;

/// One action entry's meaning.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ActionEntry {
    /// The entry's name (the env's `action_names`).
    pub name: String,
    /// The physical quantity it commands.
    pub quantity: String,
    /// Its unit.
    pub unit: String,
    /// The command at action 0.
    pub offset: f64,
    /// The command per unit of action.
    pub scale: f64,
}

/// The description of a policy's inputs and outputs, as written to and read from its file.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PolicyInfo {
    /// `llpm.env`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub env: Option<String>,
    /// `llpm.method`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// `llpm.obs_names`.
    pub obs_names: Vec<String>,
    /// `llpm.action_names`.
    pub action_names: Vec<String>,
    /// `llpm.action_low`.
    pub action_low: Vec<f64>,
    /// `llpm.action_high`.
    pub action_high: Vec<f64>,
    /// `llpm.action_output`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_output: Option<String>,
    /// `llpm.action_scaling`.
    pub action_scaling: Vec<ActionEntry>,
    /// `llpm.goal_obs`.
    pub goal_obs: Vec<f64>,
    /// `llpm.target_pose`: (qpos entry, value).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub target_pose: Vec<(String, f64)>,
}

/// What the output of a policy for `space` is.
fn action_output(space: &ActionSpace) -> String {
    match space {
        ActionSpace::Discrete { n } => format!(
            "logits of a categorical over {n} actions; the action is the index (deterministic: the arg-max), commanding offset + scale × index"
        ),
        ActionSpace::Continuous { .. } => "the mean of a Gaussian (deterministic action; `log_std` its spread), clipped by the env to [action_low, action_high], commanding offset + scale × action per entry".into(),
    }
}

impl PolicyInfo {
    /// The description of a policy for the env of `spec`, trained by `method`.
    pub fn of(spec: &EnvSpec, method: &str) -> Self {
        let (low, high) = match &spec.action_space {
            ActionSpace::Discrete { n } => (vec![0.0], vec![n.saturating_sub(1) as f64]),
            ActionSpace::Continuous { low, high } => (
                low.iter().map(|&v| f64::from(v)).collect(),
                high.iter().map(|&v| f64::from(v)).collect(),
            ),
        };
        let robot = match spec.name.parse() {
            Ok(llpm_sim::EnvName::HopperStanding) => Some(Robot::Hopper),
            Ok(llpm_sim::EnvName::WalkerStanding) => Some(Robot::Walker),
            _ => None,
        };
        // The standing pose is `qpos[1..]`, the first observation entries.
        let target_pose = robot.map_or_else(Vec::new, |r| {
            spec.obs_names
                .iter()
                .zip(r.standing_pose())
                .map(|(name, &v)| (name.clone(), v))
                .collect()
        });
        Self {
            env: Some(spec.name.clone()),
            method: Some(method.to_string()),
            obs_names: spec.obs_names.clone(),
            action_names: spec.action_names.clone(),
            action_low: low,
            action_high: high,
            action_output: Some(action_output(&spec.action_space)),
            action_scaling: spec
                .action_names
                .iter()
                .zip(&spec.action_scaling)
                .map(|(name, s)| ActionEntry {
                    name: name.clone(),
                    quantity: s.quantity.clone(),
                    unit: s.unit.clone(),
                    offset: s.offset,
                    scale: s.scale,
                })
                .collect(),
            goal_obs: spec.goal_obs.iter().map(|&v| f64::from(v)).collect(),
            target_pose,
        }
    }

    /// The metadata entries (key, value) of [`Self::of`], for `Policy::save`.
    pub fn metadata(&self) -> Vec<(String, String)> {
        let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
        let mut out = Vec::new();
        let mut put = |k: &str, v: String| out.push((k.to_string(), v));
        if let Some(env) = &self.env {
            put("llpm.env", env.clone());
        }
        if let Some(method) = &self.method {
            put("llpm.method", method.clone());
        }
        put("llpm.obs_names", self.obs_names.join(","));
        put("llpm.action_names", self.action_names.join(","));
        put("llpm.action_low", join(&self.action_low));
        put("llpm.action_high", join(&self.action_high));
        if let Some(text) = &self.action_output {
            put("llpm.action_output", text.clone());
        }
        put(
            "llpm.action_scaling",
            serde_json::to_string(&self.action_scaling).expect("action scaling serialises"),
        );
        put("llpm.goal_obs", join(&self.goal_obs));
        if !self.target_pose.is_empty() {
            // An object in the observation's order.
            let pose: Vec<String> = self
                .target_pose
                .iter()
                .map(|(k, v)| format!("{}:{}", serde_json::json!(k), serde_json::json!(v)))
                .collect();
            put("llpm.target_pose", format!("{{{}}}", pose.join(",")));
        }
        out
    }

    /// What `file` says; keys it lacks (older files) or cannot parse stay empty.
    pub fn read(file: &TensorFile) -> Self {
        let text = |k: &str| file.metadata(k).map(str::to_string);
        let list = |k: &str| -> Vec<String> {
            text(k).map_or_else(Vec::new, |t| {
                t.split(',')
                    .filter(|s| !s.is_empty())
                    .map(str::to_string)
                    .collect()
            })
        };
        let numbers = |k: &str| -> Vec<f64> {
            list(k)
                .iter()
                .map(|s| s.parse())
                .collect::<Result<_, _>>()
                .unwrap_or_default()
        };
        let obs_names = list("llpm.obs_names");
        let mut target_pose: Vec<(String, f64)> = text("llpm.target_pose")
            .and_then(|t| serde_json::from_str::<serde_json::Map<_, _>>(&t).ok())
            .map_or_else(Vec::new, |m| {
                m.into_iter()
                    .filter_map(|(k, v)| Some((k, v.as_f64()?)))
                    .collect()
            });
        // JSON objects are unordered: back in the observation's order.
        target_pose.sort_by_key(|(k, _)| obs_names.iter().position(|n| n == k));
        Self {
            env: text("llpm.env"),
            method: text("llpm.method"),
            obs_names,
            action_names: list("llpm.action_names"),
            action_low: numbers("llpm.action_low"),
            action_high: numbers("llpm.action_high"),
            action_output: text("llpm.action_output"),
            action_scaling: text("llpm.action_scaling")
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or_default(),
            goal_obs: numbers("llpm.goal_obs"),
            target_pose,
        }
    }

    /// Lines for a person: what goes in, what comes out (what the file says of it).
    pub fn describe(&self) -> String {
        let mut out = String::new();
        if let (Some(env), Some(method)) = (&self.env, &self.method) {
            out += &format!("policy trained on {env} by {method}\n");
        }
        if !self.obs_names.is_empty() {
            out += &format!("observations: {}\n", self.obs_names.join(", "));
        }
        if !self.action_scaling.is_empty() {
            let actions: Vec<String> = self
                .action_scaling
                .iter()
                .map(|a| {
                    let short = |x: f64| (x * 1e6).round() / 1e6;
                    format!(
                        "{} ({} = {} + {} × a, {})",
                        a.name,
                        a.quantity,
                        short(a.offset),
                        short(a.scale),
                        a.unit
                    )
                })
                .collect();
            out += &format!("actions: {}\n", actions.join(", "));
        } else if !self.action_names.is_empty() {
            out += &format!("actions: {}\n", self.action_names.join(", "));
        }
        if !self.target_pose.is_empty() {
            let pose: Vec<String> = self
                .target_pose
                .iter()
                .map(|(k, v)| format!("{k} = {v:.4}"))
                .collect();
            out += &format!("target pose: {}\n", pose.join(", "));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_sim::{AnyEnv, Env, EnvConfig, EnvName};

    fn spec(name: EnvName) -> EnvSpec {
        let env = AnyEnv::from_config(&EnvConfig::named(name.as_str()).unwrap()).unwrap();
        env.spec().clone()
    }

    #[test]
    fn every_env_describes_each_action_entry() {
        for name in EnvName::ALL {
            let spec = spec(name);
            assert_eq!(
                spec.action_scaling.len(),
                spec.action_names.len(),
                "{name:?}"
            );
            assert!(
                spec.action_scaling.iter().all(|s| s.scale > 0.0),
                "{name:?}"
            );
        }
    }

    #[test]
    fn the_metadata_reads_back_as_written_and_names_the_env_spec() {
        for name in EnvName::ALL {
            let spec = spec(name);
            let info = PolicyInfo::of(&spec, "llpm");
            let mut file = TensorFile::new();
            for (k, v) in info.metadata() {
                file.set_metadata(&k, &v);
            }
            let back = PolicyInfo::read(&file);
            assert_eq!(back, info, "{name:?}");
            assert_eq!(back.obs_names, spec.obs_names);
            assert_eq!(back.action_names, spec.action_names);
            assert_eq!(back.action_scaling.len(), spec.action_names.len());
            let standing = matches!(name, EnvName::HopperStanding | EnvName::WalkerStanding);
            assert_eq!(!back.target_pose.is_empty(), standing, "{name:?}");
        }
    }

    #[test]
    fn the_standing_target_pose_names_the_qpos_entries_of_the_goal() {
        let spec = spec(EnvName::HopperStanding);
        let info = PolicyInfo::of(&spec, "llpm");
        assert_eq!(info.target_pose.len(), 5);
        assert_eq!(info.target_pose[0].0, "qpos.rootz");
        for (k, (name, value)) in info.target_pose.iter().enumerate() {
            assert_eq!(name, &spec.obs_names[k]);
            assert!((value - f64::from(spec.goal_obs[k])).abs() < 1e-6, "{name}");
        }
        assert!(info.describe().contains("target pose: qpos.rootz = 1.2075"));
        // Car: the scale is the car's limits.
        let car = PolicyInfo::of(&spec_car(), "llpm");
        assert_eq!(car.action_scaling[0].quantity, "acceleration");
        assert_eq!(car.action_low, [-1.0, -1.0]);
    }

    fn spec_car() -> EnvSpec {
        spec(EnvName::Car)
    }

    #[test]
    fn an_older_file_without_the_keys_reads_as_empty() {
        let mut file = TensorFile::new();
        file.set_metadata("llpm.env", "car");
        file.set_metadata("llpm.action_scaling", "not json");
        let info = PolicyInfo::read(&file);
        assert_eq!(info.env.as_deref(), Some("car"));
        assert!(info.obs_names.is_empty() && info.action_scaling.is_empty());
        assert_eq!(info.describe(), "");
    }
}
