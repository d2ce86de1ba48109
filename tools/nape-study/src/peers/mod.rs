//! Peers (issue 8 part 3, docs/study.md "Peers"): nape beside MuJoCo on one muscle, and the
//! cantilever of SOFA's benchmarks, in one run of `nape-study` on a study file with a
//! `[peers]` table.
//!
//! - [`config`] reads the study file;
//! - [`muscle`] loads the muscle from the pipeline's artifacts, builds nape's model of it and
//!   steps it;
//! - [`mujoco`] runs `scripts/peers/mujoco_flex.py` on the same mesh, material and motion;
//! - [`cantilever`] times the beam;
//! - this module runs them in order and writes `peers.csv`, `peers_bisection.csv`,
//!   `cantilever.csv` and `peers.md`.

pub mod cantilever;
pub mod config;
pub mod mujoco;
pub mod muscle;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nape_runtime::Options;

use crate::StudyError;
use crate::output::write_atomically;
use cantilever::BeamRow;
use config::{Muscle, PeersStudy};
use muscle::{PeerScene, RunOutcome, Samples};

/// One timed run of either engine with its errors.
#[derive(Clone, Debug)]
pub struct PeerRow {
    /// `nape` or `mujoco`.
    pub engine: &'static str,
    /// `reference`, `largest-stable` or `rate`.
    pub kind: &'static str,
    /// The run.
    pub run: RunOutcome,
    /// RMS and largest distance of the free nodes from nape's reference, mm.
    pub error: Option<(f64, f64)>,
    /// RMS distance from the same engine's finest run, mm.
    pub self_error: Option<f64>,
}

impl PeerRow {
    /// Wall ms per simulated second.
    pub fn wall_ms_per_sim_s(&self, duration: f64) -> f64 {
        self.run.wall_s / duration * 1e3
    }

    /// On-CPU ms per simulated second.
    pub fn cpu_ms_per_sim_s(&self, duration: f64) -> Option<f64> {
        self.run.cpu_s.map(|c| c / duration * 1e3)
    }
}

/// The comparison at one MuJoCo run: nape's fastest run at equal or lower error.
#[derive(Clone, Debug)]
pub struct Ratio {
    /// The MuJoCo row (index into the rows).
    pub mujoco: usize,
    /// nape's fastest row whose RMS error is at most MuJoCo's (index), if any.
    pub nape: Option<usize>,
    /// nape's over MuJoCo's wall time per simulated second.
    pub wall: Option<f64>,
    /// The same in on-CPU time.
    pub cpu: Option<f64>,
}

/// Everything a peers study measured.
#[derive(Clone, Debug)]
pub struct PeersOutcome {
    /// The muscle scene.
    pub scene: PeerScene,
    /// nape's bisection trials and its largest stable step.
    pub nape_bisection: (Vec<RunOutcome>, Option<f64>),
    /// MuJoCo's results.
    pub mujoco: mujoco::MujocoResults,
    /// Every timed row, nape's reference first.
    pub rows: Vec<PeerRow>,
    /// One comparison per MuJoCo row with an error.
    pub ratios: Vec<Ratio>,
    /// Largest distance of a pinned node from its target in nape's reference, mm.
    pub pin_error_mm: f64,
    /// The cantilever's rows.
    pub beam: Vec<BeamRow>,
    /// Load averages before and after the muscle comparison.
    pub load: (String, String),
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into())
}

fn sample_times(spec: &Muscle) -> Vec<f64> {
    let n = (spec.duration * f64::from(spec.sample_rate) + 1e-9).floor() as usize;
    (1..=n)
        .map(|j| j as f64 / f64::from(spec.sample_rate))
        .collect()
}

/// nape's bisection for the largest stable step (default options), in log dt.
fn nape_bisection(
    scene: &PeerScene,
    model: &nape_format::Model,
    spec: &Muscle,
    times: &[f64],
) -> Result<(Vec<RunOutcome>, Option<f64>), StudyError> {
    let b = spec.bisection;
    let run = |dt| {
        muscle::run_nape(
            scene,
            model,
            Options::default(),
            dt,
            spec.duration,
            times,
            spec.energy_bound,
            false,
        )
    };
    let mut trials = vec![run(b.dt_max)?];
    if trials[0].stable {
        return Ok((trials, Some(b.dt_max)));
    }
    trials.push(run(b.dt_min)?);
    if !trials[1].stable {
        return Ok((trials, None));
    }
    let (mut lo, mut hi) = (b.dt_min, b.dt_max);
    for _ in 0..b.iterations {
        let mid = (lo * hi).sqrt();
        let t = run(mid)?;
        if t.stable {
            lo = mid;
        } else {
            hi = mid;
        }
        trials.push(t);
    }
    Ok((trials, Some(lo)))
}

