//! `rollout-header`: `RolloutHeader::from_bytes`, then the layout check every receiver makes
//! before it sizes anything by the header; a decoded header must encode to the same bytes.
//!
//! Seeds: the headers of the `rollout` target's seeds.

use llpm_transport::rollout::ROLLOUT_HEADER_BYTES;
use llpm_transport::RolloutHeader;

use crate::target::{Rejection, Shape, Target};

/// The rollout header target.
pub struct RolloutHeaderTarget {
    seeds: Vec<Vec<u8>>,
}

impl RolloutHeaderTarget {
    /// Takes the headers of the rollout seeds.
    pub fn new() -> Self {
        let seeds = super::rollout::seed_messages()
            .into_iter()
            .map(|m| m[..ROLLOUT_HEADER_BYTES].to_vec())
            .collect();
        Self { seeds }
    }
}

impl Target for RolloutHeaderTarget {
    fn name(&self) -> &'static str {
        "rollout-header"
    }

    fn seeds(&self) -> Vec<Vec<u8>> {
        self.seeds.clone()
    }

    fn shape(&self) -> Shape {
        Shape {
            f32_body: None,
            ..super::rollout::header_shape()
        }
    }

    fn run(&mut self, input: &[u8]) -> Result<(), Rejection> {
        let header = RolloutHeader::from_bytes(input)?;
        assert_eq!(
            header.to_bytes()[..],
            input[..ROLLOUT_HEADER_BYTES],
            "a decoded header encodes to other bytes"
        );
        let body_len = header.layout().check()?;
        std::hint::black_box(body_len);
        Ok(())
    }
}
