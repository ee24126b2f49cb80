//! [`Method`]: how the reward that PPO optimises is obtained, and [`build_reward`], which
//! builds that reward from the expert data (a fit, a fresh discriminator, or the task reward).

use serde::{Deserialize, Serialize};

use crate::config::{ProxyConfig, ProxyMethod};
use crate::error::ProxyError;
use crate::fit::{fit_proxy, FitReport, FitTask};
use crate::gaifo::Discriminator;
use crate::gaifo_config::GaifoConfig;
use crate::reward::{ProxyReward, RewardTransform};
use crate::reward_model::RewardModel;

/// How the reward that PPO optimises is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// LSO-LLPM with llpm's conditioning of the loss (see docs/method.md).
    Llpm,
    /// LSO-LLPM with the paper's loss exactly as written.
    LlpmPaper,
    /// GAIfO: a discriminator on (s, s'), trained online.
    Gaifo,
    /// Quadratic Lyapunov function ‖W(s − s*)‖², no fitting.
    Quadratic,
    /// Neural Lyapunov Control's Lyapunov risk.
    LyapRisk,
    /// PPO on the env's task reward (the upper reference).
    TrueReward,
}

impl Method {
    /// Every method, in the order the command line lists them.
    pub const ALL: [Method; 6] = [
        Method::Llpm,
        Method::LlpmPaper,
        Method::Gaifo,
        Method::Quadratic,
        Method::LyapRisk,
        Method::TrueReward,
    ];

    /// The name on the command line and in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Llpm => "llpm",
            Method::LlpmPaper => "llpm-paper",
            Method::Gaifo => "gaifo",
            Method::Quadratic => "quadratic",
            Method::LyapRisk => "lyap-risk",
            Method::TrueReward => "true-reward",
        }
    }

    /// The proxy model this method fits, if it fits one.
    pub fn proxy_method(self) -> Option<ProxyMethod> {
        match self {
            Method::Llpm => Some(ProxyMethod::Llpm),
            Method::LlpmPaper => Some(ProxyMethod::LlpmPaper),
            Method::Quadratic => Some(ProxyMethod::Quadratic),
            Method::LyapRisk => Some(ProxyMethod::LyapRisk),
            Method::Gaifo | Method::TrueReward => None,
        }
    }

    /// Whether PPO trains with an entropy bonus: GAIfO trains without, as the paper does.
    pub fn entropy_bonus(self) -> bool {
        self != Method::Gaifo
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A method name that names no [`Method`].
#[derive(Debug, Clone, thiserror::Error)]
#[error("unknown method {got:?}, expected one of {expected}")]
pub struct UnknownMethod {
    /// The name given.
    pub got: String,
    /// The names there are.
    pub expected: String,
}

impl std::str::FromStr for Method {
    type Err = UnknownMethod;

    fn from_str(s: &str) -> Result<Self, UnknownMethod> {
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| UnknownMethod {
                got: s.to_string(),
                expected: Method::ALL.map(Method::as_str).join(", "),
            })
    }
}

/// The reward of a method, as [`build_reward`] makes it.
#[derive(Debug)]
pub struct BuiltReward {
    /// What the actors compute rewards with.
    pub reward: RewardModel,
    /// For GAIfO, the discriminator the learner keeps training.
    pub discriminator: Option<Discriminator>,
    /// For fitted proxies, how the fit went.
    pub fit: Option<FitReport>,
}

/// Builds the reward of `method` from the expert data in `task`: the task reward, a fresh
/// GAIfO discriminator (seeded with `discriminator_seed`), or a proxy fitted with `proxy`
/// (its `method` replaced by the method's own, seeded with `fit_seed`).
///
/// # Errors
/// A failed or degenerate fit.
pub fn build_reward(
    method: Method,
    task: FitTask<'_>,
    proxy: &ProxyConfig,
    gaifo: &GaifoConfig,
    fit_seed: u64,
    discriminator_seed: u64,
) -> Result<BuiltReward, ProxyError> {
    let Some(proxy_method) = method.proxy_method() else {
        return Ok(match method {
            Method::Gaifo => {
                let disc = Discriminator::new(task.dataset, gaifo.clone(), discriminator_seed);
                BuiltReward {
                    reward: RewardModel::Gaifo(disc.reward().clone()),
                    discriminator: Some(disc),
                    fit: None,
                }
            }
            _ => BuiltReward {
                reward: RewardModel::Task,
                discriminator: None,
                fit: None,
            },
        });
    };
    let proxy = ProxyConfig {
        method: proxy_method,
        ..proxy.clone()
    };
    let dt_s = task.dt_s;
    let (model, report) = fit_proxy(task, &proxy, fit_seed)?;
    Ok(BuiltReward {
        reward: RewardModel::Proxy(ProxyReward {
            model,
            transform: RewardTransform::from_config(&proxy, dt_s),
        }),
        discriminator: None,
        fit: Some(report),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_methods() {
        for m in Method::ALL {
            assert_eq!(m.as_str().parse::<Method>().unwrap(), m);
            assert_eq!(m.to_string(), m.as_str());
        }
        let err = "llpn".parse::<Method>().unwrap_err().to_string();
        assert!(err.contains("llpn") && err.contains("lyap-risk"), "{err}");
    }
}
