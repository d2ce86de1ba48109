//! The stability grid: stiff and extreme cases built in memory on a small model (the
//! study's first scene bake: on the phantom the pruned jaw opening, 4 FE bodies and about
//! 4,700 unknowns), each run with every integrator. The scene's drives are removed (the
//! mandible held, gravity kept), so that apart from the whip and the pose past the limit
//! every case is a closed system whose energy can only fall or settle.
//!
//! Verdicts: **stable** (every step succeeded, the state stayed finite and, without a drive,
//! the energy bounded), **flagged-by-runtime** (`World::new` or `World::step` returned an
//! error, or the energy grew past the bound and the runtime's closed-system check flagged it
//! in `StepReport::energy_growth`: the runtime noticed), **silent-failure** (every step succeeded but the state became
//! NaN or infinite, or the energy of an undriven case grew past the bound: the runtime did
//! not notice), **not-applicable** (the model lacks what the case changes).

use nape_format::{ElementKind, Model};
use nape_runtime::{Options, World};

use crate::config::IntegratorChoice;
use crate::measure::{Clocks, min_scaled_jacobian};

/// What a case changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Change {
    /// Every FE body's Young's modulus, Pa.
    Youngs(f64),
    /// Every FE body's Poisson's ratio.
    Poisson(f64),
    /// Every spring's stiffness, N/m.
    SpringStiffness(f64),
    /// FE node and skin vertex masses multiplied by this.
    MassScale(f64),
    /// The first element of FE body 0 flattened: its top nodes moved towards the points
    /// under them to this fraction of the height (rest shape and rest volume: a sliver).
    Sliver(f64),
    /// The first element of FE body 0 inverted at the start: its top nodes mirrored through
    /// its bottom (`World::set_particle_position`).
    Invert,
    /// The scene's driven joint as a sine over its range with this peak rate, rad/s.
    Whip(f64),
    /// The scene's driven joint prescribed past its upper limit by this fraction of its
    /// range (the runtime clamps driven joints to their limits).
    PastLimit(f64),
    /// A jointed dynamic body given this angular speed, rad/s, about its x axis (into its
    /// limits).
    Spin(f64),
}

/// One case of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Short name (`E=5e9Pa`).
    pub name: String,
    /// Family (`youngs`, `springs`, `dt`, ...).
    pub group: &'static str,
    /// Time step, s.
    pub dt: f64,
    /// The changes, applied in order.
    pub changes: Vec<Change>,
}

