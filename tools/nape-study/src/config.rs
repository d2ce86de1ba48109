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
    /// The mesh-resolution axis, if any.
    pub mesh: Option<MeshSection>,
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
    /// Newton tolerances, m, of the settings with Newton iterations (default
    /// [`DEFAULT_NEWTON_TOLERANCE`], the runtime's): each one is a setting of its own.
    pub newton_tolerances: Option<Vec<f64>>,
    /// Relative residuals at which the `stale` solver's GMRES stops (default
    /// [`DEFAULT_SOLVER_TOLERANCE`]): each one is a setting of its own.
    pub solver_tolerances: Option<Vec<f64>>,
    /// The reference run.
    #[serde(default)]
    pub reference: ReferenceSection,
}

/// The Newton tolerance of the sweep when the study file gives none, m (the runtime's
/// default, `nape_runtime::Options::default().newton_tolerance`).
pub const DEFAULT_NEWTON_TOLERANCE: f64 = 1e-7;

/// The `stale` solver's GMRES tolerance (relative residual) when the study file gives none.
pub const DEFAULT_SOLVER_TOLERANCE: f64 = 1e-8;

/// `[mesh]`: the mesh-resolution axis. Every variant is the study's pipeline run again with
/// its changes (a model of its own); each is stepped with the runtime's default setting at
/// every rate, and compared with a reference run on the finest variant (most unknowns).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    /// The scene (default: the first of `[error] scenes`), a name or a `*.toml` path.
    pub scene: Option<String>,
    /// Steps per second of the default setting's runs (default `[60]`).
    #[serde(default = "default_mesh_rates")]
    pub rates: Vec<u32>,
    /// The variants besides the pipeline as it is (`base`).
    pub variants: Vec<MeshVariantSpec>,
}

fn default_mesh_rates() -> Vec<u32> {
    vec![60]
}

/// `[[mesh.variants]]`: one mesh resolution.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshVariantSpec {
    /// Name in tables and files (letters, digits, `-`, `_`, `.`).
    pub name: String,
    /// The phantom's `resolution` (only for a pipeline with `[anatomy] phantom`).
    pub phantom_resolution: Option<u32>,
    /// Changes to the `nape-volume anatomy` profile (e.g. `role.trapezius.max_volume_m3`,
    /// `role.sternohyoid.target_elements`), merged over the pipeline's `[volume] profile`
    /// (none: the paper's settings) into the variant's own profile file.
    pub volume: Option<toml::Table>,
    /// Changes to the `nape-clean` profile (e.g. `role.trapezius.remesh.edge_length_m`),
    /// merged over the pipeline's `[clean] profile` the same way. The clean stage is upstream
    /// of the skin fit, so the skin may differ (it is then compared by closest point).
    pub clean: Option<toml::Table>,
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
    /// Newton tolerances, m.
    pub newton_tolerances: Option<Vec<f64>>,
    /// GMRES tolerances of the `stale` solver.
    pub solver_tolerances: Option<Vec<f64>>,
    /// `false` leaves the mesh axis out.
    pub mesh: Option<bool>,
    /// Names of the mesh variants to keep (default: all).
    pub mesh_variants: Option<Vec<String>>,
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
    /// BDF2.
    Bdf2,
}

impl IntegratorChoice {
    /// Every integrator, in the order of the stability grid and its tables.
    pub const ALL: [IntegratorChoice; 3] = [
        IntegratorChoice::BackwardEuler,
        IntegratorChoice::Newmark,
        IntegratorChoice::Bdf2,
    ];

    /// The name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            IntegratorChoice::BackwardEuler => "backward-euler",
            IntegratorChoice::Newmark => "newmark",
            IntegratorChoice::Bdf2 => "bdf2",
        }
    }

    /// The runtime's integrator.
    pub fn runtime(self) -> nape_runtime::Integrator {
        match self {
            IntegratorChoice::BackwardEuler => nape_runtime::Integrator::BackwardEuler,
            IntegratorChoice::Newmark => nape_runtime::Integrator::Trapezoidal,
            IntegratorChoice::Bdf2 => nape_runtime::Integrator::Bdf2,
        }
    }
}

