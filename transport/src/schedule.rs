//! [`Take`]: the collection schedule both sides of the rollout channel keep. The learner's
//! take rule decides which batches an iteration trains on; an actor's allowance follows from
//! it (how many batches it sends per version), so both read the same `[actors] take`.

use serde::{Deserialize, Serialize};

/// `[actors] take`: which batches an iteration trains on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Take {
    /// The first `actors` batches of the version.
    #[default]
    Fixed,
    /// Every batch the fleet delivers for the version (or within the lag window).
    All,
}
