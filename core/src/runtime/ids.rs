//! The identity of a run: its id, and its key in service names and Zenoh keys.
#![cfg(feature = "train")]

/// The run id as the key-safe string used in service names and Zenoh keys.
pub fn run_key(run_id: u64) -> String {
    format!("{run_id:016x}")
}

/// Parses [`run_key`]'s string.
///
/// # Errors
/// If `key` is not 1–16 hex digits.
pub fn parse_run_key(key: &str) -> anyhow::Result<u64> {
    let bad = |why: &dyn std::fmt::Display| {
        anyhow::anyhow!(
            "--run {key:?}: expected the run id as 16 hex digits, as `llpm train` prints it ({why})"
        )
    };
    // `from_str_radix` alone would also take a sign and any number of leading zeros.
    if let Some(c) = key.chars().find(|c| !c.is_ascii_hexdigit()) {
        return Err(bad(&format!("{c:?} is not a hex digit")));
    }
    if key.is_empty() || key.len() > 16 {
        return Err(bad(&format!("{} digits", key.len())));
    }
    u64::from_str_radix(key, 16).map_err(|e| bad(&e))
}

/// A run id unique on this host and across hosts with high probability: time, process id
/// and a counter, mixed. It names the run's services and keys; it never affects numbers.
pub fn new_run_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    llpm_sim::derive_seed(nanos, u64::from(std::process::id()), n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_keys_are_16_lowercase_hex_digits_and_parse_back() {
        for id in [0, 1, 0xff, 0x0123_4567_89ab_cdef, u64::MAX, new_run_id()] {
            let key = run_key(id);
            assert_eq!(key.len(), 16, "{key}");
            assert!(
                key.bytes()
                    .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)),
                "{key}"
            );
            assert_eq!(parse_run_key(&key).unwrap(), id, "{key}");
        }
        // Fewer digits and capitals are the same id.
        assert_eq!(parse_run_key("ff").unwrap(), 0xff);
        assert_eq!(parse_run_key("00000000000000FF").unwrap(), 0xff);
    }

    #[test]
    fn a_bad_run_key_is_named_with_what_was_expected() {
        for bad in [
            "",
            "xyz",
            "0x10",
            " ff",
            "ff\n",
            "-1",
            "+ff",
            "10000000000000000",
            "00000000000000000ff",
        ] {
            let err = parse_run_key(bad).expect_err(bad).to_string();
            assert!(err.contains(&format!("{bad:?}")), "{bad:?}: {err}");
            assert!(err.contains("16 hex digits"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn run_ids_differ_from_call_to_call() {
        let ids: Vec<u64> = (0..100).map(|_| new_run_id()).collect();
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), ids.len());
    }
}
