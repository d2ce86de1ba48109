//! The muscle both engines step: a tetrahedral mesh of the pipeline's volume stage, its
//! soft-constraint nodes pinned (to the world where the bone is the static base, else to a
//! body that swings about an axis through a pivot), gravity; and nape's runs of it.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use nape_bake::params::MaterialRecord;
use nape_format::{
    Anchor, Body, ElementKind, FeBody, Joint, JointKind, JointTrack, Material, Model, Motion, Pose,
    Scene, SpringKind,
};
use nape_runtime::{Options, World};
use serde::Deserialize;

use crate::StudyError;
use crate::measure::Clocks;
use crate::peers::config::Muscle;

/// Keys of the swing's angle track (both engines interpolate them linearly).
const TRACK_KEYS: usize = 101;

/// The muscle scene, in SI units, as both engines get it.
#[derive(Clone, Debug)]
pub struct PeerScene {
    /// The VTU file the mesh came from.
    pub source: PathBuf,
    /// Rest node positions, m.
    pub nodes: Vec<[f64; 3]>,
    /// Tetrahedra (VTK order).
    pub tets: Vec<[u32; 4]>,
    /// Lumped node masses (a quarter of each tetrahedron's mass per node), kg.
    pub masses: Vec<f64>,
    /// The material (Rayleigh α set to 0: see docs/study.md "Peers").
    pub material: Material,
    /// Rayleigh α of the pipeline's material, 1/s (not used by either engine).
    pub dropped_alpha: f64,
    /// Nodes held in place (soft constraints to the static base).
    pub fixed: Vec<usize>,
    /// Nodes carried by the swing (soft constraints to any other bone).
    pub swung: Vec<usize>,
    /// Nodes neither engine pins: the ones the errors are measured on.
    pub free: Vec<usize>,
    /// The swing's pivot, m.
    pub pivot: [f64; 3],
    /// The swing's unit axis.
    pub axis: [f64; 3],
    /// Angle track: key times, s.
    pub track_times: Vec<f64>,
    /// Angle track: key angles, rad.
    pub track_angles: Vec<f64>,
    /// Gravity, m/s².
    pub gravity: [f64; 3],
}

#[derive(Deserialize)]
struct ConstraintsFile {
    frames: Vec<Frame>,
    constraints: Vec<Constraint>,
}

#[derive(Deserialize)]
struct Frame {
    body: String,
    origin: [f64; 3],
}

#[derive(Deserialize)]
struct Constraint {
    muscle: String,
    node: usize,
    bone: String,
}

#[derive(Deserialize)]
struct BakeReport {
    params: BakeParamsRecord,
}

#[derive(Deserialize)]
struct BakeParamsRecord {
    muscle: MaterialRecord,
    #[serde(default)]
    muscles: std::collections::BTreeMap<String, MaterialRecord>,
}

fn read(path: &Path) -> Result<Vec<u8>, StudyError> {
    std::fs::read(path).map_err(|e| StudyError::Output {
        path: path.to_path_buf(),
        message: format!("cannot read: {e}"),
    })
}

fn bad(path: &Path, message: impl Into<String>) -> StudyError {
    StudyError::Output {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, StudyError> {
    serde_json::from_slice(&read(path)?).map_err(|e| bad(path, e.to_string()))
}

fn tet_volume(p: [[f64; 3]; 4]) -> f64 {
    let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let (u, v, w) = (d(p[1], p[0]), d(p[2], p[0]), d(p[3], p[0]));
    (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0]))
        / 6.0
}

/// Rotates `v` about the unit `axis` by `angle` (Rodrigues).
pub fn rotate(axis: [f64; 3], angle: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    let dot = axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2];
    let cross = [
        axis[1] * v[2] - axis[2] * v[1],
        axis[2] * v[0] - axis[0] * v[2],
        axis[0] * v[1] - axis[1] * v[0],
    ];
    std::array::from_fn(|i| v[i] * c + cross[i] * s + axis[i] * dot * (1.0 - c))
}

