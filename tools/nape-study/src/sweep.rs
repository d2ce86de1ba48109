//! The error-against-run-time study: per scene a reference run (backward Euler, Newton
//! converged, direct solve, the finest swept step divided by `reference.divisor`), then every
//! setting of the sweep, compared with it at the common sample times.

use std::collections::HashMap;

use nape_format::{BindingKind, Model};
use nape_runtime::{Options, World};

use crate::StudyError;
use crate::config::{IntegratorChoice, SolverChoice, Study};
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
    /// The scene bake (`true`) or the full model.
    pub pruned: bool,
}

impl Setting {
    /// The setting's label, e.g. `be-60hz-n0-direct-pruned`.
    pub fn label(&self) -> String {
        format!(
            "{}-{}hz-n{}-{}-{}",
            match self.integrator {
                IntegratorChoice::BackwardEuler => "be",
                IntegratorChoice::Newmark => "nm",
            },
            self.rate,
            self.newton_iterations,
            self.solver.name(),
            if self.pruned { "pruned" } else { "full" }
        )
    }

    /// Whether this is the runtime's default (backward Euler, 1/60 s, one linearized solve,
    /// direct) on the scene bake.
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
            linear_solver: self.solver.runtime(),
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
    /// On the Pareto front of its scene (error against wall time).
    pub on_front: bool,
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

/// How a setting's model maps onto the reference model: skin vertex pairs (matched by
/// identical rest position) and FE body pairs (matched by name and node count).
struct Mapping {
    skin: Vec<(usize, usize)>,
    fe: Vec<(usize, usize)>,
}

impl Mapping {
    fn new(model: &Model, reference: &Model) -> Mapping {
        let by_rest: HashMap<[u64; 3], usize> = skin_keys(reference)
            .into_iter()
            .map(|(i, k)| (k, i))
            .collect();
        let skin = skin_keys(model)
            .into_iter()
            .filter_map(|(i, k)| by_rest.get(&k).map(|&j| (i, j)))
            .collect();
        let fe = model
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
            .collect();
        Mapping { skin, fe }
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
    Ok(Run {
        samples,
        steps: done,
        failure,
        wall_s,
        cpu_s,
        factorizations,
    })
}

/// Errors of a run against the reference: ((rms, max) skin mm, (rms, max) FE mm, relative).
fn errors(
    run: &Samples,
    model: &Model,
    reference: &Samples,
    ref_model: &Model,
    map: &Mapping,
) -> ((f64, f64), (f64, f64), f64) {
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
        for &(i, j) in &map.skin {
            let e = dist(skin[i], rskin[j]);
            s2 += e * e;
            smax = smax.max(e);
            sn += 1;
            let u = dist(rskin[j], ref_model.skin.vertices[j]);
            d2 += u * u;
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
        (rms(f2, fnn) * 1e3, fmax * 1e3),
        if disp > 0.0 { skin_rms / disp } else { 0.0 },
    )
}

/// Runs the sweep of one scene: the reference first, then every setting. `pruned` and
/// `full` are the scene's models; the reference uses the full model when the sweep has
/// pruning off, else the scene bake.
pub fn run_scene(
    study: &Study,
    scene: &str,
    pruned: &Model,
    full: Option<&Model>,
    progress: &indicatif::MultiProgress,
) -> Result<Vec<Row>, StudyError> {
    let finest = study.rates.iter().copied().max().unwrap_or(60);
    let reference_setting = Setting {
        rate: finest * study.reference.divisor,
        integrator: IntegratorChoice::BackwardEuler,
        newton_iterations: study.reference.newton_iterations,
        newton_tolerance: study.reference.newton_tolerance,
        solver: SolverChoice::Direct,
        pruned: full.is_none(),
    };
    let ref_model = full.unwrap_or(pruned);
    let mut settings = Vec::new();
    for &pr in &study.pruning {
        for &integrator in &study.integrators {
            for &rate in &study.rates {
                for &n in &study.newton_iterations {
                    for &solver in &study.solvers {
                        settings.push(Setting {
                            rate,
                            integrator,
                            newton_iterations: n,
                            newton_tolerance: 1e-7,
                            solver,
                            pruned: pr,
                        });
                    }
                }
            }
        }
    }
    let runs = progress.add(
        indicatif::ProgressBar::new(settings.len() as u64 + 1).with_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} runs {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        ),
    );
    runs.set_prefix(scene.to_string());
    let steps_bar = progress.add(
        indicatif::ProgressBar::new(0).with_style(
            indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} steps")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        ),
    );
    steps_bar.set_prefix("steps");
    let steps_of = |rate: u32| (study.duration * f64::from(rate)).round().max(1.0) as usize;
    runs.set_message(format!("reference {}", reference_setting.label()));
    let what = format!("scene {scene} (reference)");
    let reference = simulate(
        ref_model,
        &reference_setting,
        steps_of(reference_setting.rate),
        study.common_sample_rate(),
        &what,
        &steps_bar,
    )?;
    if let Some(f) = &reference.failure {
        return Err(StudyError::Reference {
            scene: scene.to_string(),
            message: f.clone(),
        });
    }
    runs.inc(1);
    let sim_s = |steps: usize, rate: u32| steps as f64 / f64::from(rate);
    let self_map = Mapping::new(ref_model, ref_model);
    let (rs, rf, rrel) = errors(
        &reference.samples,
        ref_model,
        &reference.samples,
        ref_model,
        &self_map,
    );
    let mut rows = vec![Row {
        scene: scene.to_string(),
        setting: reference_setting,
        reference: true,
        steps: reference.steps,
        steps_planned: steps_of(reference_setting.rate),
        failure: None,
        skin_mm: Some(rs),
        fe_mm: Some(rf),
        relative_skin: Some(rrel),
        wall_ms_per_sim_s: reference.wall_s * 1e3 / sim_s(reference.steps, reference_setting.rate),
        cpu_ms_per_sim_s: reference
            .cpu_s
            .map(|c| c * 1e3 / sim_s(reference.steps, reference_setting.rate)),
        factorizations: reference.factorizations,
        compared: (self_map.skin.len(), self_map.fe.len()),
        on_front: false,
    }];
    let pruned_map = Mapping::new(pruned, ref_model);
    for setting in settings {
        runs.set_message(setting.label());
        let model = if setting.pruned {
            pruned
        } else {
            full.unwrap_or(pruned)
        };
        let map = if setting.pruned {
            &pruned_map
        } else {
            &self_map
        };
        let planned = steps_of(setting.rate);
        let what = format!("scene {scene} ({})", setting.label());
        let run = simulate(
            model,
            &setting,
            planned,
            study.common_sample_rate(),
            &what,
            &steps_bar,
        )?;
        let measured = run.failure.is_none();
        let (s, f, rel) = errors(&run.samples, model, &reference.samples, ref_model, map);
        let simulated = sim_s(run.steps.max(1), setting.rate);
        rows.push(Row {
            scene: scene.to_string(),
            setting,
            reference: false,
            steps: run.steps,
            steps_planned: planned,
            failure: run.failure,
            skin_mm: measured.then_some(s),
            fe_mm: measured.then_some(f),
            relative_skin: measured.then_some(rel),
            wall_ms_per_sim_s: run.wall_s * 1e3 / simulated,
            cpu_ms_per_sim_s: run.cpu_s.map(|c| c * 1e3 / simulated),
            factorizations: run.factorizations,
            compared: (map.skin.len(), map.fe.len()),
            on_front: false,
        });
        runs.inc(1);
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
}