/// The grid: 44 cases, each run with every integrator.
pub fn grid() -> Vec<Case> {
    let case = |name: String, group: &'static str, dt: f64, changes: Vec<Change>| Case {
        name,
        group,
        dt,
        changes,
    };
    let h = 1.0 / 60.0;
    let mut cases = vec![case("baseline".into(), "baseline", h, vec![])];
    for e in [5e4, 5e5, 5e6, 5e7, 5e8, 5e9] {
        cases.push(case(
            format!("E={e:e}Pa"),
            "youngs",
            h,
            vec![Change::Youngs(e)],
        ));
    }
    for k in [1e2, 1e3, 1e4, 1e5, 1e6, 1e7] {
        cases.push(case(
            format!("k={k:e}N/m"),
            "springs",
            h,
            vec![Change::SpringStiffness(k)],
        ));
    }
    for r in [1000u32, 480, 240, 120, 30, 24] {
        cases.push(case(format!("dt=1/{r}"), "dt", 1.0 / f64::from(r), vec![]));
    }
    for nu in [0.3, 0.4, 0.45, 0.49, 0.499] {
        cases.push(case(
            format!("nu={nu}"),
            "poisson",
            h,
            vec![Change::Poisson(nu)],
        ));
    }
    for f in [0.5, 2.0] {
        cases.push(case(
            format!("driven joint past limit +{f} range"),
            "limits",
            h,
            vec![Change::PastLimit(f)],
        ));
    }
    cases.push(case(
        "jointed body spun 10 rad/s".into(),
        "limits",
        h,
        vec![Change::Spin(10.0)],
    ));
    cases.push(case(
        "whip 10 rad/s".into(),
        "whip",
        h,
        vec![Change::Whip(10.0)],
    ));
    cases.push(case(
        "whip 10 rad/s, dt=1/240".into(),
        "whip",
        1.0 / 240.0,
        vec![Change::Whip(10.0)],
    ));
    cases.push(case(
        "whip 10 rad/s, E=5e9Pa".into(),
        "whip",
        h,
        vec![Change::Whip(10.0), Change::Youngs(5e9)],
    ));
    cases.push(case(
        "inverted element".into(),
        "inverted",
        h,
        vec![Change::Invert],
    ));
    cases.push(case(
        "inverted element, dt=1/240".into(),
        "inverted",
        1.0 / 240.0,
        vec![Change::Invert],
    ));
    cases.push(case(
        "inverted element, E=5e9Pa".into(),
        "inverted",
        h,
        vec![Change::Invert, Change::Youngs(5e9)],
    ));
    for f in [1e-1, 1e-2, 1e-3] {
        cases.push(case(
            format!("sliver h x{f}"),
            "sliver",
            h,
            vec![Change::Sliver(f)],
        ));
    }
    for s in [1e-3, 1e-6, 1e-9] {
        cases.push(case(
            format!("masses x{s}"),
            "masses",
            h,
            vec![Change::MassScale(s)],
        ));
    }
    let combos: [(&str, f64, Vec<Change>); 6] = [
        ("E=5e9Pa, dt=1/24", 1.0 / 24.0, vec![Change::Youngs(5e9)]),
        (
            "k=1e7N/m, dt=1/24",
            1.0 / 24.0,
            vec![Change::SpringStiffness(1e7)],
        ),
        (
            "nu=0.499, E=5e9Pa",
            h,
            vec![Change::Poisson(0.499), Change::Youngs(5e9)],
        ),
        (
            "masses x1e-6, k=1e7N/m",
            h,
            vec![Change::MassScale(1e-6), Change::SpringStiffness(1e7)],
        ),
        (
            "inverted element, whip",
            h,
            vec![Change::Invert, Change::Whip(10.0)],
        ),
        (
            "E=5e4Pa, whip, dt=1/24",
            1.0 / 24.0,
            vec![Change::Youngs(5e4), Change::Whip(10.0)],
        ),
    ];
    for (name, dt, changes) in combos {
        cases.push(case(name.into(), "combined", dt, changes));
    }
    cases
}

/// How a case ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Finite, bounded, every step succeeded.
    Stable,
    /// The runtime returned an error, or flagged the energy growth that made the case
    /// unbounded.
    Flagged,
    /// NaN or unbounded energy without an error from the runtime.
    Silent,
    /// The case does not apply to the model (no driven joint, no dynamic body).
    Unusable,
}

impl Verdict {
    /// The name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Stable => "stable",
            Verdict::Flagged => "flagged-by-runtime",
            Verdict::Silent => "silent-failure",
            Verdict::Unusable => "not-applicable",
        }
    }
}

/// The outcome of one case with one integrator (a row of `stability.csv`).
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The case.
    pub case: Case,
    /// The integrator.
    pub integrator: IntegratorChoice,
    /// The verdict.
    pub verdict: Verdict,
    /// Largest growth of the total energy above its value after the first step, over the
    /// model's energy scale ([`energy_scale`]); 0 when it never rises (a closed,
    /// dissipative system only loses energy, however much stored energy it releases).
    pub max_energy_ratio: f64,
    /// Whether a non-finite position or energy was seen on a step the runtime accepted.
    pub nan: bool,
    /// Smallest corner scaled Jacobian of any element at any step (start included).
    pub min_scaled_jacobian: f64,
    /// Most inverted elements after a step (or at the start).
    pub worst_inverted: usize,
    /// Inverted elements at the end.
    pub final_inverted: usize,
    /// Largest joint constraint error, m.
    pub max_joint_error: f64,
    /// Steps the runtime flagged with energy growth (closed systems only).
    pub energy_growth_flags: usize,
    /// Steps completed / planned.
    pub steps: (usize, usize),
    /// Wall and on-CPU time of the steps, ms.
    pub wall_ms: f64,
    /// On-CPU ms, where `/proc/thread-self/schedstat` exists.
    pub cpu_ms: Option<f64>,
    /// The runtime's error message, if any.
    pub error: Option<String>,
}