impl PeerScene {
    /// Reads the muscle from a pipeline run's artifacts: `volume/<muscle>.vtu` (tetrahedra
    /// only), `bind/constraints.json` (which nodes are held, by which bone; the pivot bone's
    /// frame origin) and `bake/report.json` (the muscle's material).
    pub fn load(artifacts: &Path, spec: &Muscle) -> Result<PeerScene, StudyError> {
        let source = artifacts.join("volume").join(format!("{}.vtu", spec.name));
        let (mesh, _) =
            nape_volume::vtu::read_vtu(&read(&source)?).map_err(|e| bad(&source, e.to_string()))?;
        let nodes: Vec<[f64; 3]> = mesh.nodes.iter().map(|p| [p.x, p.y, p.z]).collect();
        let mut tets = Vec::with_capacity(mesh.cells.len());
        for (i, cell) in mesh.cells.iter().enumerate() {
            if cell.kind != nape_volume::CellKind::Tet4 {
                return Err(bad(
                    &source,
                    format!(
                        "cell {i} is not a tetrahedron: MuJoCo's 3-D flex takes tetrahedra only"
                    ),
                ));
            }
            tets.push([cell.nodes[0], cell.nodes[1], cell.nodes[2], cell.nodes[3]]);
        }
        let report_path = artifacts.join("bake").join("report.json");
        let report: BakeReport = json(&report_path)?;
        let m = report
            .params
            .muscles
            .get(&spec.name)
            .copied()
            .unwrap_or(report.params.muscle);
        let material = Material {
            rayleigh_alpha: 0.0,
            ..m.into()
        };
        let mut masses = vec![0.0; nodes.len()];
        for (i, t) in tets.iter().enumerate() {
            let v = tet_volume(t.map(|n| nodes[n as usize]));
            if !(v.is_finite() && v.abs() > 0.0) {
                return Err(bad(&source, format!("tetrahedron {i} has no volume")));
            }
            for &n in t {
                masses[n as usize] += material.density * v.abs() / 4.0;
            }
        }
        if let Some(n) = masses.iter().position(|&m| m <= 0.0) {
            return Err(bad(&source, format!("node {n} belongs to no tetrahedron")));
        }
        let cpath = artifacts.join("bind").join("constraints.json");
        let constraints: ConstraintsFile = json(&cpath)?;
        let pivot = constraints
            .frames
            .iter()
            .find(|f| f.body == spec.pivot_body)
            .ok_or_else(|| {
                bad(
                    &cpath,
                    format!("no frame of the pivot body {}", spec.pivot_body),
                )
            })?
            .origin;
        let (mut fixed, mut swung) = (Vec::new(), Vec::new());
        for c in constraints
            .constraints
            .iter()
            .filter(|c| c.muscle == spec.name)
        {
            if c.node >= nodes.len() {
                return Err(bad(
                    &cpath,
                    format!("{}: node {} is past the mesh", c.muscle, c.node),
                ));
            }
            if c.bone == "base" {
                fixed.push(c.node);
            } else {
                swung.push(c.node);
            }
        }
        fixed.sort_unstable();
        fixed.dedup();
        swung.sort_unstable();
        swung.dedup();
        swung.retain(|n| fixed.binary_search(n).is_err());
        if fixed.is_empty() && swung.is_empty() {
            return Err(bad(
                &cpath,
                format!("no soft constraint holds {}", spec.name),
            ));
        }
        let free = (0..nodes.len())
            .filter(|n| fixed.binary_search(n).is_err() && swung.binary_search(n).is_err())
            .collect();
        let track_times: Vec<f64> = (0..TRACK_KEYS)
            .map(|k| spec.rise * k as f64 / (TRACK_KEYS - 1) as f64)
            .collect();
        let track_angles = track_times
            .iter()
            .map(|&t| spec.angle * 0.5 * (1.0 - (PI * t / spec.rise).cos()))
            .collect();
        Ok(PeerScene {
            source,
            nodes,
            tets,
            masses,
            material,
            dropped_alpha: m.rayleigh_alpha_per_s,
            fixed,
            swung,
            free,
            pivot,
            axis: spec.axis,
            track_times,
            track_angles,
            gravity: [0.0, 0.0, -9.81],
        })
    }

    /// The swing's angle at `t` (the track's keys interpolated linearly, held after the last).
    pub fn angle(&self, t: f64) -> f64 {
        let (ts, a) = (&self.track_times, &self.track_angles);
        let k = ts.partition_point(|&x| x <= t);
        if k == 0 {
            a[0]
        } else if k >= ts.len() {
            a[a.len() - 1]
        } else {
            let w = (t - ts[k - 1]) / (ts[k] - ts[k - 1]);
            a[k - 1] + w * (a[k] - a[k - 1])
        }
    }

