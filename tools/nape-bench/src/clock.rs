//! Clocks and gauges of this process (Linux `/proc`): wall time, on-CPU time of the calling
//! thread and of the whole process, resident memory, the load average. Each reads `None`
//! where its file does not exist, and the report says so instead of inventing a figure.
//!
//! The thread's clock (`schedstat`) is brought up to date only at the scheduler's ticks and
//! switches, so it lags by up to a tick: time windows of many steps, not of one.

use std::time::Instant;

pub use nape_study::measure::thread_cpu_seconds;

/// The kernel's clock tick of `/proc/self/stat` (`USER_HZ`, 100 on every Linux ABI).
const USER_HZ: f64 = 100.0;

/// On-CPU time of the whole process so far, s: user plus system time of every thread,
/// including threads that have finished (`/proc/self/stat` fields 14 and 15, in ticks of
/// 10 ms). The runtime's second FE thread lives for one step, so only this clock sees it.
pub fn process_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let rest = &text[text.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace().skip(11);
    let user: f64 = fields.next()?.parse().ok()?;
    let system: f64 = fields.next()?.parse().ok()?;
    Some((user + system) / USER_HZ)
}

/// A value of `/proc/self/status` in KiB (`VmHWM`, `VmRSS`), as MiB.
fn status_mib(key: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Peak resident memory of this process, MiB (`VmHWM`), since it started or since the last
/// [`reset_peak_memory`].
pub fn peak_resident_mib() -> Option<f64> {
    status_mib("VmHWM:")
}

/// Resident memory of this process now, MiB (`VmRSS`).
pub fn resident_mib() -> Option<f64> {
    status_mib("VmRSS:")
}

/// Resets the peak resident memory to the current resident memory (writing 5 to
/// `/proc/self/clear_refs`); whether it worked.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The 1-, 5- and 15-minute load averages (`/proc/loadavg`).
pub fn load_average() -> Option<[f64; 3]> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = text.split_whitespace().map(|v| v.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

/// The processor's name (`model name` of `/proc/cpuinfo`).
pub fn cpu_name() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("model name"))?;
    Some(line.split_once(':')?.1.trim().to_string())
}

/// Seconds of wall time, of the calling thread on a CPU and of the whole process on a CPU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elapsed {
    /// Wall time, s.
    pub wall: f64,
    /// On-CPU time of the calling thread, s.
    pub thread_cpu: Option<f64>,
    /// On-CPU time of every thread of the process, s (10 ms ticks).
    pub process_cpu: Option<f64>,
}

/// The three clocks, started together.
#[derive(Clone, Copy, Debug)]
pub struct Clocks {
    wall: Instant,
    thread_cpu: Option<f64>,
    process_cpu: Option<f64>,
}

impl Clocks {
    /// Starts the clocks.
    pub fn start() -> Clocks {
        Clocks {
            wall: Instant::now(),
            thread_cpu: thread_cpu_seconds(),
            process_cpu: process_cpu_seconds(),
        }
    }

    /// The time since [`Clocks::start`] on each clock.
    pub fn elapsed(&self) -> Elapsed {
        Elapsed {
            wall: self.wall.elapsed().as_secs_f64(),
            thread_cpu: self
                .thread_cpu
                .zip(thread_cpu_seconds())
                .map(|(a, b)| b - a),
            process_cpu: self
                .process_cpu
                .zip(process_cpu_seconds())
                .map(|(a, b)| b - a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_advance_while_the_thread_works() {
        let c = Clocks::start();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        let e = c.elapsed();
        assert!(e.wall > 0.0);
        if let Some(t) = e.thread_cpu {
            assert!(t > 0.0 && t <= e.wall + 0.02, "{e:?}");
        }
        assert!(e.process_cpu.is_none_or(|p| p >= 0.0));
    }

    #[test]
    fn gauges_read_plausible_values() {
        if let Some(peak) = peak_resident_mib() {
            let now = resident_mib().expect("VmRSS beside VmHWM");
            assert!(peak >= now * 0.99 && now > 0.0, "{peak} {now}");
        }
        if let Some(l) = load_average() {
            assert!(l.iter().all(|v| *v >= 0.0));
        }
    }
}