/// A linear solver of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverChoice {
    /// Numeric refactorization every solve.
    Direct,
    /// A factor refreshed every 4 steps as GMRES preconditioner (tolerance
    /// [`DEFAULT_SOLVER_TOLERANCE`] unless the sweep gives others).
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

    /// The runtime's solver (the `stale` one with GMRES to [`DEFAULT_SOLVER_TOLERANCE`]).
    pub fn runtime(self) -> nape_runtime::LinearSolver {
        self.runtime_with(DEFAULT_SOLVER_TOLERANCE)
    }

    /// The runtime's solver, the `stale` one's GMRES stopping at relative residual
    /// `tolerance` (the direct solve has none).
    pub fn runtime_with(self, tolerance: f64) -> nape_runtime::LinearSolver {
        match self {
            SolverChoice::Direct => nape_runtime::LinearSolver::Direct,
            SolverChoice::Stale => nape_runtime::LinearSolver::StaleFactor {
                refactor_every: 4,
                max_iterations: 60,
                tolerance,
            },
        }
    }
}

/// The mesh-resolution axis, resolved.
#[derive(Clone, Debug)]
pub struct MeshAxis {
    /// `(name, file)` of its scene.
    pub scene: (String, PathBuf),
    /// Steps per second of the default setting's runs, increasing.
    pub rates: Vec<u32>,
    /// The variants besides `base`.
    pub variants: Vec<MeshVariantSpec>,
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
    /// Newton tolerances, m (of the settings with Newton iterations).
    pub newton_tolerances: Vec<f64>,
    /// GMRES tolerances of the `stale` solver.
    pub solver_tolerances: Vec<f64>,
    /// The mesh-resolution axis, if the study has one (and `--quick` kept it).
    pub mesh: Option<MeshAxis>,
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
        let mut mesh = file.mesh;
        if quick {
            let q = file.quick;
            error.scenes = q.scenes.unwrap_or(error.scenes);
            error.duration = q.duration.unwrap_or(error.duration);
            error.rates = q.rates.unwrap_or(error.rates);
            error.newton_iterations = q.newton_iterations.unwrap_or(error.newton_iterations);
            error.solvers = q.solvers.unwrap_or(error.solvers);
            error.pruning = q.pruning.unwrap_or(error.pruning);
            error.newton_tolerances = q.newton_tolerances.or(error.newton_tolerances);
            error.solver_tolerances = q.solver_tolerances.or(error.solver_tolerances);
            if q.mesh == Some(false) {
                mesh = None;
            }
            if let (Some(keep), Some(m)) = (&q.mesh_variants, mesh.as_mut()) {
                for k in keep {
                    if !m.variants.iter().any(|v| &v.name == k) {
                        return Err(bad(format!(
                            "[quick] mesh_variants names `{k}`, which is not a [[mesh.variants]] name"
                        )));
                    }
                }
                m.variants.retain(|v| keep.contains(&v.name));
            }
            stability_duration = q.stability_duration.unwrap_or(stability_duration);
        }
        let scenes_dir = base.join("../scenes");
        let resolve = |s: &String| {
            if s.ends_with(".toml") {
                let p = base.join(s);
                let name = p
                    .file_stem()
                    .map_or_else(|| s.clone(), |n| n.to_string_lossy().into_owned());
                (name, p)
            } else {
                (s.clone(), scenes_dir.join(format!("{s}.toml")))
            }
        };
        let scenes = error.scenes.iter().map(resolve).collect::<Vec<_>>();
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
                "bdf2" => Ok(IntegratorChoice::Bdf2),
                other => Err(bad(format!(
                    "[error] unknown integrator `{other}` (backward-euler, newmark, bdf2)"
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
        let tolerances = |key: &str, given: Option<Vec<f64>>, default: f64| {
            let v = given.unwrap_or_else(|| vec![default]);
            if v.is_empty() {
                return Err(bad(format!("[error] {key} is empty")));
            }
            if let Some(t) = v.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
                return Err(bad(format!("[error] {key}: {t} must be > 0")));
            }
            let mut v = v;
            v.sort_by(f64::total_cmp);
            v.dedup();
            Ok(v)
        };
        let newton_tolerances = tolerances(
            "newton_tolerances",
            error.newton_tolerances,
            DEFAULT_NEWTON_TOLERANCE,
        )?;
        let solver_tolerances = tolerances(
            "solver_tolerances",
            error.solver_tolerances,
            DEFAULT_SOLVER_TOLERANCE,
        )?;
        let mesh = match mesh {
            None => None,
            Some(m) => {
                let scene = match &m.scene {
                    Some(s) => resolve(s),
                    None => scenes[0].clone(),
                };
                if !scene.1.is_file() {
                    return Err(bad(format!(
                        "[mesh] scene file {} does not exist",
                        scene.1.display()
                    )));
                }
                let mut rates = m.rates.clone();
                if rates.is_empty() {
                    return Err(bad("[mesh] rates is empty".into()));
                }
                // The sweep's common sample times (`common_sample_rate`): every mesh run
                // must step onto each of them.
                let common = error.rates.first().map_or(s, |&r| r.min(s));
                for &r in &rates {
                    if r == 0 || !r.is_multiple_of(common) {
                        return Err(bad(format!(
                            "[mesh] rate {r} must be a multiple of the common sample rate {common} \
                             (the smaller of sample_rate and the coarsest [error] rate)"
                        )));
                    }
                }
                rates.sort_unstable();
                rates.dedup();
                let mut names: Vec<&str> = vec!["base"];
                for v in &m.variants {
                    let ok = !v.name.is_empty()
                        && v.name
                            .chars()
                            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
                    if !ok {
                        return Err(bad(format!(
                            "[[mesh.variants]] name `{}`: use letters, digits, `-`, `_`, `.`",
                            v.name
                        )));
                    }
                    if names.contains(&v.name.as_str()) {
                        return Err(bad(format!(
                            "[[mesh.variants]] name `{}` is used twice (`base` is the pipeline as it is)",
                            v.name
                        )));
                    }
                    names.push(&v.name);
                    if v.phantom_resolution.is_none() && v.volume.is_none() && v.clean.is_none() {
                        return Err(bad(format!(
                            "[[mesh.variants]] `{}` changes nothing: give phantom_resolution, volume or clean",
                            v.name
                        )));
                    }
                }
                Some(MeshAxis {
                    scene,
                    rates,
                    variants: m.variants,
                })
            }
        };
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
            newton_tolerances,
            solver_tolerances,
            mesh,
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

    /// quick.toml's text.
    fn quick_text() -> String {
        std::fs::read_to_string(quick_toml()).expect("quick.toml")
    }

    /// Loads `text` (quick.toml edited) as the study file `name` in a temporary directory, its
    /// pipeline path made to reach the real one and its scene an empty `jaw.toml` beside it.
    fn load_edited(name: &str, text: &str) -> Result<Study, StudyError> {
        let dir = tempfile::tempdir().expect("temp dir");
        let text = text
            .replace("phantom-pipeline.toml", "../phantom-pipeline.toml")
            .replace("scenes = [\"jaw-open\"]", "scenes = [\"jaw.toml\"]");
        let study = dir.path().join(name);
        std::fs::write(&study, text).expect("write");
        std::fs::write(dir.path().join("jaw.toml"), "").expect("write");
        Study::load(&study, false)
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
        let text = quick_text().replace("rates = [30, 60, 120, 240]", "rates = [45]");
        let err = load_edited("odd.toml", &text).expect_err("45 does not divide 60");
        let msg = err.to_string();
        assert!(msg.contains("odd.toml") && msg.contains("rate 45"), "{msg}");
    }

    fn with_mesh(extra: &str) -> Result<Study, StudyError> {
        let text = quick_text().replace("[stability]", &format!("{extra}\n[stability]"));
        load_edited("mesh.toml", &text)
    }

    #[test]
    fn tolerances_default_sort_and_reject_nonpositive() {
        let full = Study::load(&quick_toml(), false).expect("quick.toml loads");
        assert_eq!(full.newton_tolerances, [1e-7, 1e-5]);
        assert_eq!(full.solver_tolerances, [1e-8, 1e-5]);
        let quick = Study::load(&quick_toml(), true).expect("quick");
        assert_eq!(quick.newton_tolerances, [1e-7, 1.0]);
        let names: Vec<&str> = quick
            .mesh
            .as_ref()
            .expect("mesh axis")
            .variants
            .iter()
            .map(|v| v.name.as_str())
            .collect();
        assert_eq!(names, ["res1"]);
        let text = quick_text().replace(
            "newton_tolerances = [1e-7, 1e-5]",
            "newton_tolerances = [1e-7, 0.0]",
        );
        let msg = load_edited("tol.toml", &text).expect_err("0 m").to_string();
        assert!(
            msg.contains("tol.toml") && msg.contains("newton_tolerances"),
            "{msg}"
        );
    }

    #[test]
    fn integrators_parse_by_name_and_an_unknown_one_is_refused() {
        let load = |list: &str| {
            let text = quick_text().replace(
                "integrators = [\"backward-euler\", \"newmark\"]",
                &format!("integrators = {list}"),
            );
            load_edited("integrators.toml", &text)
        };
        let s = load("[\"bdf2\", \"newmark\"]").expect("bdf2 and newmark");
        assert_eq!(
            s.integrators,
            [IntegratorChoice::Bdf2, IntegratorChoice::Newmark]
        );
        assert_eq!(s.integrators[0].runtime(), nape_runtime::Integrator::Bdf2);
        let msg = load("[\"rk4\"]").expect_err("rk4").to_string();
        assert!(
            msg.contains("integrators.toml") && msg.contains("rk4"),
            "{msg}"
        );
    }

    #[test]
    fn bad_mesh_variants_are_refused_with_the_file_named() {
        // quick.toml already has a [mesh]: a second one is a TOML error naming the file.
        let msg = with_mesh("[mesh]\nvariants = []")
            .expect_err("two [mesh]")
            .to_string();
        assert!(msg.contains("mesh.toml"), "{msg}");
        let strip = |extra: &str| {
            let text = quick_text();
            let head = &text[..text.find("[mesh]").expect("a [mesh] section")];
            let tail = &text[text.find("[stability]").expect("[stability]")..];
            let text = format!("{head}{extra}\n{tail}").replace("mesh_variants = [\"res1\"]", "");
            load_edited("mesh.toml", &text)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let nothing = strip("[mesh]\n[[mesh.variants]]\nname = \"same\"").expect_err("no change");
        assert!(
            nothing.contains("mesh.toml") && nothing.contains("changes nothing"),
            "{nothing}"
        );
        let base = strip("[mesh]\n[[mesh.variants]]\nname = \"base\"\nphantom_resolution = 1")
            .expect_err("base is taken");
        assert!(base.contains("used twice"), "{base}");
        let rate =
            strip("[mesh]\nrates = [45]\n[[mesh.variants]]\nname = \"r\"\nphantom_resolution = 1")
                .expect_err("45 is off the sample grid");
        assert!(rate.contains("rate 45"), "{rate}");
        let field = strip("[mesh]\n[[mesh.variants]]\nname = \"r\"\nresolution = 1")
            .expect_err("unknown field");
        assert!(
            field.contains("mesh.toml") && field.contains("resolution"),
            "{field}"
        );
        strip("[mesh]\n[[mesh.variants]]\nname = \"r1.b_c-d\"\nphantom_resolution = 1")
            .expect("a good variant");
    }
}
