//! The study file (`pipelines/studies/*.toml`, docs/study.md). Unknown fields are errors
//! that name the file; relative paths are relative to the study file's directory.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::StudyError;

/// A study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// Name, pipeline and description.
    pub study: StudySection,
    /// The error-against-run-time sweep.
    pub error: ErrorSection,
    /// The stability grid.
    pub stability: StabilitySection,
    /// Replacements under `--quick`.
    #[serde(default)]
    pub quick: QuickSection,
}

/// `[study]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySection {
    /// Name of the study (titles of the outputs).
    pub name: String,
    /// What it is for.
    #[serde(default)]
    pub description: String,
    /// The pipeline file run by `nape run` (through the bake) to get the artifacts that
    /// every scene is baked from.
    pub pipeline: PathBuf,
}

/// `[error]`: the sweep of the error study.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorSection {
    /// Scenes: a name (`../scenes/<name>.toml` from the study file: `pipelines/scenes/`) or
    /// a path ending in `.toml` (relative to the study file).
    pub scenes: Vec<String>,
    /// Simulated time per run, s (replaces the scene's duration).
    pub duration: f64,
    /// Time steps as steps per second (30 is dt = 1/30 s). Each must divide the sample rate
    /// or be divisible by it.
    pub rates: Vec<u32>,
    /// Samples per second at which errors are measured (the default 60; the coarsest rate
    /// when that is coarser, so that every setting is compared at the same times).
    #[serde(default = "default_sample_rate")]
    pub sample_rate: u32,
    /// Integrators: `backward-euler`, `newmark`.
    pub integrators: Vec<String>,
    /// Newton iterations after the first linearized solve (0: one linearized solve).
    pub newton_iterations: Vec<usize>,
    /// Linear solvers: `direct`, `stale` (a factor refreshed every 4 steps as GMRES
    /// preconditioner).
    pub solvers: Vec<String>,
    /// `true`: the scene bake (pruned); `false`: the full model with the scene compiled
    /// against it.
    pub pruning: Vec<bool>,
    /// The reference run.
    #[serde(default)]
    pub reference: ReferenceSection,
}

fn default_sample_rate() -> u32 {
    60
}

/// `[error.reference]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    /// The reference step is the finest swept step divided by this.
    pub divisor: u32,
    /// Newton iterations of the reference (backward Euler, direct solve).
    pub newton_iterations: usize,
    /// Newton tolerance of the reference, m.
    pub newton_tolerance: f64,
}

impl Default for ReferenceSection {
    fn default() -> Self {
        ReferenceSection {
            divisor: 32,
            newton_iterations: 8,
            newton_tolerance: 1e-9,
        }
    }
}

/// `[stability]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilitySection {
    /// Simulated time per case, s.
    pub duration: f64,
    /// Energy ratio above which a case counts as unbounded.
    #[serde(default = "default_energy_bound")]
    pub energy_bound: f64,
}

fn default_energy_bound() -> f64 {
    10.0
}

/// `[quick]`: what `--quick` replaces.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickSection {
    /// Scenes.
    pub scenes: Option<Vec<String>>,
    /// Simulated time per run, s.
    pub duration: Option<f64>,
    /// Steps per second.
    pub rates: Option<Vec<u32>>,
    /// Newton iterations.
    pub newton_iterations: Option<Vec<usize>>,
    /// Solvers.
    pub solvers: Option<Vec<String>>,
    /// Pruning on/off.
    pub pruning: Option<Vec<bool>>,
    /// Simulated time per stability case, s.
    pub stability_duration: Option<f64>,
}

/// A time integrator of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorChoice {
    /// Backward Euler.
    BackwardEuler,
    /// Newmark γ = 1/2, β = 1/4 (trapezoidal).
    Newmark,
}

