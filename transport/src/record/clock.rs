//! The clock recordings are stamped with.

use std::time::{SystemTime, UNIX_EPOCH};

/// Nanoseconds since the UNIX epoch, now (0 before 1970, `u64::MAX` after 2554).
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn now_is_after_2020() {
        assert!(now_ns() > 1_577_836_800_000_000_000);
    }
}