fn rms_between(a: &Samples, b: &Samples, nodes: &[usize]) -> Option<f64> {
    muscle::node_errors(a, b, nodes).map(|(rms, _)| rms)
}

/// Runs the study: the pipeline, the muscle in both engines, the cantilever; writes the
/// outputs into `out` and returns what was measured.
pub fn run(
    study: &PeersStudy,
    anatomy: Option<&Path>,
    out: &Path,
    machine: &str,
) -> Result<PeersOutcome, StudyError> {
    std::fs::create_dir_all(out).map_err(|e| StudyError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let progress = indicatif::MultiProgress::new();
    let spinner = progress.add(indicatif::ProgressBar::new_spinner());
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    spinner.set_message(format!("nape run {}", study.pipeline.display()));
    // Through the bake only (its [sim] and [study] left out), as the error study does.
    let pipeline = crate::models::derived_pipeline(&study.pipeline, None, out)?;
    let artifacts = crate::models::run_pipeline(&pipeline, &out.join("pipeline"), anatomy)?;
    let spec = &study.muscle;
    let scene = PeerScene::load(&artifacts, spec)?;
    let model = scene.nape_model(spec.pin_stiffness, spec.duration);
    let times = sample_times(spec);
    let load_before = load_average();

    let finest = spec.nape_rates.last().copied().unwrap_or(60);
    let ref_dt = 1.0 / (f64::from(finest) * f64::from(spec.reference.divisor));
    spinner.set_message(format!("nape reference at dt = {ref_dt:.3e} s"));
    let ref_options = Options {
        newton_iterations: spec.reference.newton_iterations,
        newton_tolerance: spec.reference.newton_tolerance,
        ..Options::default()
    };
    let reference = muscle::run_nape(
        &scene,
        &model,
        ref_options,
        ref_dt,
        spec.duration,
        &times,
        spec.energy_bound,
        true,
    )?;
    let Some(ref_samples) = reference.samples.clone() else {
        return Err(StudyError::Reference {
            scene: "peer muscle".into(),
            message: reference.reason.clone(),
        });
    };
    spinner.set_message("nape: largest stable step");
    let nape_bisection = nape_bisection(&scene, &model, spec, &times)?;
    let mut rows = vec![PeerRow {
        engine: "nape",
        kind: "reference",
        run: reference,
        error: None,
        self_error: None,
    }];
    let mut nape_dts: Vec<(f64, &'static str)> = Vec::new();
    if let Some(dt) = nape_bisection.1 {
        nape_dts.push((dt, "largest-stable"));
    }
    for &r in &spec.nape_rates {
        let dt = 1.0 / f64::from(r);
        if nape_dts.iter().all(|(d, _)| (d - dt).abs() > 1e-12 * dt) {
            nape_dts.push((dt, "rate"));
        }
    }
    for (dt, kind) in nape_dts {
        spinner.set_message(format!("nape at dt = {dt:.4} s"));
        let run = muscle::run_nape(
            &scene,
            &model,
            Options::default(),
            dt,
            spec.duration,
            &times,
            spec.energy_bound,
            true,
        )?;
        rows.push(PeerRow {
            engine: "nape",
            kind,
            run,
            error: None,
            self_error: None,
        });
    }
    spinner.set_message("MuJoCo (scripts/peers/mujoco_flex.py)");
    let mujoco = mujoco::run(&scene, spec, &times, &out.join("mujoco"))?;
    let load_after = load_average();
    for (i, run) in mujoco.timed.iter().enumerate() {
        let largest = i == 0 && mujoco.largest_stable_dt.is_some_and(|d| d == run.dt);
        rows.push(PeerRow {
            engine: "mujoco",
            kind: if largest { "largest-stable" } else { "rate" },
            run: run.clone(),
            error: None,
            self_error: None,
        });
    }
    // Errors against nape's reference, and against each engine's own finest run.
    let mujoco_finest = rows
        .iter()
        .filter(|r| r.engine == "mujoco" && r.run.samples.is_some())
        .min_by(|a, b| a.run.dt.total_cmp(&b.run.dt))
        .and_then(|r| r.run.samples.clone());
    for row in &mut rows {
        if let Some(s) = &row.run.samples {
            row.error = muscle::node_errors(s, &ref_samples, &scene.free);
            row.self_error = match row.engine {
                "nape" => row.error.map(|e| e.0),
                _ => mujoco_finest
                    .as_ref()
                    .and_then(|f| rms_between(s, f, &scene.free)),
            };
        }
    }
    let ratios = ratios(&rows, spec.duration);
    let pin_error_mm = pin_error(&scene, &ref_samples, &times);
    spinner.set_message("cantilever");
    let bar = progress.add(indicatif::ProgressBar::new(0));
    let beam = cantilever::run(&study.cantilever, &bar)?;
    bar.finish_and_clear();
    spinner.finish_and_clear();
    let outcome = PeersOutcome {
        scene,
        nape_bisection,
        mujoco,
        rows,
        ratios,
        pin_error_mm,
        beam,
        load: (load_before, load_after),
    };
    for f in write_outputs(out, study, &outcome, machine)? {
        eprintln!("nape-study: wrote {}", f.display());
    }
    Ok(outcome)
}

/// Per MuJoCo row with an error: nape's fastest row at equal or lower RMS error.
pub fn ratios(rows: &[PeerRow], duration: f64) -> Vec<Ratio> {
    let mut out = Vec::new();
    for (m, row) in rows.iter().enumerate() {
        let Some((err, _)) = row.error.filter(|_| row.engine == "mujoco") else {
            continue;
        };
        let nape = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.engine == "nape" && r.kind != "reference")
            .filter(|(_, r)| r.error.is_some_and(|(e, _)| e <= err))
            .min_by(|a, b| a.1.run.wall_s.total_cmp(&b.1.run.wall_s))
            .map(|(i, _)| i);
        let wall =
            nape.map(|n| rows[n].wall_ms_per_sim_s(duration) / row.wall_ms_per_sim_s(duration));
        let cpu = nape.and_then(|n| {
            rows[n]
                .cpu_ms_per_sim_s(duration)
                .zip(row.cpu_ms_per_sim_s(duration))
                .map(|(a, b)| a / b)
        });
        out.push(Ratio {
            mujoco: m,
            nape,
            wall,
            cpu,
        });
    }
    out
}

/// Largest distance (mm) of a pinned node of `samples` from where its pin puts it.
fn pin_error(scene: &PeerScene, samples: &Samples, times: &[f64]) -> f64 {
    let mut worst = 0.0f64;
    for (s, &t) in samples.iter().zip(times) {
        let angle = scene.angle(t);
        for &n in &scene.fixed {
            worst = worst.max(dist(s[n], scene.nodes[n]));
        }
        for &n in &scene.swung {
            let p = scene.nodes[n];
            let local = std::array::from_fn(|i| p[i] - scene.pivot[i]);
            let r = muscle::rotate(scene.axis, angle, local);
            worst = worst.max(dist(s[n], std::array::from_fn(|i| scene.pivot[i] + r[i])));
        }
    }
    worst * 1e3
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(String::new, |v| format!("{v:.digits$}"))
}

/// The columns of `peers.csv`, in order.
pub const PEERS_COLUMNS: &[&str] = &[
    "engine",
    "kind",
    "dt",
    "steps",
    "steps_planned",
    "stable",
    "reason",
    "rms_node_mm",
    "max_node_mm",
    "rms_vs_own_finest_mm",
    "wall_ms_per_sim_s",
    "cpu_ms_per_sim_s",
    "max_kinetic_ratio",
];

fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn peers_csv(o: &PeersOutcome, duration: f64) -> String {
    let mut s = PEERS_COLUMNS.join(",");
    s.push('\n');
    for r in &o.rows {
        let _ = writeln!(
            s,
            "{},{},{:.6e},{},{},{},{},{},{},{},{:.3},{},{:.4e}",
            r.engine,
            r.kind,
            r.run.dt,
            r.run.steps,
            r.run.steps_planned,
            r.run.stable,
            csv_text(&r.run.reason),
            opt(r.error.map(|e| e.0), 5),
            opt(r.error.map(|e| e.1), 5),
            opt(r.self_error, 5),
            r.wall_ms_per_sim_s(duration),
            opt(r.cpu_ms_per_sim_s(duration), 3),
            r.run.max_kinetic_ratio,
        );
    }
    s
}

fn bisection_csv(o: &PeersOutcome) -> String {
    let mut s = String::from("engine,dt,stable,steps,steps_planned,max_kinetic_ratio,reason\n");
    let all = o
        .nape_bisection
        .0
        .iter()
        .map(|r| ("nape", r))
        .chain(o.mujoco.bisection.iter().map(|r| ("mujoco", r)));
    for (engine, r) in all {
        let _ = writeln!(
            s,
            "{engine},{:.6e},{},{},{},{:.4e},{}",
            r.dt,
            r.stable,
            r.steps,
            r.steps_planned,
            r.max_kinetic_ratio,
            csv_text(&r.reason)
        );
    }
    s
}

fn beam_csv(rows: &[BeamRow]) -> String {
    let mut s = String::from(
        "setting,integrator,solver,newton_iters,steps,failure,wall_ms_per_step,cpu_ms_per_step,tip_mm\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{:.3},{},{:.4}",
            r.setting,
            r.integrator.name(),
            r.solver.name(),
            r.newton_iterations,
            r.steps,
            csv_text(r.failure.as_deref().unwrap_or("")),
            r.wall_ms_per_step,
            opt(r.cpu_ms_per_step, 3),
            r.tip_mm
        );
    }
    s
}

