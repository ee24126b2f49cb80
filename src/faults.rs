//! The test-only fault injections, in one list: each `LLPM_FAULT_*` variable the tests set to
//! make a process misbehave on purpose, and the warning every process logs when one is set.
//! Builds without the `fault-injection` feature (the car's) ignore them, and say so.

/// Every fault variable and what it does (docs/architecture.md, "Fault injection").
pub const FAULTS: [(&str, &str); 7] = [
    (
        "LLPM_FAULT_PANIC",
        "`1`: the process panics at its start; `thread`: a thread does",
    ),
    (
        "LLPM_FAULT_ACTOR_EXIT",
        "the actor whose id it holds exits at once with an error",
    ),
    (
        "LLPM_FAULT_SLOW_ACTOR",
        "`ID:MS`: actor ID pauses MS milliseconds after each batch",
    ),
    (
        "LLPM_FAULT_SLOW_UPDATE_MS",
        "each learner update waits this many milliseconds",
    ),
    (
        "LLPM_FAULT_TENSORBOARD_FILE",
        "the TensorBoard events go to this file (e.g. /dev/full)",
    ),
    (
        "LLPM_FAULT_CAR_LOG_FULL_AFTER",
        "the car's log fails as on a full disk after N cycles",
    ),
    (
        "LLPM_FAULT_STALL_TELEMETRY_MS",
        "each car telemetry put waits this many milliseconds",
    ),
];

/// Logs a warning for every `LLPM_FAULT_*` variable set: what it does, or that this build or
/// llpm ignores it.
pub fn warn_if_set() {
    for (name, value) in std::env::vars_os() {
        let name = name.to_string_lossy();
        if !name.starts_with("LLPM_FAULT_") {
            continue;
        }
        let value = value.to_string_lossy();
        match FAULTS.iter().find(|(known, _)| *known == name) {
            Some(_) if !cfg!(feature = "fault-injection") => tracing::warn!(
                "{name}={value:?} is set, but this build has no fault injection: ignored"
            ),
            Some((_, what)) => {
                tracing::warn!("FAULT INJECTION (tests only): {name}={value:?}: {what}")
            }
            None => tracing::warn!(
                "{name} is no fault llpm knows (docs/architecture.md, \"Fault injection\"): ignored"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::FAULTS;

    #[test]
    fn the_list_names_every_fault_the_crates_read() {
        let names: Vec<&str> = FAULTS.iter().map(|(n, _)| *n).collect();
        for name in [
            llpm_deploy::log::FAULT_LOG_FULL_ENV,
            llpm_deploy::outbox::FAULT_STALL_TELEMETRY_ENV,
            crate::panic_hook::FAULT_PANIC_ENV,
        ] {
            assert!(names.contains(&name), "{name} is missing from FAULTS");
        }
        #[cfg(feature = "train")]
        for name in [
            llpm_core::runtime::actor_process::FAULT_EXIT_ENV,
            llpm_core::runtime::actor_process::FAULT_SLOW_ENV,
            llpm_core::train::FAULT_SLOW_UPDATE_ENV,
            llpm_core::tensorboard::FAULT_TENSORBOARD_FILE_ENV,
        ] {
            assert!(names.contains(&name), "{name} is missing from FAULTS");
        }
    }
}
