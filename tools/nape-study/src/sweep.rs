//! The error-against-run-time study: per scene a reference run (backward Euler, Newton
//! converged, direct solve, the finest swept step divided by `reference.divisor`), then every
//! setting of the sweep, compared with it at the common sample times.

use std::collections::HashMap;

use nape_format::{BindingKind, Model};
use nape_runtime::{Options, World};

use crate::StudyError;
use crate::config::{
    DEFAULT_NEWTON_TOLERANCE, DEFAULT_SOLVER_TOLERANCE, IntegratorChoice, SolverChoice, Study,
};
use crate::measure::Clocks;

/// One setting of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// Steps per second.
    pub rate: u32,
    /// Integrator.
    pub integrator: IntegratorChoice,
    /// Newton iterations after the first linearized solve.
    pub newton_iterations: usize,
    /// Newton tolerance, m.
    pub newton_tolerance: f64,
    /// Linear solver.
    pub solver: SolverChoice,
    /// GMRES tolerance (relative residual) of the `stale` solver.
    pub solver_tolerance: f64,
    /// The scene bake (`true`) or the full model.
    pub pruned: bool,
}

/// `1e-7` for 1e-7: a tolerance in labels.
fn short(x: f64) -> String {
    format!("{x:e}")
}

impl Setting {
    /// The setting's label, e.g. `be-60hz-n0-direct-pruned`; a Newton tolerance other than
    /// [`DEFAULT_NEWTON_TOLERANCE`] (with Newton iterations) adds `-tol1e-5` after the Newton
    /// count, a GMRES tolerance other than [`DEFAULT_SOLVER_TOLERANCE`] (stale solver)
    /// `-gmres1e-6` after the solver.
    pub fn label(&self) -> String {
        let tol = if self.newton_iterations > 0 && self.newton_tolerance != DEFAULT_NEWTON_TOLERANCE
        {
            format!("-tol{}", short(self.newton_tolerance))
        } else {
            String::new()
        };
        let gmres = if self.solver == SolverChoice::Stale
            && self.solver_tolerance != DEFAULT_SOLVER_TOLERANCE
        {
            format!("-gmres{}", short(self.solver_tolerance))
        } else {
            String::new()
        };
        format!(
            "{}-{}hz-n{}{tol}-{}{gmres}-{}",
            match self.integrator {
                IntegratorChoice::BackwardEuler => "be",
                IntegratorChoice::Newmark => "nm",
                IntegratorChoice::Bdf2 => "bdf2",
            },
            self.rate,
            self.newton_iterations,
            self.solver.name(),
            if self.pruned { "pruned" } else { "full" }
        )
    }

    /// The runtime's default setting (backward Euler, one linearized solve, direct, the scene
    /// bake) at `rate` steps per second.
    pub fn default_at(rate: u32) -> Setting {
        Setting {
            rate,
            integrator: IntegratorChoice::BackwardEuler,
            newton_iterations: 0,
            newton_tolerance: DEFAULT_NEWTON_TOLERANCE,
            solver: SolverChoice::Direct,
            solver_tolerance: DEFAULT_SOLVER_TOLERANCE,
            pruned: true,
        }
    }

    /// Whether this is the runtime's default (backward Euler, 1/60 s, one linearized solve,
    /// direct) on the scene bake. (A mesh variant's row is not: see [`Row::is_default`].)
    pub fn is_default(&self) -> bool {
        self.rate == 60
            && self.integrator == IntegratorChoice::BackwardEuler
            && self.newton_iterations == 0
            && self.solver == SolverChoice::Direct
            && self.pruned
    }

    fn options(&self) -> Options {
        Options {
            integrator: self.integrator.runtime(),
            newton_iterations: self.newton_iterations,
            newton_tolerance: self.newton_tolerance,
            linear_solver: self.solver.runtime_with(self.solver_tolerance),
            ..Options::default()
        }
    }
}

