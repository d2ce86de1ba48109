//! The benchmark's results (`bench.json`) and their Markdown table (`bench.md`).

use std::fmt::Write as _;

use serde::Serialize;

use crate::reference::{ReferenceSettings, Source};
use crate::scaling::Point;
use crate::speed::{RunResult, Setting};

/// Issue 6's target: steps per second on one thread...
pub const TARGET_STEPS_PER_SECOND: f64 = 300.0;
/// ... at this RMS skin error or less, mm.
pub const TARGET_RMS_MM: f64 = 0.5;

/// The machine and its load.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// Logical cores.
    pub cores: usize,
    /// Processor name.
    pub cpu: Option<String>,
    /// Load averages (1, 5, 15 min) when the benchmark started.
    pub load_start: Option<[f64; 3]>,
    /// Load averages when it ended.
    pub load_end: Option<[f64; 3]>,
}

/// The benchmarked model's size.
#[derive(Clone, Debug, Serialize)]
pub struct ModelInfo {
    /// The model file.
    pub file: String,
    /// SHA-256 of the file.
    pub sha256: String,
    /// The scene's name.
    pub scene: Option<String>,
    /// Bodies.
    pub bodies: usize,
    /// FE bodies.
    pub fe_bodies: usize,
    /// FE elements.
    pub elements: usize,
    /// Springs.
    pub springs: usize,
    /// Actuators.
    pub actuators: usize,
    /// Skin vertices (static and simulated).
    pub skin_vertices: usize,
    /// Particles (FE nodes and simulated skin vertices).
    pub particles: usize,
    /// Velocity unknowns.
    pub unknowns: usize,
    /// Constraint rows.
    pub constraint_rows: usize,
    /// Entries of the KKT matrix's lower triangle.
    pub kkt_entries: usize,
    /// Entries of the factor.
    pub factor_entries: usize,
}

/// Load time: `nape_format::read_file` (with the digest check) and `World::new`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Load {
    /// Reading and decoding the file, wall s.
    pub read_seconds: f64,
    /// `World::new`, wall s.
    pub world_seconds: f64,
    /// Both on the CPU, s.
    pub cpu_seconds: Option<f64>,
}

/// Resident memory.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Memory {
    /// Resident memory just before loading, MiB (the process and the reference frames).
    pub before_load_mib: Option<f64>,
    /// Peak resident memory (`VmHWM`) over loading and every timed run, MiB.
    pub peak_mib: Option<f64>,
    /// Whether the peak was reset before loading (else it covers the whole process life).
    pub peak_reset_before_load: bool,
}

/// The reference run the errors are against.
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceInfo {
    /// How it was run.
    pub settings: ReferenceSettings,
    /// Where it came from.
    pub source: Source,
    /// Frames compared.
    pub frames: usize,
    /// Largest skin displacement in the reference from its first frame over every frame, mm
    /// (how far the skin moves: the scale of the error).
    pub skin_motion_mm: f64,
}

/// A model of the scaling table that could not be baked or stepped.
#[derive(Clone, Debug, Serialize)]
pub struct Failure {
    /// Which model.
    pub label: String,
    /// Why.
    pub message: String,
}

/// The growth of step time over models.
#[derive(Clone, Debug, Serialize)]
pub struct Scaling {
    /// One point per model measured.
    pub points: Vec<Point>,
    /// The models that failed (left out of the fit).
    pub failures: Vec<Failure>,
    /// Exponent of time per step against unknowns.
    pub exponent: Option<f64>,
    /// Exponent of time per step against factor entries.
    pub exponent_factor: Option<f64>,
    /// The clock the exponent is of (`on-CPU` or `wall`).
    pub clock: String,
    /// `Options::reduced_modes` of the runs (0: the full FE model).
    pub reduced_modes: usize,
}

