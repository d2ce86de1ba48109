//! The MuJoCo side: the job file for `scripts/peers/mujoco_flex.py`, the run of the script,
//! and its results (the bisection trials, the timed runs and their sampled node positions).

use std::path::Path;
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::StudyError;
use crate::peers::config::Muscle;
use crate::peers::muscle::{PeerScene, RunOutcome, Samples};

#[derive(Serialize)]
struct Job<'a> {
    nodes: &'a [[f64; 3]],
    masses: &'a [f64],
    tets: &'a [[u32; 4]],
    material: JobMaterial,
    gravity: [f64; 3],
    fixed: &'a [usize],
    swung: &'a [usize],
    pivot: [f64; 3],
    axis: [f64; 3],
    track_times: &'a [f64],
    track_angles: &'a [f64],
    duration: f64,
    sample_times: &'a [f64],
    energy_bound: f64,
    max_speed: f64,
    bisection: JobBisection,
    timed_dts: Vec<f64>,
}

#[derive(Serialize)]
struct JobMaterial {
    youngs_modulus: f64,
    poisson_ratio: f64,
    density: f64,
    rayleigh_alpha: f64,
    rayleigh_beta: f64,
}

#[derive(Serialize)]
struct JobBisection {
    dt_stable: f64,
    dt_max: f64,
    iterations: usize,
}

#[derive(Deserialize)]
struct ResultFile {
    version: String,
    integrator: String,
    solver: String,
    dofs: usize,
    bisection: Vec<ScriptRun>,
    timed: Vec<ScriptRun>,
    largest_stable_dt: Option<f64>,
}

#[derive(Deserialize)]
struct ScriptRun {
    dt: f64,
    stable: bool,
    reason: String,
    steps: usize,
    steps_planned: usize,
    wall_s: f64,
    cpu_s: f64,
    max_kinetic_ratio: f64,
    #[serde(default)]
    samples: Option<String>,
}

/// What the MuJoCo script measured.
#[derive(Clone, Debug)]
pub struct MujocoResults {
    /// MuJoCo's version.
    pub version: String,
    /// Its integrator and solver.
    pub settings: String,
    /// Degrees of freedom of the MuJoCo model.
    pub dofs: usize,
    /// The bisection's trials, in order.
    pub bisection: Vec<RunOutcome>,
    /// The largest stable step found (`None`: even the smallest was unstable).
    pub largest_stable_dt: Option<f64>,
    /// The timed runs (the largest stable step first, then the study's rates).
    pub timed: Vec<RunOutcome>,
    /// The command that ran.
    pub command: String,
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn outcome(r: ScriptRun, samples: Option<Samples>) -> RunOutcome {
    RunOutcome {
        dt: r.dt,
        stable: r.stable,
        reason: r.reason,
        steps: r.steps,
        steps_planned: r.steps_planned,
        wall_s: r.wall_s,
        cpu_s: Some(r.cpu_s),
        max_kinetic_ratio: r.max_kinetic_ratio,
        samples,
    }
}

fn read_samples(path: &Path, count: usize, nodes: usize) -> Result<Samples, StudyError> {
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    if bytes.len() != count * nodes * 24 {
        return Err(io(
            path,
            format!(
                "{} bytes, expected {count} samples of {nodes} nodes",
                bytes.len()
            ),
        ));
    }
    let values: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect();
    Ok(values
        .chunks_exact(nodes * 3)
        .map(|s| s.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
        .collect())
}

/// Writes the job into `dir`, runs the script with the study's Python and reads its results.
pub fn run(
    scene: &PeerScene,
    spec: &Muscle,
    sample_times: &[f64],
    dir: &Path,
) -> Result<MujocoResults, StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let job = Job {
        nodes: &scene.nodes,
        masses: &scene.masses,
        tets: &scene.tets,
        material: JobMaterial {
            youngs_modulus: scene.material.youngs_modulus,
            poisson_ratio: scene.material.poisson_ratio,
            density: scene.material.density,
            rayleigh_alpha: scene.material.rayleigh_alpha,
            rayleigh_beta: scene.material.rayleigh_beta,
        },
        gravity: scene.gravity,
        fixed: &scene.fixed,
        swung: &scene.swung,
        pivot: scene.pivot,
        axis: scene.axis,
        track_times: &scene.track_times,
        track_angles: &scene.track_angles,
        duration: spec.duration,
        sample_times,
        energy_bound: spec.energy_bound,
        max_speed: nape_runtime::Options::default().max_speed,
        bisection: JobBisection {
            dt_stable: spec.bisection.dt_min,
            dt_max: spec.bisection.dt_max,
            iterations: spec.bisection.iterations,
        },
        timed_dts: spec
            .mujoco_rates
            .iter()
            .map(|&r| 1.0 / f64::from(r))
            .collect(),
    };
    let job_path = dir.join("job.json");
    let text = serde_json::to_vec(&job).map_err(|e| io(&job_path, e))?;
    crate::output::write_atomically(&job_path, &text)?;
    let result_path = dir.join("result.json");
    if result_path.exists() {
        std::fs::remove_file(&result_path).map_err(|e| io(&result_path, e))?;
    }
    if !spec.python.is_file() {
        return Err(io(
            &spec.python,
            "no Python interpreter here: run scripts/install-deps.sh (it installs MuJoCo into .venv) or set NAPE_PYTHON",
        ));
    }
    // Absolute paths: the script runs in `dir`, where MuJoCo writes its MUJOCO_LOG.TXT.
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (python, script, job_path, dir) = (
        abs(&spec.python),
        abs(&spec.script),
        abs(&job_path),
        abs(dir),
    );
    let command = format!(
        "{} {} {} {}",
        python.display(),
        script.display(),
        job_path.display(),
        dir.display()
    );
    let output = Command::new(&python)
        .arg(&script)
        .arg(&job_path)
        .arg(&dir)
        .current_dir(&dir)
        .output()
        .map_err(|e| io(&python, format!("cannot start: {e}")))?;
    if !output.status.success() {
        return Err(io(
            &script,
            format!(
                "exited with {}: {}",
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            ),
        ));
    }
    let result: ResultFile =
        serde_json::from_slice(&std::fs::read(&result_path).map_err(|e| io(&result_path, e))?)
            .map_err(|e| io(&result_path, e))?;
    let n = scene.nodes.len();
    let mut timed = Vec::new();
    for r in result.timed {
        let samples = match &r.samples {
            Some(name) if r.stable => Some(read_samples(&dir.join(name), sample_times.len(), n)?),
            _ => None,
        };
        timed.push(outcome(r, samples));
    }
    Ok(MujocoResults {
        version: result.version,
        settings: format!("integrator {}, solver {}", result.integrator, result.solver),
        dofs: result.dofs,
        bisection: result
            .bisection
            .into_iter()
            .map(|r| outcome(r, None))
            .collect(),
        largest_stable_dt: result.largest_stable_dt,
        timed,
        command,
    })
}
