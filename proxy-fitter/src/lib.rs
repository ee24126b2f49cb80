//! llpm-proxy: proxy models (LLPM, Lyapunov risk, quadratic), the GAIfO discriminator,
//! reward transforms, and expert dataset I/O (NPZ and CSV).
//! Depends on llpm-nn only: knows nothing of simulators or transport.
#![warn(missing_docs)]

mod config;
pub mod dataset;
mod error;
mod fit;
mod gaifo;
mod loss;
mod method;
mod model;
mod reward;
mod reward_model;
mod spans;

pub use config::{ProxyConfig, ProxyMethod, QuadraticScale, RewardShape};
pub use dataset::{DatasetFormat, ExpertDataset};
pub use error::{DatasetError, ProxyError};
pub use fit::{fit_proxy, FitReport, FitTask, LossTermsReport};
pub use gaifo::{Discriminator, GaifoConfig, GaifoReward, GaifoScratch, GaifoStats, LOGIT_CLIP};
pub use loss::{llpm_loss, lyap_risk_loss, LlpmLossParams, LossTerms};
pub use method::{build_reward, BuiltReward, Method, UnknownMethod};
pub use model::{ProxyModel, ProxyScratch};
pub use reward::{ProxyReward, ProxyRewardScratch, RewardTransform};
pub use reward_model::{RewardModel, RewardScratch, Terminal};