/// Everything one benchmark measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The command line.
    pub command: String,
    /// The machine.
    pub machine: Machine,
    /// The model.
    pub model: ModelInfo,
    /// Time step, s.
    pub dt: f64,
    /// Steps of each timed run.
    pub steps: usize,
    /// Load time.
    pub load: Load,
    /// Memory.
    pub memory: Memory,
    /// The reference.
    pub reference: ReferenceInfo,
    /// One row per setting.
    pub runs: Vec<RunResult>,
    /// Step time over models; `None` when not measured.
    pub scaling: Option<Scaling>,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.digits$}"))
}

fn loads(l: Option<[f64; 3]>) -> String {
    l.map_or("unknown".into(), |l| {
        format!("{:.2}, {:.2}, {:.2}", l[0], l[1], l[2])
    })
}

impl Report {
    /// The one-thread run that meets the error bound with the most steps per CPU second.
    pub fn best_within_bound(&self) -> Option<&RunResult> {
        self.runs
            .iter()
            .filter(|r| r.setting.threads == 1 && r.error.rms_mm <= TARGET_RMS_MM)
            .max_by(|a, b| {
                let s = |r: &RunResult| r.steps_per_cpu_second().unwrap_or(0.0);
                s(a).total_cmp(&s(b))
            })
    }