impl IntegratorChoice {
    /// The name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            IntegratorChoice::BackwardEuler => "backward-euler",
            IntegratorChoice::Newmark => "newmark",
        }
    }

    /// The runtime's integrator.
    pub fn runtime(self) -> nape_runtime::Integrator {
        match self {
            IntegratorChoice::BackwardEuler => nape_runtime::Integrator::BackwardEuler,
            IntegratorChoice::Newmark => nape_runtime::Integrator::Trapezoidal,
        }
    }
}

/// A linear solver of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverChoice {
    /// Numeric refactorization every solve.
    Direct,
    /// A factor refreshed every 4 steps as GMRES preconditioner (tolerance 1e-8).
    Stale,
}

impl SolverChoice {
    /// The name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            SolverChoice::Direct => "direct",
            SolverChoice::Stale => "stale",
        }
    }

    /// The runtime's solver.
    pub fn runtime(self) -> nape_runtime::LinearSolver {
        match self {
            SolverChoice::Direct => nape_runtime::LinearSolver::Direct,
            SolverChoice::Stale => nape_runtime::LinearSolver::StaleFactor {
                refactor_every: 4,
                max_iterations: 60,
                tolerance: 1e-8,
            },
        }
    }
}

/// A study ready to run: paths resolved, names checked, `--quick` applied.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study file.
    pub path: PathBuf,
    /// Its name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// The pipeline file.
    pub pipeline: PathBuf,
    /// `(name, file)` of each scene.
    pub scenes: Vec<(String, PathBuf)>,
    /// Simulated time per run, s.
    pub duration: f64,
    /// Steps per second, increasing.
    pub rates: Vec<u32>,
    /// Samples per second of the error measure.
    pub sample_rate: u32,
    /// Integrators.
    pub integrators: Vec<IntegratorChoice>,
    /// Newton iterations.
    pub newton_iterations: Vec<usize>,
    /// Solvers.
    pub solvers: Vec<SolverChoice>,
    /// Pruning on/off.
    pub pruning: Vec<bool>,
    /// The reference run.
    pub reference: ReferenceSection,
    /// Simulated time per stability case, s.
    pub stability_duration: f64,
    /// Energy ratio above which a stability case is unbounded.
    pub energy_bound: f64,
    /// Whether `--quick` was applied.
    pub quick: bool,
}

impl Study {
    /// Samples per second at which every setting is compared: the sample rate, or the
    /// coarsest swept rate when that is coarser (so that every setting is measured at the same
    /// times).
    pub fn common_sample_rate(&self) -> u32 {
        self.rates
            .first()
            .map_or(self.sample_rate, |&r| r.min(self.sample_rate))
    }

