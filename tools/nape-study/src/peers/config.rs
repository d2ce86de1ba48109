//! A peers study file (`pipelines/studies/peers-*.toml`, docs/study.md "Peers"): a study file
//! with a `[peers]` table instead of `[error]` and `[stability]`. Unknown fields are errors
//! that name the file; relative paths are relative to the study file's directory.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::StudyError;
use crate::config::ReferenceSection;

/// A peers study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PeersFile {
    study: StudySection,
    peers: PeersSection,
    cantilever: CantileverSection,
    #[serde(default)]
    quick: QuickSection,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudySection {
    name: String,
    #[serde(default)]
    description: String,
    pipeline: PathBuf,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PeersSection {
    muscle: String,
    pivot_body: String,
    axis: [f64; 3],
    angle_deg: f64,
    rise: f64,
    duration: f64,
    sample_rate: u32,
    nape_rates: Vec<u32>,
    mujoco_rates: Vec<u32>,
    pin_stiffness: f64,
    #[serde(default = "default_energy_bound")]
    energy_bound: f64,
    bisection: Bisection,
    #[serde(default)]
    reference: ReferenceSection,
    python: PathBuf,
    script: PathBuf,
}

fn default_energy_bound() -> f64 {
    10.0
}

/// `[peers.bisection]`: the search for the largest stable time step.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bisection {
    /// A step assumed stable (the lower end), s.
    pub dt_min: f64,
    /// The largest step tried (the upper end), s.
    pub dt_max: f64,
    /// Bisections (in log dt) between the two.
    pub iterations: usize,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CantileverSection {
    nodes: [usize; 3],
    cell: f64,
    youngs_modulus: f64,
    poisson_ratio: f64,
    density: f64,
    rayleigh_alpha: f64,
    rayleigh_beta: f64,
    pin_stiffness: f64,
    rate: u32,
    steps: usize,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct QuickSection {
    duration: Option<f64>,
    nape_rates: Option<Vec<u32>>,
    mujoco_rates: Option<Vec<u32>>,
    bisection_iterations: Option<usize>,
    reference_divisor: Option<u32>,
    cantilever_steps: Option<usize>,
}

/// The muscle comparison of a peers study, ready to run.
#[derive(Debug, Clone)]
pub struct Muscle {
    /// The FE body compared (`<OUT>/volume/<muscle>.vtu`).
    pub name: String,
    /// The bone whose frame origin is the pivot of the swing.
    pub pivot_body: String,
    /// The swing's axis, world frame (unit).
    pub axis: [f64; 3],
    /// The swing's angle at the end of the rise, rad.
    pub angle: f64,
    /// Time over which the angle rises (cosine-eased from 0), s.
    pub rise: f64,
    /// Simulated time per run, s.
    pub duration: f64,
    /// Samples per second of the error measure.
    pub sample_rate: u32,
    /// nape's timed steps per second.
    pub nape_rates: Vec<u32>,
    /// MuJoCo's timed steps per second.
    pub mujoco_rates: Vec<u32>,
    /// Stiffness of nape's pinning springs, N/m.
    pub pin_stiffness: f64,
    /// Kinetic energy over the energy scale above which a run is unstable.
    pub energy_bound: f64,
    /// The stable-step search.
    pub bisection: Bisection,
    /// nape's reference run.
    pub reference: ReferenceSection,
    /// The Python interpreter with MuJoCo (`NAPE_PYTHON` replaces it).
    pub python: PathBuf,
    /// `scripts/peers/mujoco_flex.py`.
    pub script: PathBuf,
}

/// The cantilever of a peers study.
#[derive(Debug, Clone, Copy)]
pub struct Cantilever {
    /// Nodes along x, y (the beam's axis) and z.
    pub nodes: [usize; 3],
    /// Edge of the cubic cells, m.
    pub cell: f64,
    /// The beam's material.
    pub material: nape_format::Material,
    /// Stiffness of the springs that hold the fixed end, N/m.
    pub pin_stiffness: f64,
    /// Steps per second.
    pub rate: u32,
    /// Steps timed per setting.
    pub steps: usize,
}

/// A peers study ready to run.
#[derive(Debug, Clone)]
pub struct PeersStudy {
    /// The study file.
    pub path: PathBuf,
    /// Its name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// The pipeline file.
    pub pipeline: PathBuf,
    /// The MuJoCo comparison.
    pub muscle: Muscle,
    /// The SOFA-style cantilever.
    pub cantilever: Cantilever,
}

/// Whether the TOML file at `path` is a peers study (it has a `[peers]` table). Unreadable or
/// malformed files are `false`: the regular loader then reports them.
pub fn is_peers_study(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("peers"))
}

impl PeersStudy {
    /// Reads and checks a peers study file, applying `[quick]` when `quick`.
    pub fn load(path: &Path, quick: bool) -> Result<PeersStudy, StudyError> {
        let bad = |message: String| StudyError::Study {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let mut file: PeersFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        if quick {
            let q = file.quick.clone();
            let p = &mut file.peers;
            p.duration = q.duration.unwrap_or(p.duration);
            p.nape_rates = q.nape_rates.unwrap_or(std::mem::take(&mut p.nape_rates));
            p.mujoco_rates = q
                .mujoco_rates
                .unwrap_or(std::mem::take(&mut p.mujoco_rates));
            p.bisection.iterations = q.bisection_iterations.unwrap_or(p.bisection.iterations);
            p.reference.divisor = q.reference_divisor.unwrap_or(p.reference.divisor);
            file.cantilever.steps = q.cantilever_steps.unwrap_or(file.cantilever.steps);
        }
        let p = file.peers;
        let c = file.cantilever;
        let positive = [
            ("peers.angle_deg", p.angle_deg),
            ("peers.rise", p.rise),
            ("peers.duration", p.duration),
            ("peers.pin_stiffness", p.pin_stiffness),
            ("peers.energy_bound", p.energy_bound),
            ("peers.bisection.dt_min", p.bisection.dt_min),
            (
                "peers.reference.newton_tolerance",
                p.reference.newton_tolerance,
            ),
            ("cantilever.cell", c.cell),
            ("cantilever.youngs_modulus", c.youngs_modulus),
            ("cantilever.density", c.density),
            ("cantilever.pin_stiffness", c.pin_stiffness),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("{field} must be a positive number, not {v}")));
            }
        }
        if p.bisection.dt_max <= p.bisection.dt_min {
            return Err(bad("peers.bisection.dt_max must exceed dt_min".into()));
        }
        let norm = p.axis.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(bad("peers.axis must be a non-zero vector".into()));
        }
        if p.nape_rates.is_empty() || p.mujoco_rates.is_empty() {
            return Err(bad(
                "peers.nape_rates and peers.mujoco_rates must not be empty".into(),
            ));
        }
        let rates = p.nape_rates.iter().chain(&p.mujoco_rates);
        if p.sample_rate == 0 || p.reference.divisor == 0 || rates.clone().any(|&r| r == 0) {
            return Err(bad(
                "rates, sample_rate and reference.divisor must be positive".into(),
            ));
        }
        if !(0.0..0.5).contains(&c.poisson_ratio) || c.rate == 0 || c.steps == 0 {
            return Err(bad(
                "cantilever: poisson_ratio must be in [0, 0.5), rate and steps positive".into(),
            ));
        }
        if c.nodes.iter().any(|&n| n < 2) {
            return Err(bad(
                "cantilever.nodes must be at least 2 along each axis".into()
            ));
        }
        let mut nape_rates = p.nape_rates;
        nape_rates.sort_unstable();
        nape_rates.dedup();
        let mut mujoco_rates = p.mujoco_rates;
        mujoco_rates.sort_unstable();
        mujoco_rates.dedup();
        Ok(PeersStudy {
            path: path.to_path_buf(),
            name: file.study.name,
            description: file.study.description,
            pipeline: base.join(file.study.pipeline),
            muscle: Muscle {
                name: p.muscle,
                pivot_body: p.pivot_body,
                axis: p.axis.map(|a| a / norm),
                angle: p.angle_deg.to_radians(),
                rise: p.rise,
                duration: p.duration,
                sample_rate: p.sample_rate,
                nape_rates,
                mujoco_rates,
                pin_stiffness: p.pin_stiffness,
                energy_bound: p.energy_bound,
                bisection: p.bisection,
                reference: p.reference,
                python: std::env::var_os("NAPE_PYTHON")
                    .map_or_else(|| base.join(&p.python), PathBuf::from),
                script: base.join(p.script),
            },
            cantilever: Cantilever {
                nodes: c.nodes,
                cell: c.cell,
                material: nape_format::Material {
                    youngs_modulus: c.youngs_modulus,
                    poisson_ratio: c.poisson_ratio,
                    density: c.density,
                    rayleigh_alpha: c.rayleigh_alpha,
                    rayleigh_beta: c.rayleigh_beta,
                },
                pin_stiffness: c.pin_stiffness,
                rate: c.rate,
                steps: c.steps,
            },
        })
    }
}