    /// The Markdown page: machine, model, load and memory, the table of runs, the scaling
    /// table and its exponent.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let m = &self.model;
        let _ = writeln!(s, "# Runtime benchmark: `{}`\n", m.file);
        let _ = writeln!(
            s,
            "Machine: {} cores ({}); load average (1, 5, 15 min) {} at the start, {} at the end. \
             On-CPU times are from `/proc/thread-self/schedstat` (the stepping thread) and \
             `/proc/self/stat` (every thread, 10 ms ticks); wall times are disturbed by the load.\n",
            self.machine.cores,
            self.machine.cpu.as_deref().unwrap_or("unknown processor"),
            loads(self.machine.load_start),
            loads(self.machine.load_end),
        );
        let _ = writeln!(s, "Command: `{}`\n", self.command);
        let _ = writeln!(
            s,
            "Model: scene `{}`, {} bodies, {} FE bodies ({} elements), {} springs, {} actuators, \
             {} skin vertices, {} particles; {} unknowns + {} constraint rows, KKT {} entries, \
             factor {} entries (SHA-256 {}).\n",
            m.scene.as_deref().unwrap_or("none"),
            m.bodies,
            m.fe_bodies,
            m.elements,
            m.springs,
            m.actuators,
            m.skin_vertices,
            m.particles,
            m.unknowns,
            m.constraint_rows,
            m.kkt_entries,
            m.factor_entries,
            &m.sha256[..m.sha256.len().min(16)],
        );
        let _ = writeln!(
            s,
            "Load: read {:.3} s + `World::new` {:.3} s (wall; {} s on the CPU). Peak resident \
             memory {} MiB over loading and every run ({} MiB before loading{}).\n",
            self.load.read_seconds,
            self.load.world_seconds,
            opt(self.load.cpu_seconds, 3),
            opt(self.memory.peak_mib, 0),
            opt(self.memory.before_load_mib, 0),
            if self.memory.peak_reset_before_load {
                ", where the peak was reset"
            } else {
                "; the peak covers the whole process"
            },
        );
        let r = &self.reference;
        let origin = match &r.source {
            Source::Cached { path, verified } => format!(
                "read from `{}`{}",
                path.display(),
                if *verified {
                    ""
                } else {
                    " (no sidecar: only its size was checked)"
                }
            ),
            Source::Computed {
                path,
                wall_seconds,
                cpu_seconds,
            } => format!(
                "computed in {wall_seconds:.0} s wall ({} s on the CPU), cached in `{}`",
                opt(*cpu_seconds, 0),
                path.display()
            ),
        };
        let _ = writeln!(
            s,
            "Each run: direct solve, dt = {:.5} s, {} steps ({:.2} s of the \
             scene). Skin error over every skin vertex and frame against the reference: backward \
             Euler at dt/{}, Newton ≤ {} iterations to {:e} m, {origin}; the reference skin moves \
             up to {:.1} mm.\n",
            self.dt,
            self.steps,
            self.dt * self.steps as f64,
            r.settings.substeps,
            r.settings.newton_iterations,
            r.settings.newton_tolerance,
            r.skin_motion_mm,
        );
        let _ = writeln!(
            s,
            "| integrator | FE model | threads | Newton iterations | solves per step | steps/s (wall) | steps \
             per CPU s (stepping thread) | CPU ms per step (all threads) | median step (wall ms) \
             | RMS skin error (mm) | max skin error (mm) |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for run in &self.runs {
            let newton = if run.setting.newton_iterations == 0 {
                "0 (one linearized solve)".to_string()
            } else {
                format!("≤ {}", run.setting.newton_iterations)
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {newton} | {:.2} | {:.1} | {} | {} | {:.2} | {:.4} | {:.3} |",
                run.setting.integrator.label(),
                run.setting.fe_label(),
                run.setting.threads,
                run.solves_per_step,
                run.steps_per_wall_second(),
                opt(run.steps_per_cpu_second(), 1),
                opt(
                    run.process_cpu_seconds
                        .map(|c| 1e3 * c / run.steps.max(1) as f64),
                    1
                ),
                run.median_step_ms,
                run.error.rms_mm,
                run.error.max_mm,
            );
        }
        let _ = writeln!(s);
        let verdict = match self.best_within_bound() {
            Some(b) => {
                let cpu = b
                    .steps_per_cpu_second()
                    .unwrap_or(b.steps_per_wall_second());
                format!(
                    "the fastest one-thread setting within {TARGET_RMS_MM} mm RMS is {}, Newton \
                     {} ({}) at {cpu:.1} steps per CPU second (RMS {:.3} mm): {}",
                    b.setting.integrator.label(),
                    b.setting.newton_iterations,
                    b.setting.fe_label(),
                    b.error.rms_mm,
                    if cpu >= TARGET_STEPS_PER_SECOND {
                        "met"
                    } else {
                        "not met"
                    }
                )
            }
            None => format!("no one-thread setting is within {TARGET_RMS_MM} mm RMS: not met"),
        };
        let _ = writeln!(
            s,
            "Issue 6's target, {TARGET_STEPS_PER_SECOND:.0} steps/s on one thread at RMS skin \
             error ≤ {TARGET_RMS_MM} mm: {verdict}.\n"
        );
        if let Some(sc) = &self.scaling {
            let _ = writeln!(s, "## Step time over model size\n");
            let _ = writeln!(
                s,
                "Backward Euler, one linearized solve, one thread, {}, dt = {:.5} s; each \
                 model's scene stepped {} times after 2 untimed steps.\n",
                Setting {
                    integrator: crate::speed::BenchIntegrator::BackwardEuler,
                    threads: 1,
                    newton_iterations: 0,
                    reduced_modes: sc.reduced_modes,
                    reduced_min_nodes: 0,
                }
                .fe_label(),
                self.dt,
                sc.points.first().map_or(0, |p| p.steps)
            );
            let _ = writeln!(
                s,
                "| model | unknowns | constraint rows | elements | skin vertices | KKT entries | \
                 factor entries | CPU ms per step | wall ms per step |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
            for p in &sc.points {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |",
                    p.label,
                    p.unknowns,
                    p.constraint_rows,
                    p.elements,
                    p.skin_vertices,
                    p.kkt_entries,
                    p.factor_entries,
                    opt(p.cpu_ms_per_step, 2),
                    p.wall_ms_per_step,
                );
            }
            let _ = writeln!(s);
            for f in &sc.failures {
                let _ = writeln!(s, "- {} failed: {}\n", f.label, f.message.trim());
            }
            let _ = writeln!(
                s,
                "Exponent k of {} time per step ∝ unknowns^k (least squares on the logarithms, {} \
                 models): **{}**; against factor entries: {}.",
                sc.clock,
                sc.points.len(),
                opt(sc.exponent, 2),
                opt(sc.exponent_factor, 2),
            );
        }
        s
    }
}
