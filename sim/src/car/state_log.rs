//! The rules of a car's `/car/state` log, shared by every reader of it (the car runtime's
//! `llpm_deploy::read_log` and the Python package, which does not link the runtime): the
//! topic, schema and observation names a state record carries, the bound on a log's size,
//! the check of a record's observation names, and how the logged cycles split into drives.
//! Pure: the MCAP reading stays with each reader.

/// The topic of the cycles' states.
pub const STATE_TOPIC: &str = "/car/state";
/// The schema name of `/car/state`.
pub const STATE_SCHEMA: &str = "llpm.car.State";
/// The names of the four features in `/car/state` (the car env's observation names).
pub const OBS_NAMES: [&str; 4] = ["speed_error", "heading_error", "lateral_error", "speed"];
/// The largest car log read (a car writes ~300 bytes a cycle compressed: days of driving).
pub const MAX_LOG_BYTES: u64 = 2 << 30;

/// Checks a log's size against [`MAX_LOG_BYTES`].
///
/// # Errors
/// The reason, when the log is larger.
pub fn check_log_size(size: u64) -> Result<(), String> {
    if size > MAX_LOG_BYTES {
        return Err(format!(
            "{size} bytes, more than the {MAX_LOG_BYTES} a car log may have"
        ));
    }
    Ok(())
}

/// Checks a state record's `obs_names` against [`OBS_NAMES`].
///
/// # Errors
/// The reason, naming what was found and what was expected.
pub fn check_obs_names(names: &[String]) -> Result<(), String> {
    if names != OBS_NAMES {
        return Err(format!("obs_names {names:?}, expected {OBS_NAMES:?}"));
    }
    Ok(())
}

/// The drives of the logged `cycles` (in log order): each a maximal run of consecutive cycles
/// in which a policy drove the car, followed by the first stopped cycle after it (the state
/// its last command led to). `number_of` gives a record's cycle number, `driving` whether a
/// policy drove in it. Drives of fewer than two states are left out; a gap in the cycle
/// numbers (a lost message) ends a drive.
///
/// # Examples
/// ```
/// use llpm_sim::car::state_log::drives;
/// // (cycle, driving): 1-2 driven then stopped at 3; 5 alone; 7-8 driven to the end.
/// let cycles = [(0, false), (1, true), (2, true), (3, false), (5, true), (7, true), (8, true)];
/// let found: Vec<Vec<u64>> = drives(&cycles, |c| c.0, |c| c.1)
///     .iter()
///     .map(|d| d.iter().map(|c| c.0).collect())
///     .collect();
/// assert_eq!(found, [vec![1, 2, 3], vec![7, 8]]);
/// ```
pub fn drives<T>(
    cycles: &[T],
    number_of: impl Fn(&T) -> u64,
    driving: impl Fn(&T) -> bool,
) -> Vec<&[T]> {
    let mut drives = Vec::new();
    let mut start: Option<usize> = None;
    for i in 0..cycles.len() {
        let contiguous =
            i > 0 && number_of(&cycles[i]) == number_of(&cycles[i - 1]).wrapping_add(1);
        let driving = driving(&cycles[i]);
        match start {
            Some(s) if !contiguous => {
                drives.push(&cycles[s..i]);
                start = driving.then_some(i);
            }
            Some(s) if !driving => {
                drives.push(&cycles[s..=i]);
                start = None;
            }
            Some(_) => {}
            None if driving => start = Some(i),
            None => {}
        }
    }
    if let Some(s) = start {
        drives.push(&cycles[s..]);
    }
    drives.retain(|d| d.len() >= 2);
    drives
}