/// One row of `error_vs_runtime.csv`.
#[derive(Clone, Debug)]
pub struct Row {
    /// Scene name.
    pub scene: String,
    /// The setting.
    pub setting: Setting,
    /// Whether this is the reference run.
    pub reference: bool,
    /// Steps completed.
    pub steps: usize,
    /// Steps planned.
    pub steps_planned: usize,
    /// The runtime's error, if a step failed.
    pub failure: Option<String>,
    /// RMS / largest skin vertex error over every sample, mm (simulated vertices).
    pub skin_mm: Option<(f64, f64)>,
    /// RMS / largest FE node error over every sample, mm.
    pub fe_mm: Option<(f64, f64)>,
    /// RMS skin error over the RMS skin displacement of the reference.
    pub relative_skin: Option<f64>,
    /// Wall ms of stepping per simulated second.
    pub wall_ms_per_sim_s: f64,
    /// On-CPU ms of stepping per simulated second.
    pub cpu_ms_per_sim_s: Option<f64>,
    /// Numeric factorizations over the run.
    pub factorizations: usize,
    /// Vertices and nodes compared.
    pub compared: (usize, usize),
    /// On the Pareto front of its scene and axis (error against wall time).
    pub on_front: bool,
    /// The mesh: `base` (the study's pipeline as it is) or a `[[mesh.variants]]` name.
    pub mesh: String,
    /// Whether the row belongs to the mesh axis (compared with the finest variant's
    /// reference) rather than the settings sweep.
    pub mesh_axis: bool,
    /// The model's size: velocity unknowns, FE elements, entries of the `L D Lᵀ` factor.
    pub size: ModelSize,
    /// Linear solves over the run (Newton iterations included).
    pub solves: usize,
    /// Compared skin vertices without an identical rest position in the reference, compared
    /// through the reference's displacement interpolated at their closest rest point.
    pub skin_interpolated: usize,
}

impl Row {
    /// The runtime's default setting on the study's own mesh (the row the summary judges).
    pub fn is_default(&self) -> bool {
        !self.mesh_axis && self.setting.is_default()
    }

    /// The label in tables: the setting's, `mesh-<variant>-` before it on the mesh axis.
    pub fn label(&self) -> String {
        if self.mesh_axis {
            format!("mesh-{}-{}", self.mesh, self.setting.label())
        } else {
            self.setting.label()
        }
    }
}

/// The size of a stepped model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ModelSize {
    /// Velocity unknowns (`World::dofs`).
    pub unknowns: usize,
    /// FE elements.
    pub elements: usize,
    /// Entries of the `L D Lᵀ` factor after the run (`World::system_size`; 0 if never
    /// factored).
    pub factor_entries: usize,
}

/// Positions recorded at the sample times: sample index → (skin, FE nodes).
type Samples = HashMap<u64, (Vec<[f64; 3]>, Vec<[f64; 3]>)>;

/// The simulated skin vertices of a model and, keyed by rest position, their indices.
fn skin_keys(model: &Model) -> Vec<(usize, [u64; 3])> {
    model
        .skin
        .bindings
        .iter()
        .enumerate()
        .filter(|(_, b)| b.kind != BindingKind::Static)
        .map(|(i, _)| (i, model.skin.vertices[i].map(f64::to_bits)))
        .collect()
}

/// How a setting's model maps onto the reference model: per compared skin vertex the
/// reference vertices and weights that stand for it (one of weight 1 when the rest positions
/// are identical, else the corners of the closest reference rest triangle, barycentric), and
/// FE body pairs (matched by name and node count).
pub struct Mapping {
    skin: Vec<(usize, Vec<(usize, f64)>)>,
    fe: Vec<(usize, usize)>,
    interpolated: usize,
}

impl Mapping {
    fn new(model: &Model, reference: &Model) -> Mapping {
        let by_rest: HashMap<[u64; 3], usize> = skin_keys(reference)
            .into_iter()
            .map(|(i, k)| (k, i))
            .collect();
        let skin = skin_keys(model)
            .into_iter()
            .filter_map(|(i, k)| by_rest.get(&k).map(|&j| (i, vec![(j, 1.0)])))
            .collect();
        Mapping {
            skin,
            fe: fe_pairs(model, reference),
            interpolated: 0,
        }
    }