    /// Reads and checks a study file; `quick` applies its `[quick]` table.
    pub fn load(path: &Path, quick: bool) -> Result<Study, StudyError> {
        let bad = |message: String| StudyError::Study {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let file: StudyFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let pipeline = base.join(&file.study.pipeline);
        let mut error = file.error;
        let mut stability_duration = file.stability.duration;
        if quick {
            let q = file.quick;
            error.scenes = q.scenes.unwrap_or(error.scenes);
            error.duration = q.duration.unwrap_or(error.duration);
            error.rates = q.rates.unwrap_or(error.rates);
            error.newton_iterations = q.newton_iterations.unwrap_or(error.newton_iterations);
            error.solvers = q.solvers.unwrap_or(error.solvers);
            error.pruning = q.pruning.unwrap_or(error.pruning);
            stability_duration = q.stability_duration.unwrap_or(stability_duration);
        }
        let scenes_dir = base.join("../scenes");
        let scenes = error
            .scenes
            .iter()
            .map(|s| {
                if s.ends_with(".toml") {
                    let p = base.join(s);
                    let name = p
                        .file_stem()
                        .map_or_else(|| s.clone(), |n| n.to_string_lossy().into_owned());
                    (name, p)
                } else {
                    (s.clone(), scenes_dir.join(format!("{s}.toml")))
                }
            })
            .collect::<Vec<_>>();
        for (_, p) in &scenes {
            if !p.is_file() {
                return Err(bad(format!("scene file {} does not exist", p.display())));
            }
        }
        if scenes.is_empty() {
            return Err(bad("[error] scenes is empty".into()));
        }
        if !(error.duration.is_finite() && error.duration > 0.0) {
            return Err(bad(format!(
                "[error] duration {} must be > 0",
                error.duration
            )));
        }
        if !(stability_duration.is_finite() && stability_duration > 0.0) {
            return Err(bad(format!(
                "[stability] duration {stability_duration} must be > 0"
            )));
        }
        let s = error.sample_rate;
        if s == 0 || error.rates.is_empty() {
            return Err(bad("[error] rates and sample_rate must be positive".into()));
        }
        for &r in &error.rates {
            if r == 0 || !(s.is_multiple_of(r) || r.is_multiple_of(s)) {
                return Err(bad(format!(
                    "[error] rate {r} must divide the sample rate {s} or be a multiple of it"
                )));
            }
        }
        error.rates.sort_unstable();
        error.rates.dedup();
        let integrators = error
            .integrators
            .iter()
            .map(|n| match n.as_str() {
                "backward-euler" => Ok(IntegratorChoice::BackwardEuler),
                "newmark" => Ok(IntegratorChoice::Newmark),
                other => Err(bad(format!(
                    "[error] unknown integrator `{other}` (backward-euler, newmark)"
                ))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let solvers = error
            .solvers
            .iter()
            .map(|n| match n.as_str() {
                "direct" => Ok(SolverChoice::Direct),
                "stale" => Ok(SolverChoice::Stale),
                other => Err(bad(format!(
                    "[error] unknown solver `{other}` (direct, stale)"
                ))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        if integrators.is_empty()
            || solvers.is_empty()
            || error.newton_iterations.is_empty()
            || error.pruning.is_empty()
        {
            return Err(bad(
                "[error] integrators, solvers, newton_iterations and pruning need a value each"
                    .into(),
            ));
        }
        if error.reference.divisor == 0 {
            return Err(bad("[error.reference] divisor must be positive".into()));
        }
        Ok(Study {
            path: path.to_path_buf(),
            name: file.study.name,
            description: file.study.description,
            pipeline,
            scenes,
            duration: error.duration,
            rates: error.rates,
            sample_rate: s,
            integrators,
            newton_iterations: error.newton_iterations,
            solvers,
            pruning: error.pruning,
            reference: error.reference,
            stability_duration,
            energy_bound: file.stability.energy_bound,
            quick,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick_toml() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines/studies/quick.toml")
    }

    #[test]
    fn quick_overrides_apply() {
        let full = Study::load(&quick_toml(), false).expect("quick.toml loads");
        let quick = Study::load(&quick_toml(), true).expect("quick.toml loads with --quick");
        assert_eq!(full.rates, [30, 60, 120, 240]);
        assert_eq!(quick.rates, [30, 60, 120]);
        assert_eq!(quick.newton_iterations, [0, 1]);
        assert_eq!(quick.solvers, [SolverChoice::Direct]);
        assert!((quick.duration - 0.2).abs() < 1e-12);
        assert_eq!(quick.common_sample_rate(), 30);
        assert_eq!(quick.scenes[0].0, "jaw-open");
        assert!(quick.scenes[0].1.is_file());
    }

    #[test]
    fn a_rate_off_the_sample_grid_is_refused_with_the_file_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let text = std::fs::read_to_string(quick_toml())
            .expect("quick.toml")
            .replace("rates = [30, 60, 120, 240]", "rates = [45]")
            .replace("phantom-pipeline.toml", "../phantom-pipeline.toml")
            .replace("scenes = [\"jaw-open\"]", "scenes = [\"jaw.toml\"]");
        let study = dir.path().join("odd.toml");
        std::fs::write(&study, text).expect("write");
        std::fs::write(dir.path().join("jaw.toml"), "").expect("write");
        let err = Study::load(&study, false).expect_err("45 does not divide 60");
        let msg = err.to_string();
        assert!(msg.contains("odd.toml") && msg.contains("rate 45"), "{msg}");
    }
}