fn dt_text(dt: Option<f64>) -> String {
    dt.map_or_else(
        || "none (unstable at the smallest step)".into(),
        |d| format!("{d:.4} s (1/{:.0} s)", 1.0 / d),
    )
}

fn summary(study: &PeersStudy, o: &PeersOutcome, machine: &str) -> String {
    let spec = &study.muscle;
    let d = spec.duration;
    let sc = &o.scene;
    let mut s = String::new();
    let _ = writeln!(s, "# Peers: {}\n\n{}\n", study.name, study.description);
    let _ = writeln!(
        s,
        "Machine: {machine}; load average {} before the muscle runs, {} after. MuJoCo {} ({}), {} dofs.\n",
        o.load.0, o.load.1, o.mujoco.version, o.mujoco.settings, o.mujoco.dofs
    );
    let _ = writeln!(
        s,
        "## The muscle\n\n`{}`: {} nodes, {} tetrahedra, {:.4} kg; E = {:.3e} Pa, ν = {}, ρ = {} kg/m³, \
         Rayleigh β = {} s (α = 0 in both engines; the pipeline's α = {} /s is dropped: MuJoCo refuses joint damping on flex vertices). \
         {} nodes fixed (soft constraints to the base), {} swung about {:?} through {} ({:?}) by {:.1}° over {} s (cosine-eased), \
         gravity {:?} m/s²; {} s simulated, errors over the {} free nodes at {} samples (every 1/{} s).\n",
        sc.source.display(),
        sc.nodes.len(),
        sc.tets.len(),
        sc.masses.iter().sum::<f64>(),
        sc.material.youngs_modulus,
        sc.material.poisson_ratio,
        sc.material.density,
        sc.material.rayleigh_beta,
        sc.dropped_alpha,
        sc.fixed.len(),
        sc.swung.len(),
        sc.axis,
        spec.pivot_body,
        sc.pivot,
        spec.angle.to_degrees(),
        spec.rise,
        sc.gravity,
        d,
        sc.free.len(),
        sample_times(spec).len(),
        spec.sample_rate
    );
    let _ = writeln!(
        s,
        "nape pins with zero-length springs of {:.0e} N/m (largest pinned-node miss in the reference {:.4} mm); \
         MuJoCo pins exactly (fixed nodes on a static body; swung nodes on heavy bodies whose position and velocity are prescribed every step).\n",
        spec.pin_stiffness, o.pin_error_mm
    );
    let _ = writeln!(
        s,
        "Largest stable step (bisection in log dt between {} s and {} s, {} bisections; stable: every step succeeds, finite, speed ≤ 100 m/s, kinetic energy ≤ {} × the energy scale): \
         **nape {}**, **MuJoCo {}**.\n",
        spec.bisection.dt_min,
        spec.bisection.dt_max,
        spec.bisection.iterations,
        spec.energy_bound,
        dt_text(o.nape_bisection.1),
        dt_text(o.mujoco.largest_stable_dt)
    );
    s.push_str("| engine | run | dt (s) | RMS error (mm) | max error (mm) | RMS vs own finest (mm) | wall ms / sim s | CPU ms / sim s |\n|---|---|---|---|---|---|---|---|\n");
    for r in &o.rows {
        let err = if r.run.stable {
            (opt(r.error.map(|e| e.0), 4), opt(r.error.map(|e| e.1), 4))
        } else {
            (format!("unstable: {}", r.run.reason), String::new())
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.5} | {} | {} | {} | {:.0} | {} |",
            r.engine,
            r.kind,
            r.run.dt,
            err.0,
            err.1,
            opt(r.self_error, 4),
            r.wall_ms_per_sim_s(d),
            opt(r.cpu_ms_per_sim_s(d), 0)
        );
    }
    s.push_str("\n## nape against MuJoCo at equal or lower error\n\n");
    s.push_str("Per MuJoCo run: nape's fastest run whose RMS error (against nape's reference) is at most MuJoCo's.\n\n");
    s.push_str("| MuJoCo dt (s) | MuJoCo RMS (mm) | nape dt (s) | nape RMS (mm) | ratio nape / MuJoCo, wall | ratio, CPU |\n|---|---|---|---|---|---|\n");
    for q in &o.ratios {
        let m = &o.rows[q.mujoco];
        let n = q.nape.map(|i| &o.rows[i]);
        let _ = writeln!(
            s,
            "| {:.5} | {} | {} | {} | {} | {} |",
            m.run.dt,
            opt(m.error.map(|e| e.0), 4),
            n.map_or_else(|| "none as accurate".into(), |n| format!("{:.5}", n.run.dt)),
            opt(n.and_then(|n| n.error.map(|e| e.0)), 4),
            opt(q.wall, 4),
            opt(q.cpu, 4)
        );
    }
    if let Some(q) = o.ratios.first() {
        let _ = writeln!(
            s,
            "\n**Ratio at MuJoCo's {} run: nape / MuJoCo = {} (wall), {} (CPU).**",
            o.rows[q.mujoco].kind,
            opt(q.wall, 4),
            opt(q.cpu, 4)
        );
    }
    let b = &study.cantilever;
    let _ = writeln!(
        s,
        "\n## Cantilever\n\n{} × {} × {} nodes, cubes of {} m, E = {:.2e} Pa, ν = {}, ρ = {} kg/m³, Rayleigh α = {}, β = {}; \
         the y = 0 end held by springs of {:.0e} N/m; gravity −z; {} steps at 1/{} s.\n",
        b.nodes[0],
        b.nodes[1],
        b.nodes[2],
        b.cell,
        b.material.youngs_modulus,
        b.material.poisson_ratio,
        b.material.density,
        b.material.rayleigh_alpha,
        b.material.rayleigh_beta,
        b.pin_stiffness,
        b.steps,
        b.rate
    );
    s.push_str("| setting | steps | wall ms / step | CPU ms / step | tip (mm) | failure |\n|---|---|---|---|---|---|\n");
    for r in &o.beam {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {} | {:.3} | {} |",
            r.setting,
            r.steps,
            r.wall_ms_per_step,
            opt(r.cpu_ms_per_step, 2),
            r.tip_mm,
            r.failure.as_deref().unwrap_or("")
        );
    }
    let _ = writeln!(s, "\nMuJoCo command: `{}`", o.mujoco.command);
    s
}

fn write_outputs(
    out: &Path,
    study: &PeersStudy,
    o: &PeersOutcome,
    machine: &str,
) -> Result<Vec<PathBuf>, StudyError> {
    let d = study.muscle.duration;
    let files = [
        ("peers.csv", peers_csv(o, d)),
        ("peers_bisection.csv", bisection_csv(o)),
        ("cantilever.csv", beam_csv(&o.beam)),
        ("peers.md", summary(study, o, machine)),
    ];
    let mut written = Vec::new();
    for (name, text) in files {
        let p = out.join(name);
        write_atomically(&p, text.as_bytes())?;
        written.push(p);
    }
    Ok(written)
}
