//! One timed run: a fresh `World` with one thread count and Newton setting, stepped frame by
//! frame; each step's wall time taken (only `World::step` counts), the on-CPU clocks over the
//! whole run, each frame's skin compared with the reference's.

use nape_format::Model;
use nape_runtime::{Integrator, Options, World};
use serde::Serialize;

use crate::BenchError;
use std::time::Instant;

use crate::clock::Clocks;
use crate::reference::Frames;

/// The time integrator of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum BenchIntegrator {
    /// Backward Euler (the runtime's default).
    BackwardEuler,
    /// BDF2 (`Integrator::Bdf2`).
    Bdf2,
}

impl BenchIntegrator {
    /// The name in tables: `backward Euler` or `BDF2`.
    pub fn label(self) -> &'static str {
        match self {
            BenchIntegrator::BackwardEuler => "backward Euler",
            BenchIntegrator::Bdf2 => "BDF2",
        }
    }
}

/// What a run varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Setting {
    /// The time integrator.
    pub integrator: BenchIntegrator,
    /// `Options::threads`.
    pub threads: usize,
    /// `Options::newton_iterations` (0: one linearized solve per step).
    pub newton_iterations: usize,
    /// `Options::reduced_modes` (0: the full FE model; else each FE piece as a frame and
    /// this many modes).
    pub reduced_modes: usize,
    /// `Options::reduced_min_nodes` (0: every piece reduced).
    pub reduced_min_nodes: usize,
}

impl Setting {
    /// How the FE bodies are simulated: `full FE` or `reduced, N modes`.
    pub fn fe_label(&self) -> String {
        if self.reduced_modes == 0 {
            "full FE".into()
        } else if self.reduced_min_nodes > 0 {
            format!(
                "reduced, {} modes, pieces of ≥ {} nodes",
                self.reduced_modes, self.reduced_min_nodes
            )
        } else {
            format!("reduced, {} modes", self.reduced_modes)
        }
    }

    /// The runtime options: the integrator, direct solve, the default Newton tolerance.
    pub fn options(&self) -> Options {
        Options {
            integrator: match self.integrator {
                BenchIntegrator::BackwardEuler => Integrator::BackwardEuler,
                BenchIntegrator::Bdf2 => Integrator::Bdf2,
            },
            newton_iterations: self.newton_iterations,
            threads: self.threads,
            reduced_modes: self.reduced_modes,
            reduced_min_nodes: self.reduced_min_nodes,
            ..Options::default()
        }
    }
}

/// The skin error of a run against the reference, over every frame and skin vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SkinError {
    /// Root mean square of the vertex distance, mm.
    pub rms_mm: f64,
    /// Largest vertex distance, mm.
    pub max_mm: f64,
    /// Time of the frame with the largest RMS, s.
    pub worst_frame_s: f64,
    /// RMS of that frame, mm.
    pub worst_frame_rms_mm: f64,
}

/// Accumulates [`SkinError`] frame by frame.
#[derive(Clone, Debug, Default)]
pub struct ErrorSum {
    sum: f64,
    count: usize,
    max: f64,
    worst: (f64, f64),
}

impl ErrorSum {
    /// Adds the frame at time `t` (s): `got` against `want`, m.
    pub fn add(&mut self, t: f64, got: &[[f64; 3]], want: &[[f64; 3]]) {
        let mut frame = 0.0;
        for (a, b) in got.iter().zip(want) {
            let d2: f64 = (0..3).map(|c| (a[c] - b[c]).powi(2)).sum();
            frame += d2;
            self.max = self.max.max(d2.sqrt());
        }
        self.sum += frame;
        self.count += got.len().min(want.len());
        let rms = (frame / got.len().max(1) as f64).sqrt();
        if rms > self.worst.1 || self.worst == (0.0, 0.0) {
            self.worst = (t, rms);
        }
    }

    /// The error so far.
    pub fn finish(&self) -> SkinError {
        SkinError {
            rms_mm: 1e3 * (self.sum / self.count.max(1) as f64).sqrt(),
            max_mm: 1e3 * self.max,
            worst_frame_s: self.worst.0,
            worst_frame_rms_mm: 1e3 * self.worst.1,
        }
    }
}