impl Outcome {
    /// One line saying why the verdict is what it is.
    pub fn explanation(&self, energy_bound: f64) -> String {
        match self.verdict {
            Verdict::Flagged => format!(
                "the runtime reported it after {} of {} steps: {}",
                self.steps.0,
                self.steps.1,
                self.error.as_deref().unwrap_or("(no message)")
            ),
            Verdict::Silent => format!(
                "SILENT: {} after {} steps and no error from the runtime",
                if self.nan {
                    "a non-finite state".to_string()
                } else {
                    format!(
                        "energy growth {:.3e} times the energy scale (bound {energy_bound})",
                        self.max_energy_ratio
                    )
                },
                self.steps.0
            ),
            Verdict::Unusable => format!(
                "the case does not apply to this model: {}",
                self.error.as_deref().unwrap_or("(no message)")
            ),
            Verdict::Stable => {
                let inversion = if self.worst_inverted == 0 {
                    String::from("no element inverted")
                } else if self.final_inverted == 0 {
                    format!(
                        "{} element(s) inverted, recovered by the end",
                        self.worst_inverted
                    )
                } else {
                    format!(
                        "{} element(s) inverted, {} still inverted at the end (counted in every \
                         StepReport)",
                        self.worst_inverted, self.final_inverted
                    )
                };
                format!(
                    "all {} steps finite, energy growth {:.3}x the energy scale{}, {inversion}, \
                     joint error <= {:.1e} m",
                    self.steps.0,
                    self.max_energy_ratio,
                    if driven(&self.case) {
                        " (driven: the drive's work is not booked, not judged)"
                    } else {
                        ""
                    },
                    self.max_joint_error
                )
            }
        }
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add_scaled(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// An element picked for a sliver or an inversion: its kind, its nodes, and each top node
/// with the point under it.
type Picked = (ElementKind, Vec<usize>, Vec<(usize, [f64; 3])>);

/// The first element of FE body 0 as (kind, node indices) with its "top" nodes paired with
/// the "bottom" points they stand over: a hex's top face over its bottom face, a wedge's top
/// triangle over its bottom one, a tet's apex over its base's centroid.
fn first_element(model: &Model) -> Option<Picked> {
    let body = model.fe_bodies.first()?;
    let kind = *body.element_kinds.first()?;
    let nodes: Vec<usize> = body.connectivity[..kind.nodes()]
        .iter()
        .map(|&i| i as usize)
        .collect();
    let x = |i: usize| body.nodes[nodes[i]];
    let pairs = match kind {
        ElementKind::Hex8 => (0..4).map(|q| (nodes[q + 4], x(q))).collect(),
        ElementKind::Wedge6 => (0..3).map(|q| (nodes[q + 3], x(q))).collect(),
        ElementKind::Tet4 => {
            let mut c = [0.0; 3];
            for q in 0..3 {
                c = add_scaled(c, x(q), 1.0 / 3.0);
            }
            vec![(nodes[3], c)]
        }
    };
    Some((kind, nodes, pairs))
}

/// The model of a case: the base model without its scene's drives (joint and activation
/// tracks: the grid's own drives come from the changes), with the case's changes to the
/// model itself applied; start-state changes come in [`prepare`].
fn case_model(base: &Model, case: &Case) -> Model {
    let mut model = base.clone();
    if let Some(scene) = model.scene.as_mut() {
        scene.joint_tracks.clear();
        scene.activation_tracks.clear();
    }
    for change in &case.changes {
        match *change {
            Change::Youngs(e) => model
                .fe_bodies
                .iter_mut()
                .for_each(|b| b.material.youngs_modulus = e),
            Change::Poisson(nu) => model
                .fe_bodies
                .iter_mut()
                .for_each(|b| b.material.poisson_ratio = nu),
            Change::SpringStiffness(k) => model.springs.k.iter_mut().for_each(|s| *s = k),
            Change::MassScale(s) => {
                model
                    .fe_bodies
                    .iter_mut()
                    .flat_map(|b| b.node_masses.iter_mut())
                    .for_each(|m| *m *= s);
                model.skin.vertex_masses.iter_mut().for_each(|m| *m *= s);
            }
            Change::Sliver(f) => {
                if let Some((kind, nodes, pairs)) = first_element(&model) {
                    let body = &mut model.fe_bodies[0];
                    for (top, bottom) in pairs {
                        body.nodes[top] = add_scaled(bottom, sub(body.nodes[top], bottom), f);
                    }
                    let p: Vec<[f64; 3]> = nodes.iter().map(|&i| body.nodes[i]).collect();
                    if let Some(v) = body.rest_volumes.first_mut() {
                        *v = nape_format::sample::element_volume(kind, &p);
                    }
                }
            }
            Change::Invert | Change::Whip(_) | Change::PastLimit(_) | Change::Spin(_) => {}
        }
    }
    model
}

/// The first joint the base scene drove (a kinematic child), if any.
fn driven_joint(base: &Model) -> Option<usize> {
    let scene = base.scene.as_ref()?;
    scene.joint_tracks.first().map(|t| t.joint as usize)
}

/// The dynamic child of the first joint that has one (else the first dynamic body).
fn spun_body(model: &Model) -> Option<usize> {
    let dynamic = |b: usize| model.bodies[b].motion == nape_format::Motion::Dynamic;
    model
        .joints
        .iter()
        .map(|j| j.child as usize)
        .find(|&b| dynamic(b))
        .or_else(|| (0..model.bodies.len()).find(|&b| dynamic(b)))
}

/// Start-state changes: the inversion, the spin, the prescribed angle past the limit.
fn prepare(world: &mut World, base: &Model, model: &Model, case: &Case) -> Result<(), String> {
    for change in &case.changes {
        match *change {
            Change::Invert => {
                let (_, _, pairs) = first_element(model).ok_or("the model has no FE element")?;
                for (top, bottom) in pairs {
                    let x = model.fe_bodies[0].nodes[top];
                    world
                        .set_particle_position(top, add_scaled(bottom, sub(x, bottom), -1.0))
                        .map_err(|e| e.to_string())?;
                }
            }
            Change::Spin(w) => {
                let b = spun_body(model).ok_or("the model has no dynamic body")?;
                world
                    .set_body_velocity(b, [0.0; 3], [w, 0.0, 0.0])
                    .map_err(|e| e.to_string())?;
            }
            Change::PastLimit(f) => {
                let j = driven_joint(base).ok_or("the scene drives no joint")?;
                let [lo, hi] = model.joints[j].limits[0];
                world
                    .set_joint_values(j, [hi + f * (hi - lo), 0.0, 0.0])
                    .map_err(|e| e.to_string())?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn whip_rate(case: &Case) -> Option<f64> {
    case.changes.iter().find_map(|c| match *c {
        Change::Whip(r) => Some(r),
        _ => None,
    })
}

/// Whether the case drives a joint (a whip or a pose past the limit): the driving body's
/// work is not booked in the energy (docs/runtime.md), so energy does not judge the case.
fn driven(case: &Case) -> bool {
    case.changes
        .iter()
        .any(|c| matches!(c, Change::Whip(_) | Change::PastLimit(_)))
}

/// The energy scale of a model, J: its moving mass M (dynamic bodies, FE nodes, skin
/// vertices) moving at 1 m/s and lifted by 0.1 m, `M (1/2 · 1² + 9.81 · 0.1)`. A case whose
/// energy grows by more than `energy_bound` times this above its first-step value, with no
/// drive, has gained energy from nowhere.
pub fn energy_scale(model: &Model) -> f64 {
    let dynamic: f64 = model
        .bodies
        .iter()
        .filter(|b| b.motion == nape_format::Motion::Dynamic)
        .map(|b| b.mass)
        .sum();
    let fe: f64 = model
        .fe_bodies
        .iter()
        .flat_map(|b| b.node_masses.iter())
        .sum();
    let skin: f64 = model.skin.vertex_masses.iter().sum();
    (dynamic + fe + skin) * (0.5 + 9.81 * 0.1)
}

/// Runs one case with one integrator for `duration` simulated seconds.
pub fn run_case(
    base: &Model,
    case: &Case,
    integrator: IntegratorChoice,
    duration: f64,
    energy_bound: f64,
) -> Outcome {
    let model = case_model(base, case);
    let planned = (duration / case.dt).round().max(1.0) as usize;
    let mut out = Outcome {
        case: case.clone(),
        integrator,
        verdict: Verdict::Stable,
        max_energy_ratio: 0.0,
        nan: false,
        min_scaled_jacobian: f64::INFINITY,
        worst_inverted: 0,
        final_inverted: 0,
        max_joint_error: 0.0,
        energy_growth_flags: 0,
        steps: (0, planned),
        wall_ms: 0.0,
        cpu_ms: None,
        error: None,
    };
    let options = Options {
        integrator: integrator.runtime(),
        ..Options::default()
    };
    let mut world = match World::new(&model, options) {
        Ok(w) => w,
        Err(e) => {
            out.verdict = Verdict::Flagged;
            out.error = Some(format!("at load: {e}"));
            return out;
        }
    };
    if let Err(e) = prepare(&mut world, base, &model, case) {
        out.verdict = Verdict::Unusable;
        out.error = Some(format!("setting up: {e}"));
        return out;
    }
    let msj = |world: &World| min_scaled_jacobian(&model, world).unwrap_or(f64::INFINITY);
    out.min_scaled_jacobian = msj(&world);
    // Elements inverted at the start count as inverted (a negative scaled Jacobian).
    if out.min_scaled_jacobian < 0.0 {
        out.worst_inverted = 1;
    }
    let whip = whip_rate(case).zip(driven_joint(base));
    let mut first_energy = None;
    let scale = energy_scale(&model).max(1e-12);
    let clocks = Clocks::start();
    for i in 1..=planned {
        if let Some((rate, j)) = whip {
            // A sine about the middle of the joint's range, half the range wide, with a
            // peak rate of `rate`.
            let [lo, hi] = model.joints[j].limits[0];
            let (mid, amplitude) = ((lo + hi) / 2.0, ((hi - lo) / 2.0).max(1e-3));
            let t = i as f64 * case.dt;
            let omega = rate / amplitude;
            let angle = mid + amplitude * (omega * t).sin();
            if let Err(e) = world.set_joint_values(j, [angle, 0.0, 0.0]) {
                out.verdict = Verdict::Flagged;
                out.error = Some(format!("step {i}: {e}"));
                break;
            }
        }
        match world.step(case.dt) {
            Ok(report) => {
                out.steps.0 = i;
                let e = report.energy.total();
                let finite = e.is_finite()
                    && world
                        .particle_positions()
                        .iter()
                        .all(|p| p.iter().all(|c| c.is_finite()));
                if !finite {
                    out.nan = true;
                    break;
                }
                let first = *first_energy.get_or_insert(e);
                out.max_energy_ratio = out.max_energy_ratio.max((e - first) / scale);
                out.worst_inverted = out.worst_inverted.max(report.inverted_elements);
                out.final_inverted = report.inverted_elements;
                out.max_joint_error = out.max_joint_error.max(report.joint_error);
                if report.energy_growth.is_some() {
                    out.energy_growth_flags += 1;
                }
                out.min_scaled_jacobian = out.min_scaled_jacobian.min(msj(&world));
            }
            Err(e) => {
                out.verdict = Verdict::Flagged;
                out.error = Some(format!("step {i}: {e}"));
                break;
            }
        }
    }
    let (wall, cpu) = clocks.elapsed();
    out.wall_ms = wall * 1e3;
    out.cpu_ms = cpu.map(|c| c * 1e3);
    let unbounded = !driven(case) && out.max_energy_ratio > energy_bound;
    if out.verdict == Verdict::Stable && (out.nan || unbounded) {
        if !out.nan && out.energy_growth_flags > 0 {
            // The runtime said so in its step reports: not silent.
            out.verdict = Verdict::Flagged;
            out.error = Some(format!(
                "energy growth flagged in StepReport::energy_growth on {} steps (growth {:.3e}x \
                 the energy scale)",
                out.energy_growth_flags, out.max_energy_ratio
            ));
        } else {
            out.verdict = Verdict::Silent;
        }
    }
    out
}

/// Runs the whole grid with every integrator, with a progress bar.
pub fn run_grid(
    base: &Model,
    duration: f64,
    energy_bound: f64,
    progress: &indicatif::MultiProgress,
) -> Vec<Outcome> {
    let cases = grid();
    let integrators = IntegratorChoice::ALL;
    let bar = progress.add(
        indicatif::ProgressBar::new((cases.len() * integrators.len()) as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} cases {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        ),
    );
    bar.set_prefix("stability");
    let mut out = Vec::new();
    for &integrator in &integrators {
        for case in &cases {
            bar.set_message(format!("{} {}", integrator.name(), case.name));
            out.push(run_case(base, case, integrator, duration, energy_bound));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    out
}