    /// The mapping of another mesh of the same anatomy: every simulated skin vertex of
    /// `model` is matched to a reference skin vertex (simulated or not) with an identical
    /// rest position, else to the closest point of the reference's rest skin (barycentric on
    /// its triangle). FE bodies as in [`Mapping::new`].
    pub fn across_meshes(model: &Model, reference: &Model) -> Mapping {
        let by_rest: HashMap<[u64; 3], usize> = reference
            .skin
            .vertices
            .iter()
            .enumerate()
            .map(|(i, v)| (v.map(f64::to_bits), i))
            .collect();
        let point = |v: &[f64; 3]| nalgebra::Point3::new(v[0], v[1], v[2]);
        let positions: Vec<nalgebra::Point3<f64>> =
            reference.skin.vertices.iter().map(point).collect();
        let tree =
            nape_spatial::ObbTree::from_triangles(&positions, &reference.skin.triangles).ok();
        let mut interpolated = 0;
        let skin = skin_keys(model)
            .into_iter()
            .filter_map(|(i, k)| {
                if let Some(&j) = by_rest.get(&k) {
                    return Some((i, vec![(j, 1.0)]));
                }
                let hit = tree
                    .as_ref()?
                    .closest_point(&point(&model.skin.vertices[i]))?;
                let t = reference.skin.triangles.get(hit.triangle)?;
                interpolated += 1;
                Some((
                    i,
                    (0..3)
                        .map(|c| (t[c] as usize, hit.barycentric[c]))
                        .collect(),
                ))
            })
            .collect();
        Mapping {
            skin,
            fe: fe_pairs(model, reference),
            interpolated,
        }
    }
}

/// FE body pairs of two models, matched by name and node count.
fn fe_pairs(model: &Model, reference: &Model) -> Vec<(usize, usize)> {
    {
        model
            .fe_bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| {
                reference
                    .fe_bodies
                    .iter()
                    .position(|r| r.name == b.name && r.nodes.len() == b.nodes.len())
                    .map(|j| (i, j))
            })
            .collect()
    }
}

fn fe_flat(world: &World, model: &Model) -> Vec<[f64; 3]> {
    (0..model.fe_bodies.len())
        .flat_map(|f| world.fe_nodes(f).iter().map(|v| [v.x, v.y, v.z]))
        .collect()
}

fn fe_offsets(model: &Model) -> Vec<usize> {
    let mut o = vec![0];
    for b in &model.fe_bodies {
        o.push(o.last().copied().unwrap_or(0) + b.nodes.len());
    }
    o
}

/// The outcome of stepping one model with one setting.
struct Run {
    samples: Samples,
    steps: usize,
    failure: Option<String>,
    wall_s: f64,
    cpu_s: Option<f64>,
    factorizations: usize,
    solves: usize,
    size: ModelSize,
}

/// Steps `model` for `steps` steps at `rate`, recording at every multiple of 1/sample_rate.
fn simulate(
    model: &Model,
    setting: &Setting,
    steps: usize,
    sample_rate: u32,
    what: &str,
    bar: &indicatif::ProgressBar,
) -> Result<Run, StudyError> {
    let mut world = World::new(model, setting.options()).map_err(|source| StudyError::Runtime {
        what: what.to_string(),
        source,
    })?;
    let dt = 1.0 / f64::from(setting.rate);
    let rate = u64::from(setting.rate);
    let s = u64::from(sample_rate);
    let mut samples = Samples::new();
    let mut skin = Vec::new();
    let mut record = |world: &World, i: u64, samples: &mut Samples| {
        if (i * s).is_multiple_of(rate) {
            world.skin_positions(&mut skin);
            samples.insert(i * s / rate, (skin.clone(), fe_flat(world, model)));
        }
    };
    record(&world, 0, &mut samples);
    let mut failure = None;
    let mut done = 0;
    let mut factorizations = 0;
    let mut solves = 0;
    let mut wall_s = 0.0;
    bar.set_length(steps as u64);
    bar.set_position(0);
    // The on-CPU clock spans the whole loop (the samples' recording, a copy of the skin, is
    // inside it): `/proc/thread-self/schedstat` advances only at scheduler ticks and
    // switches, and one-step windows read about 1.7 ms a step too little (nape-bench's
    // finding, docs/reports/2026-12-17-runtime-bench.md). Wall time is summed per step.
    let run_clocks = Clocks::start();
    for i in 1..=steps {
        let clocks = Clocks::start();
        let result = world.step(dt);
        let (w, _) = clocks.elapsed();
        wall_s += w;
        match result {
            Ok(report) => {
                factorizations += report.factorizations;
                solves += report.solves;
                done = i;
                record(&world, i as u64, &mut samples);
            }
            Err(e) => {
                failure = Some(format!("step {i}: {e}"));
                break;
            }
        }
        bar.inc(1);
    }
    let cpu_s = run_clocks.elapsed().1;
    let size = ModelSize {
        unknowns: world.dofs(),
        elements: model.fe_bodies.iter().map(|b| b.element_kinds.len()).sum(),
        factor_entries: world.system_size().1,
    };
    Ok(Run {
        samples,
        steps: done,
        failure,
        wall_s,
        cpu_s,
        factorizations,
        solves,
        size,
    })
}

