//! CPU time and peak memory of this process: the learner's wait figures and peak RSS.

/// CPU time used so far by this process's threads, in seconds: the sum over
/// `/proc/self/task/*/schedstat` (nanoseconds), else utime + stime of `/proc/self/stat`
/// (clock ticks of 1/100 s); `None` where neither can be read.
pub fn cpu_seconds() -> Option<f64> {
    if let Some(ns) = threads_cpu_ns() {
        return Some(ns as f64 * 1e-9);
    }
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it, where
    // field 3 is index 0, so utime (field 14) and stime (15) are indices 11 and 12.
    let after_name = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<u64>().ok());
    Some((ticks(11)? + ticks(12)?) as f64 / 100.0)
}

/// The peak resident set size of this process so far, in bytes (`VmHWM` of
/// `/proc/self/status`); `None` where it cannot be read.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Sum of the first field (time on a CPU, ns) of every thread's schedstat; None if unavailable.
fn threads_cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let Ok(text) = std::fs::read_to_string(task.ok()?.path().join("schedstat")) else {
            continue; // the thread has just exited
        };
        total += text.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}
