//! llpm-proxy: proxy models (LLPM, Lyapunov risk, quadratic), the GAIfO discriminator,
//! reward transforms, and expert dataset I/O (NPZ and CSV).
//! Depends on llpm-nn only: knows nothing of simulators or transport.
#![warn(missing_docs)]

mod config;
mod config_checks;
pub mod dataset;
mod error;
mod fit;
mod gaifo;
mod gaifo_config;
mod loss;
mod method;
mod model;
mod reward;
mod reward_model;
#[cfg(test)]
mod robustness;
mod spans;

pub use config::{
    FitGate, ProxyConfig, ProxyMethod, QuadraticScale, RateLoss, RewardShape, VForm,
    MAX_FIT_UPDATES,
};
pub use config_checks::MAX_BATCH_SIZE;
pub use dataset::{DatasetFormat, ExpertDataset};
pub use error::{DatasetError, GaifoConfigError, ProxyConfigError, ProxyError};
pub use fit::{fit_proxy, FitReport, FitTask, LossTermsReport};
pub use gaifo::{
    Discriminator, GaifoReward, GaifoScratch, GaifoStats, LOGIT_CLIP, PENALTY_STEP,
    REWARD_NORM_EPSILON,
};
pub use gaifo_config::{GaifoConfig, MAX_GAIFO_UPDATES, MAX_GAIFO_UPDATE_EVERY, MAX_GRAD_PENALTY};
pub use loss::{llpm_loss, lyap_risk_loss, LlpmLossParams, LossTerms};
pub use method::{build_reward, BuiltReward, Method, UnknownMethod};
pub use model::{ProxyModel, ProxyScratch};
pub use reward::{ProxyReward, ProxyRewardScratch, RewardTransform, MAX_TRANSFORM_PARAM};
pub use reward_model::{RewardModel, RewardScratch, Terminal};