/// Errors of a run against the reference: ((rms, max) skin mm, (rms, max) FE mm or `None`
/// when no FE body is compared, relative). The skin error of a vertex is the distance of its
/// displacement from rest from the reference's at its mapped point (for identical rest
/// positions, the distance of the two positions).
fn errors(
    run: &Samples,
    model: &Model,
    reference: &Samples,
    ref_model: &Model,
    map: &Mapping,
) -> ((f64, f64), Option<(f64, f64)>, f64) {
    let (mut s2, mut smax, mut sn, mut d2) = (0.0, 0.0f64, 0usize, 0.0);
    let (mut f2, mut fmax, mut fnn) = (0.0, 0.0f64, 0usize);
    let off = fe_offsets(model);
    let roff = fe_offsets(ref_model);
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut keys: Vec<&u64> = run.keys().collect();
    keys.sort_unstable();
    for k in keys {
        let (Some((skin, fe)), Some((rskin, rfe))) = (run.get(k), reference.get(k)) else {
            continue;
        };
        for (i, corners) in &map.skin {
            let rest = model.skin.vertices[*i];
            let mut u_ref = [0.0; 3];
            for &(j, w) in corners {
                let r = ref_model.skin.vertices[j];
                for c in 0..3 {
                    u_ref[c] += w * (rskin[j][c] - r[c]);
                }
            }
            let u = [
                skin[*i][0] - rest[0],
                skin[*i][1] - rest[1],
                skin[*i][2] - rest[2],
            ];
            let e = dist(u, u_ref);
            s2 += e * e;
            smax = smax.max(e);
            sn += 1;
            let d = dist(u_ref, [0.0; 3]);
            d2 += d * d;
        }
        for &(a, b) in &map.fe {
            let n = off[a + 1] - off[a];
            for q in 0..n {
                let e = dist(fe[off[a] + q], rfe[roff[b] + q]);
                f2 += e * e;
                fmax = fmax.max(e);
                fnn += 1;
            }
        }
    }
    let rms = |sum: f64, n: usize| if n == 0 { 0.0 } else { (sum / n as f64).sqrt() };
    let skin_rms = rms(s2, sn);
    let disp = rms(d2, sn);
    (
        (skin_rms * 1e3, smax * 1e3),
        (!map.fe.is_empty()).then(|| (rms(f2, fnn) * 1e3, fmax * 1e3)),
        if disp > 0.0 { skin_rms / disp } else { 0.0 },
    )
}

/// A scene's reference run, kept for the mesh axis.
pub struct Reference {
    /// The reference setting.
    pub setting: Setting,
    /// Its recorded positions.
    samples: Samples,
}

/// The progress bars of one scene: runs, and steps of the current run.
fn bars(
    progress: &indicatif::MultiProgress,
    prefix: &str,
    runs: usize,
) -> [indicatif::ProgressBar; 2] {
    let runs = progress.add(
        indicatif::ProgressBar::new(runs as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} runs {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        ),
    );
    runs.set_prefix(prefix.to_string());
    let steps_bar = progress.add(
        indicatif::ProgressBar::new(0).with_style(
            indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} steps")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        ),
    );
    steps_bar.set_prefix("steps");
    [runs, steps_bar]
}