    /// The energy scale of the stability bound: the muscle's mass at 1 m/s and lifted 0.1 m.
    pub fn energy_scale(&self) -> f64 {
        self.masses.iter().sum::<f64>() * (0.5 + 0.981)
    }

    /// The nape model: a static base, a kinematic swing on a revolute joint at the pivot
    /// driven by the angle track, the muscle as one FE body, and a zero-length constraint
    /// spring of stiffness `pin_stiffness` from each pinned node to its target.
    pub fn nape_model(&self, pin_stiffness: f64, duration: f64) -> Model {
        let body = |name: &str, motion, translation| Body {
            name: name.into(),
            role: name.into(),
            motion,
            mass: 1.0,
            com: [0.0; 3],
            inertia: [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
            rest_pose: Pose {
                translation,
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            surface_vertices: Vec::new(),
            surface_triangles: Vec::new(),
        };
        let mut model = Model::default();
        model.bodies.push(body("base", Motion::Static, [0.0; 3]));
        model
            .bodies
            .push(body("swing", Motion::Kinematic, self.pivot));
        model.joints.push(Joint {
            name: "swing".into(),
            kind: JointKind::Revolute { axis: self.axis },
            parent: 0,
            child: 1,
            parent_frame: Pose {
                translation: self.pivot,
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            child_frame: Pose::IDENTITY,
            limits: [[-PI, PI], [0.0, 0.0], [0.0, 0.0]],
        });
        model.fe_bodies.push(FeBody {
            name: "muscle".into(),
            nodes: self.nodes.clone(),
            node_masses: self.masses.clone(),
            element_kinds: vec![ElementKind::Tet4; self.tets.len()],
            connectivity: self.tets.iter().flatten().copied().collect(),
            rest_volumes: self
                .tets
                .iter()
                .map(|t| tet_volume(t.map(|n| self.nodes[n as usize])).abs())
                .collect(),
            material: self.material,
        });
        let mut pin = |node: usize, target: Anchor| {
            let a = model.anchors.len() as u32;
            model.anchors.push(Anchor::FeNode {
                fe_body: 0,
                node: node as u32,
            });
            model.anchors.push(target);
            model
                .springs
                .push(SpringKind::Constraint, [a, a + 1], pin_stiffness, 0.0, 0.0);
        };
        for &n in &self.fixed {
            pin(
                n,
                Anchor::World {
                    point: self.nodes[n],
                },
            );
        }
        for &n in &self.swung {
            let p = self.nodes[n];
            let local = std::array::from_fn(|i| p[i] - self.pivot[i]);
            pin(
                n,
                Anchor::Rigid {
                    body: 1,
                    point: local,
                },
            );
        }
        let z = self.nodes.iter().map(|p| p[2]);
        let roi = [
            z.clone().fold(f64::INFINITY, f64::min) - 1.0,
            z.fold(f64::NEG_INFINITY, f64::max) + 1.0,
        ];
        model.scene = Some(Scene {
            name: "peer-swing".into(),
            duration,
            gravity: self.gravity,
            roi_z: roi,
            joint_tracks: vec![JointTrack {
                joint: 0,
                times: self.track_times.clone(),
                values: self.track_angles.iter().map(|&a| [a, 0.0, 0.0]).collect(),
            }],
            activation_tracks: Vec::new(),
        });
        model
    }
}

/// Node positions at the sample times: `[sample][node]`, m.
pub type Samples = Vec<Vec<[f64; 3]>>;

/// One run of either engine.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// Time step, s.
    pub dt: f64,
    /// Every step succeeded, finite, below the speed and energy bounds.
    pub stable: bool,
    /// Why not.
    pub reason: String,
    /// Steps completed and planned.
    pub steps: usize,
    /// Steps planned.
    pub steps_planned: usize,
    /// Wall seconds of stepping.
    pub wall_s: f64,
    /// On-CPU seconds of stepping.
    pub cpu_s: Option<f64>,
    /// Largest kinetic energy over the energy scale.
    pub max_kinetic_ratio: f64,
    /// Positions at the sample times (recorded, stable runs).
    pub samples: Option<Samples>,
}

/// Appends the linearly interpolated states at every sample time in `(t0, t1]`.
pub fn interpolate_samples(
    times: &[f64],
    next: &mut usize,
    (t0, x0): (f64, &[[f64; 3]]),
    (t1, x1): (f64, &[[f64; 3]]),
    out: &mut Samples,
) {
    while *next < times.len() && times[*next] <= t1 + 1e-12 {
        let w = (times[*next] - t0) / (t1 - t0);
        out.push(
            x0.iter()
                .zip(x1)
                .map(|(a, b)| std::array::from_fn(|i| a[i] + w * (b[i] - a[i])))
                .collect(),
        );
        *next += 1;
    }
}

/// Steps nape's model of the scene for `duration` at `dt` with `options`; records the node
/// positions at `sample_times` when `record`.
#[allow(clippy::too_many_arguments)]
pub fn run_nape(
    scene: &PeerScene,
    model: &Model,
    options: Options,
    dt: f64,
    duration: f64,
    sample_times: &[f64],
    energy_bound: f64,
    record: bool,
) -> Result<RunOutcome, StudyError> {
    let mut world = World::new(model, options).map_err(|source| StudyError::Runtime {
        what: format!("the peer muscle from {}", scene.source.display()),
        source,
    })?;
    // Enough steps to reach the duration, also for a dt that does not divide it.
    let steps = ((duration / dt - 1e-9).ceil() as usize).max(1);
    let scale = scene.energy_scale();
    let mut samples = Vec::new();
    let mut next = 0;
    let mut prev: Vec<[f64; 3]> = scene.nodes.clone();
    let mut prev_t = 0.0;
    let (mut wall_s, mut cpu_s) = (0.0, Some(0.0));
    let mut max_ratio: f64 = 0.0;
    let mut reason = String::new();
    let mut done = 0;
    for k in 1..=steps {
        let clocks = Clocks::start();
        let result = world.step(dt);
        let (w, c) = clocks.elapsed();
        wall_s += w;
        cpu_s = cpu_s.zip(c).map(|(a, b)| a + b);
        if let Err(e) = result {
            reason = format!("step {k}: {e}");
            break;
        }
        let x: Vec<[f64; 3]> = world.fe_nodes(0).iter().map(|p| [p.x, p.y, p.z]).collect();
        let v = &world.particle_velocities()[..x.len()];
        if x.iter().flatten().any(|c| !c.is_finite()) || v.iter().any(|v| !v.norm().is_finite()) {
            reason = format!("step {k}: non-finite state");
            break;
        }
        let kinetic: f64 = scene
            .free
            .iter()
            .map(|&n| 0.5 * scene.masses[n] * v[n].norm_squared())
            .sum();
        max_ratio = max_ratio.max(kinetic / scale);
        if max_ratio > energy_bound {
            reason =
                format!("step {k}: kinetic energy {max_ratio:.3} energy scales, above the bound");
            break;
        }
        done = k;
        let t = k as f64 * dt;
        if record {
            interpolate_samples(
                sample_times,
                &mut next,
                (prev_t, &prev),
                (t, &x),
                &mut samples,
            );
        }
        prev = x;
        prev_t = t;
    }
    let stable = reason.is_empty();
    Ok(RunOutcome {
        dt,
        stable,
        reason,
        steps: done,
        steps_planned: steps,
        wall_s,
        cpu_s,
        max_kinetic_ratio: max_ratio,
        samples: (record && stable).then_some(samples),
    })
}

/// RMS and largest distance (mm) of the `nodes` of `run` from `reference`, over every sample.
pub fn node_errors(run: &Samples, reference: &Samples, nodes: &[usize]) -> Option<(f64, f64)> {
    if run.len() != reference.len() || run.is_empty() || nodes.is_empty() {
        return None;
    }
    let (mut sum, mut max, mut count) = (0.0, 0.0f64, 0usize);
    for (a, b) in run.iter().zip(reference) {
        for &n in nodes {
            let d2: f64 = (0..3).map(|i| (a[n][i] - b[n][i]).powi(2)).sum();
            sum += d2;
            max = max.max(d2.sqrt());
            count += 1;
        }
    }
    Some(((sum / count as f64).sqrt() * 1e3, max * 1e3))
}
