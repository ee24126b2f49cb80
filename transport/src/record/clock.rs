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
    fn now_is_the_system_clock_in_nanoseconds_since_the_epoch() {
        let ns = |t: SystemTime| t.duration_since(UNIX_EPOCH).unwrap().as_nanos() as u64;
        let before = ns(SystemTime::now());
        let now = now_ns();
        let after = ns(SystemTime::now());
        assert!(
            before <= now && now <= after,
            "{before} <= {now} <= {after}"
        );
        // Nanoseconds, not micro- or milliseconds: after 2020 in these units.
        assert!(now > 1_577_836_800_000_000_000, "{now}");
    }
}
