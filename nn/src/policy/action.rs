//! The action space a policy acts in, and how files name it.

use crate::limits::MAX_LAYER_WIDTH;

/// The action space a policy acts in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyAction {
    /// `act_dim` continuous actions, normalised to [−1, 1] by the env; a diagonal Gaussian
    /// with a state-independent log-std.
    Continuous {
        /// Number of action entries.
        act_dim: usize,
    },
    /// One of `n` actions, written as one `f32` holding the index; a categorical over logits.
    Discrete {
        /// Number of actions.
        n: usize,
    },
}

impl PolicyAction {
    /// Entries one action occupies on the wire: `act_dim`, or 1 for a discrete index.
    pub fn wire_dim(self) -> usize {
        match self {
            PolicyAction::Continuous { act_dim } => act_dim,
            PolicyAction::Discrete { .. } => 1,
        }
    }

    /// Width of the network's output: means or logits.
    pub fn head_dim(self) -> usize {
        match self {
            PolicyAction::Continuous { act_dim } => act_dim,
            PolicyAction::Discrete { n } => n,
        }
    }

    /// The action space as files name it: `continuous:{act_dim}` or `discrete:{n}`.
    pub fn to_text(self) -> String {
        match self {
            PolicyAction::Continuous { act_dim } => format!("continuous:{act_dim}"),
            PolicyAction::Discrete { n } => format!("discrete:{n}"),
        }
    }

    pub(crate) fn from_text(text: &str) -> Option<Self> {
        let (kind, n) = text.split_once(':')?;
        let n: usize = n.parse().ok().filter(|&n| n > 0 && n <= MAX_LAYER_WIDTH)?;
        match kind {
            "continuous" => Some(PolicyAction::Continuous { act_dim: n }),
            "discrete" => Some(PolicyAction::Discrete { n }),
            _ => None,
        }
    }
}