/// Steps a setting on `model` and compares it with the reference: one row.
#[allow(clippy::too_many_arguments)]
fn measure(
    study: &Study,
    scene: &str,
    model: &Model,
    setting: Setting,
    reference: &Samples,
    ref_model: &Model,
    map: &Mapping,
    mesh: (&str, bool),
    bar: &indicatif::ProgressBar,
) -> Result<Row, StudyError> {
    let planned = steps_of(study, setting.rate);
    let what = format!("scene {scene} ({})", setting.label());
    let run = simulate(
        model,
        &setting,
        planned,
        study.common_sample_rate(),
        &what,
        bar,
    )?;
    let measured = run.failure.is_none();
    let (s, f, rel) = errors(&run.samples, model, reference, ref_model, map);
    let mut row = Row::of_run(scene, setting, false, &run, planned, map, mesh);
    row.skin_mm = measured.then_some(s);
    row.fe_mm = if measured { f } else { None };
    row.relative_skin = measured.then_some(rel);
    row.failure = run.failure;
    Ok(row)
}

impl Row {
    /// The row of `run` (one setting of `scene`, `planned` steps), its errors and failure
    /// left empty for the caller; times per simulated second over the steps taken.
    fn of_run(
        scene: &str,
        setting: Setting,
        reference: bool,
        run: &Run,
        planned: usize,
        map: &Mapping,
        mesh: (&str, bool),
    ) -> Row {
        let simulated = run.steps.max(1) as f64 / f64::from(setting.rate);
        Row {
            scene: scene.to_string(),
            setting,
            reference,
            steps: run.steps,
            steps_planned: planned,
            failure: None,
            skin_mm: None,
            fe_mm: None,
            relative_skin: None,
            wall_ms_per_sim_s: run.wall_s * 1e3 / simulated,
            cpu_ms_per_sim_s: run.cpu_s.map(|c| c * 1e3 / simulated),
            factorizations: run.factorizations,
            compared: (map.skin.len(), map.fe.len()),
            on_front: false,
            mesh: mesh.0.to_string(),
            mesh_axis: mesh.1,
            size: run.size,
            solves: run.solves,
            skin_interpolated: map.interpolated,
        }
    }
}

fn steps_of(study: &Study, rate: u32) -> usize {
    (study.duration * f64::from(rate)).round().max(1.0) as usize
}

/// The reference run of a scene on `model` (the row compares it with itself: zero error).
fn reference_run(
    study: &Study,
    scene: &str,
    model: &Model,
    pruned: bool,
    mesh: (&str, bool),
    bar: &indicatif::ProgressBar,
) -> Result<(Row, Reference), StudyError> {
    let finest = study.rates.iter().copied().max().unwrap_or(60);
    let setting = Setting {
        rate: finest * study.reference.divisor,
        integrator: IntegratorChoice::BackwardEuler,
        newton_iterations: study.reference.newton_iterations,
        newton_tolerance: study.reference.newton_tolerance,
        solver: SolverChoice::Direct,
        solver_tolerance: DEFAULT_SOLVER_TOLERANCE,
        pruned,
    };
    let what = format!(
        "scene {scene} (reference{})",
        if mesh.1 {
            format!(", mesh {}", mesh.0)
        } else {
            String::new()
        }
    );
    let planned = steps_of(study, setting.rate);
    let run = simulate(
        model,
        &setting,
        planned,
        study.common_sample_rate(),
        &what,
        bar,
    )?;
    if let Some(f) = &run.failure {
        return Err(StudyError::Reference {
            scene: scene.to_string(),
            message: f.clone(),
        });
    }
    let self_map = Mapping::new(model, model);
    let (rs, rf, rrel) = errors(&run.samples, model, &run.samples, model, &self_map);
    let mut row = Row::of_run(scene, setting, true, &run, planned, &self_map, mesh);
    row.skin_mm = Some(rs);
    row.fe_mm = rf;
    row.relative_skin = Some(rrel);
    Ok((
        row,
        Reference {
            setting,
            samples: run.samples,
        },
    ))
}