/// The figures of one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunResult {
    /// What was varied.
    pub setting: Setting,
    /// Steps taken.
    pub steps: usize,
    /// Wall time in `World::step`, s.
    pub wall_seconds: f64,
    /// On-CPU time of the stepping thread over the run, s (includes the skin comparison
    /// between steps, a few microseconds a step).
    pub thread_cpu_seconds: Option<f64>,
    /// On-CPU time of every thread over the run, s (10 ms ticks).
    pub process_cpu_seconds: Option<f64>,
    /// Median wall time of one step, ms.
    pub median_step_ms: f64,
    /// Linear solves per step, mean.
    pub solves_per_step: f64,
    /// Most inverted elements after a step.
    pub max_inverted: usize,
    /// Skin error against the reference.
    pub error: SkinError,
}

impl RunResult {
    /// Steps per second of wall time.
    pub fn steps_per_wall_second(&self) -> f64 {
        self.steps as f64 / self.wall_seconds
    }

    /// Steps per second of the stepping thread's on-CPU time.
    pub fn steps_per_cpu_second(&self) -> Option<f64> {
        self.thread_cpu_seconds.map(|c| self.steps as f64 / c)
    }
}

/// Steps `model` with `setting` for `reference.len()` frames of `dt`, timing every step;
/// `bar` advances once per step.
pub fn run(
    model: &Model,
    setting: Setting,
    dt: f64,
    reference: &Frames,
    bar: &indicatif::ProgressBar,
) -> Result<RunResult, BenchError> {
    let what = format!(
        "run with {} thread(s), {} Newton iteration(s), {}",
        setting.threads,
        setting.newton_iterations,
        setting.fe_label()
    );
    let mut world = World::new(model, setting.options()).map_err(|source| BenchError::Runtime {
        what: what.clone(),
        source,
    })?;
    let mut walls = Vec::with_capacity(reference.len());
    let (mut solves, mut max_inverted) = (0, 0);
    let mut errors = ErrorSum::default();
    let mut skin = Vec::new();
    // The on-CPU clocks span the whole run: schedstat is only brought up to date at the
    // scheduler's ticks and switches, so windows of one step would each lose part of a tick.
    let clocks = Clocks::start();
    for (step, want) in reference.iter().enumerate() {
        let wall = Instant::now();
        let report = world.step(dt).map_err(|source| BenchError::Step {
            what: what.clone(),
            step,
            source,
        })?;
        walls.push(wall.elapsed().as_secs_f64());
        solves += report.solves;
        max_inverted = max_inverted.max(report.inverted_elements);
        world.skin_positions(&mut skin);
        errors.add((step + 1) as f64 * dt, &skin, want);
        bar.inc(1);
    }
    let total = clocks.elapsed();
    let wall_seconds = walls.iter().sum();
    walls.sort_by(f64::total_cmp);
    let steps = reference.len();
    Ok(RunResult {
        setting,
        steps,
        wall_seconds,
        thread_cpu_seconds: total.thread_cpu,
        process_cpu_seconds: total.process_cpu,
        median_step_ms: 1e3 * walls.get(steps / 2).copied().unwrap_or(f64::NAN),
        solves_per_step: solves as f64 / steps.max(1) as f64,
        max_inverted,
        error: errors.finish(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_sum_gives_rms_max_and_the_worst_frame() {
        let mut e = ErrorSum::default();
        let zero = [[0.0; 3]; 2];
        e.add(0.1, &[[0.001, 0.0, 0.0], [0.0; 3]], &zero);
        e.add(0.2, &[[0.0, 0.003, 0.0], [0.0, 0.0, 0.004]], &zero);
        let s = e.finish();
        // Squares 1, 0, 9, 16 mm²: mean 6.5.
        assert!((s.rms_mm - 6.5f64.sqrt()).abs() < 1e-12, "{s:?}");
        assert!((s.max_mm - 4.0).abs() < 1e-12);
        assert_eq!(s.worst_frame_s, 0.2);
        assert!((s.worst_frame_rms_mm - 12.5f64.sqrt()).abs() < 1e-12);
    }
}
