//! Measures shared by both studies: on-CPU time of the calling thread, element quality.

use nape_format::Model;
use nape_runtime::World;

/// On-CPU time of the calling thread so far, in seconds, from `/proc/thread-self/schedstat`
/// (its first field, nanoseconds on the CPU); `None` where that file does not exist.
pub fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat")
        .or_else(|_| std::fs::read_to_string("/proc/self/schedstat"))
        .ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// A wall clock and an on-CPU clock started together.
#[derive(Clone, Copy, Debug)]
pub struct Clocks {
    wall: std::time::Instant,
    cpu: Option<f64>,
}

impl Clocks {
    /// Starts both clocks.
    pub fn start() -> Clocks {
        Clocks {
            wall: std::time::Instant::now(),
            cpu: thread_cpu_seconds(),
        }
    }

    /// Seconds of wall time and of on-CPU time (`None` without schedstat) since the start.
    pub fn elapsed(&self) -> (f64, Option<f64>) {
        let cpu = match (self.cpu, thread_cpu_seconds()) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        (self.wall.elapsed().as_secs_f64(), cpu)
    }
}

/// The smallest corner scaled Jacobian of any FE element of the world now (nape-volume's
/// measure, as nape-check and nape-sim report it); `None` without elements.
pub fn min_scaled_jacobian(model: &Model, world: &World) -> Option<f64> {
    nape_sim::min_scaled_jacobian(model, world, 0).map(|w| w.scaled_jacobian)
}