/// The settings of the sweep, in the order of the table: pruning, integrator, rate, Newton
/// count (each Newton tolerance for a count above 0), solver (each GMRES tolerance for the
/// stale solver).
pub fn settings(study: &Study) -> Vec<Setting> {
    let mut settings = Vec::new();
    for &pr in &study.pruning {
        for &integrator in &study.integrators {
            for &rate in &study.rates {
                for &n in &study.newton_iterations {
                    let tolerances = if n == 0 {
                        &study.newton_tolerances[..1]
                    } else {
                        &study.newton_tolerances[..]
                    };
                    for &newton_tolerance in tolerances {
                        for &solver in &study.solvers {
                            let gmres = if solver == SolverChoice::Stale {
                                &study.solver_tolerances[..]
                            } else {
                                &study.solver_tolerances[..1]
                            };
                            for &solver_tolerance in gmres {
                                settings.push(Setting {
                                    rate,
                                    integrator,
                                    newton_iterations: n,
                                    newton_tolerance,
                                    solver,
                                    solver_tolerance,
                                    pruned: pr,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    settings
}

/// Runs the sweep of one scene: the reference first, then every setting. `pruned` and
/// `full` are the scene's models; the reference uses the full model when the sweep has
/// pruning off, else the scene bake. Returns the rows and, when the reference ran on the
/// scene bake, the reference (for the mesh axis to reuse).
pub fn run_scene(
    study: &Study,
    scene: &str,
    pruned: &Model,
    full: Option<&Model>,
    progress: &indicatif::MultiProgress,
) -> Result<(Vec<Row>, Option<Reference>), StudyError> {
    let ref_model = full.unwrap_or(pruned);
    let settings = settings(study);
    let [runs, steps_bar] = bars(progress, scene, settings.len() + 1);
    runs.set_message("reference");
    let (reference_row, reference) = reference_run(
        study,
        scene,
        ref_model,
        full.is_none(),
        ("base", false),
        &steps_bar,
    )?;
    runs.inc(1);
    let mut rows = vec![reference_row];
    let self_map = Mapping::new(ref_model, ref_model);
    let pruned_map = Mapping::new(pruned, ref_model);
    for setting in settings {
        runs.set_message(setting.label());
        let (model, map) = if setting.pruned {
            (pruned, &pruned_map)
        } else {
            (ref_model, &self_map)
        };
        rows.push(measure(
            study,
            scene,
            model,
            setting,
            &reference.samples,
            ref_model,
            map,
            ("base", false),
            &steps_bar,
        )?);
        runs.inc(1);
    }
    runs.finish_and_clear();
    steps_bar.finish_and_clear();
    mark_front(&mut rows);
    Ok((rows, full.is_none().then_some(reference)))
}

/// The mesh axis on one scene: `variants` are `(name, scene bake)` with `base` first. The
/// finest variant (most unknowns) is the reference model: `reused` is the settings sweep's
/// reference of the scene, used when the finest is `base` (it is the same run), else a
/// reference runs on the finest. Every variant then runs the runtime's default setting at
/// each rate of `[mesh] rates` and is compared with that reference across meshes
/// ([`Mapping::across_meshes`]).
pub fn run_mesh(
    study: &Study,
    scene: &str,
    variants: &[(String, Model)],
    reused: Option<&Reference>,
    progress: &indicatif::MultiProgress,
) -> Result<Vec<Row>, StudyError> {
    let Some(axis) = &study.mesh else {
        return Ok(Vec::new());
    };
    let sizes: Vec<usize> = variants
        .iter()
        .map(|(name, m)| {
            World::new(m, Options::default())
                .map(|w| w.dofs())
                .map_err(|source| StudyError::Runtime {
                    what: format!("scene {scene} (mesh {name})"),
                    source,
                })
        })
        .collect::<Result<_, _>>()?;
    let finest = (0..variants.len())
        .max_by_key(|&i| (sizes[i], usize::from(i == 0)))
        .unwrap_or(0);
    let planned: usize = variants.len() * axis.rates.len() + 1;
    let [runs, steps_bar] = bars(progress, &format!("mesh {scene}"), planned);
    let (ref_name, ref_model) = (&variants[finest].0, &variants[finest].1);
    let mut rows = Vec::new();
    let own;
    let reference = match reused {
        Some(r) if finest == 0 => r,
        _ => {
            runs.set_message(format!("reference on {ref_name}"));
            let (row, r) =
                reference_run(study, scene, ref_model, true, (ref_name, true), &steps_bar)?;
            rows.push(row);
            own = r;
            &own
        }
    };
    runs.inc(1);
    for (name, model) in variants {
        let map = Mapping::across_meshes(model, ref_model);
        for &rate in &axis.rates {
            let setting = Setting::default_at(rate);
            runs.set_message(format!("{name} {}", setting.label()));
            rows.push(measure(
                study,
                scene,
                model,
                setting,
                &reference.samples,
                ref_model,
                &map,
                (name, true),
                &steps_bar,
            )?);
            runs.inc(1);
        }
    }
    runs.finish_and_clear();
    steps_bar.finish_and_clear();
    mark_front(&mut rows);
    Ok(rows)
}

/// Marks the rows on the Pareto front of (wall ms per simulated second, RMS skin error):
/// completed, non-reference rows that no other such row beats in both (or ties in one and
/// beats in the other).
pub fn mark_front(rows: &mut [Row]) {
    let point = |r: &Row| -> Option<(f64, f64)> {
        if r.reference {
            return None;
        }
        r.skin_mm.map(|(rms, _)| (r.wall_ms_per_sim_s, rms))
    };
    let points: Vec<Option<(f64, f64)>> = rows.iter().map(point).collect();
    for (i, row) in rows.iter_mut().enumerate() {
        let Some((t, e)) = points[i] else {
            continue;
        };
        row.on_front = !points.iter().enumerate().any(|(j, p)| {
            j != i && p.is_some_and(|(t2, e2)| t2 <= t && e2 <= e && (t2 < t || e2 < e))
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(rate: u32, wall: f64, rms: Option<f64>) -> Row {
        Row {
            scene: "s".into(),
            setting: Setting {
                rate,
                integrator: IntegratorChoice::BackwardEuler,
                newton_iterations: 0,
                newton_tolerance: 1e-7,
                solver: SolverChoice::Direct,
                solver_tolerance: 1e-8,
                pruned: true,
            },
            reference: false,
            steps: 1,
            steps_planned: 1,
            failure: rms.is_none().then(|| "step 1: failed".to_string()),
            skin_mm: rms.map(|e| (e, e)),
            fe_mm: rms.map(|e| (e, e)),
            relative_skin: rms,
            wall_ms_per_sim_s: wall,
            cpu_ms_per_sim_s: None,
            factorizations: 1,
            compared: (1, 1),
            on_front: false,
            mesh: "base".into(),
            mesh_axis: false,
            size: ModelSize::default(),
            solves: 1,
            skin_interpolated: 0,
        }
    }

    #[test]
    fn front_keeps_only_undominated_completed_rows() {
        let mut rows = vec![
            row(30, 100.0, Some(0.5)),
            row(60, 200.0, Some(0.3)),
            row(90, 250.0, Some(0.4)), // slower and worse than the 60
            row(120, 400.0, Some(0.1)),
            row(240, 50.0, None),       // failed: never on the front
            row(480, 400.0, Some(0.1)), // ties the 120: neither beats the other
        ];
        let mut reference = row(3840, 10.0, Some(0.0));
        reference.reference = true;
        rows.push(reference);
        mark_front(&mut rows);
        let front: Vec<bool> = rows.iter().map(|r| r.on_front).collect();
        assert_eq!(front, [true, true, false, true, false, true, false]);
    }

    #[test]
    fn default_setting_and_labels() {
        let r = row(60, 1.0, Some(1.0));
        assert!(r.setting.is_default());
        assert_eq!(r.setting.label(), "be-60hz-n0-direct-pruned");
        assert!(!row(30, 1.0, Some(1.0)).setting.is_default());
    }

    #[test]
    fn tolerance_labels_only_when_not_the_default() {
        let mut s = row(60, 1.0, Some(1.0)).setting;
        s.newton_tolerance = 1e-5;
        assert_eq!(
            s.label(),
            "be-60hz-n0-direct-pruned",
            "no Newton: no tolerance"
        );
        s.newton_iterations = 1;
        assert_eq!(s.label(), "be-60hz-n1-tol1e-5-direct-pruned");
        s.solver = SolverChoice::Stale;
        assert_eq!(s.label(), "be-60hz-n1-tol1e-5-stale-pruned");
        s.solver_tolerance = 1e-4;
        assert_eq!(s.label(), "be-60hz-n1-tol1e-5-stale-gmres1e-4-pruned");
        assert!(matches!(
            s.options().linear_solver,
            nape_runtime::LinearSolver::StaleFactor { tolerance, .. } if tolerance == 1e-4
        ));
    }
}
