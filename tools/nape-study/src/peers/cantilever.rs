//! The cantilever of SOFA's benchmarks in nape: a grid of hexahedra (8 × 26 × 8 nodes by
//! default), its nodes at y = 0 held by stiff zero-length springs to the world, under gravity
//! along −z; ms per step for each integrator, solver and Newton setting.

use nape_fixtures::lattice::{lattice_hexes, lattice_index, lattice_nodes};
use nape_format::{Anchor, ElementKind, FeBody, Model, Scene, SpringKind};
use nape_runtime::{Options, World};

use crate::StudyError;
use crate::config::{IntegratorChoice, SolverChoice};
use crate::measure::Clocks;
use crate::peers::config::Cantilever;

/// One setting's timing on the cantilever.
#[derive(Clone, Debug)]
pub struct BeamRow {
    /// `be-direct-n0` and so on.
    pub setting: String,
    /// The integrator.
    pub integrator: IntegratorChoice,
    /// The linear solver.
    pub solver: SolverChoice,
    /// Newton iterations after the first solve.
    pub newton_iterations: usize,
    /// Steps completed.
    pub steps: usize,
    /// The runtime's error, if a step failed.
    pub failure: Option<String>,
    /// Wall ms per step (mean).
    pub wall_ms_per_step: f64,
    /// On-CPU ms per step (mean).
    pub cpu_ms_per_step: Option<f64>,
    /// Mean downward displacement of the free end's nodes after the last step, mm.
    pub tip_mm: f64,
}

/// The beam's model, and the indices of its free-end nodes.
pub fn model(beam: &Cantilever) -> (Model, Vec<usize>) {
    let [nx, ny, nz] = beam.nodes;
    let h = beam.cell;
    let lattice = [nx - 1, ny - 1, nz - 1];
    let id = lattice_index(lattice);
    let nodes: Vec<[f64; 3]> = lattice_nodes(lattice)
        .map(|[i, j, k]| [i as f64 * h, j as f64 * h, k as f64 * h])
        .collect();
    let mut connectivity = Vec::new();
    let mut masses = vec![0.0; nodes.len()];
    let volume = h * h * h;
    for (_, hex) in lattice_hexes(lattice) {
        for n in hex {
            masses[n] += beam.material.density * volume / 8.0;
            connectivity.push(n as u32);
        }
    }
    let cells = (nx - 1) * (ny - 1) * (nz - 1);
    let mut model = Model::default();
    model.fe_bodies.push(FeBody {
        name: "beam".into(),
        nodes: nodes.clone(),
        node_masses: masses,
        element_kinds: vec![ElementKind::Hex8; cells],
        connectivity,
        rest_volumes: vec![volume; cells],
        material: beam.material,
    });
    for k in 0..nz {
        for i in 0..nx {
            let n = id(i, 0, k);
            let a = model.anchors.len() as u32;
            model.anchors.push(Anchor::FeNode {
                fe_body: 0,
                node: n as u32,
            });
            model.anchors.push(Anchor::World { point: nodes[n] });
            model.springs.push(
                SpringKind::Constraint,
                [a, a + 1],
                beam.pin_stiffness,
                0.0,
                0.0,
            );
        }
    }
    model.scene = Some(Scene {
        name: "cantilever".into(),
        duration: beam.steps as f64 / f64::from(beam.rate),
        gravity: [0.0, 0.0, -9.81],
        roi_z: [-1.0, 1.0],
        joint_tracks: Vec::new(),
        activation_tracks: Vec::new(),
    });
    let tip = (0..nz)
        .flat_map(|k| (0..nx).map(move |i| id(i, ny - 1, k)))
        .collect();
    (model, tip)
}

/// Times every setting: both integrators, both solvers, 0 and 2 Newton iterations.
pub fn run(beam: &Cantilever, bar: &indicatif::ProgressBar) -> Result<Vec<BeamRow>, StudyError> {
    let (model, tip) = model(beam);
    let dt = 1.0 / f64::from(beam.rate);
    let mut rows = Vec::new();
    let integrators = [IntegratorChoice::BackwardEuler, IntegratorChoice::Newmark];
    let solvers = [SolverChoice::Direct, SolverChoice::Stale];
    bar.set_length((integrators.len() * solvers.len() * 2 * beam.steps) as u64);
    for integrator in integrators {
        for solver in solvers {
            for newton in [0, 2] {
                let options = Options {
                    integrator: integrator.runtime(),
                    linear_solver: solver.runtime(),
                    newton_iterations: newton,
                    ..Options::default()
                };
                let mut world =
                    World::new(&model, options).map_err(|source| StudyError::Runtime {
                        what: "the cantilever".into(),
                        source,
                    })?;
                let (mut wall, mut cpu) = (0.0, Some(0.0));
                let (mut steps, mut failure) = (0, None);
                for k in 1..=beam.steps {
                    let clocks = Clocks::start();
                    let r = world.step(dt);
                    let (w, c) = clocks.elapsed();
                    wall += w;
                    cpu = cpu.zip(c).map(|(a, b)| a + b);
                    bar.inc(1);
                    if let Err(e) = r {
                        failure = Some(format!("step {k}: {e}"));
                        break;
                    }
                    steps = k;
                }
                let x = world.fe_nodes(0);
                let rest = &model.fe_bodies[0].nodes;
                let tip_mm =
                    tip.iter().map(|&n| rest[n][2] - x[n].z).sum::<f64>() / tip.len() as f64 * 1e3;
                let per = steps.max(1) as f64;
                rows.push(BeamRow {
                    setting: format!(
                        "{}-{}-n{newton}",
                        if integrator == IntegratorChoice::BackwardEuler {
                            "be"
                        } else {
                            "nm"
                        },
                        solver.name()
                    ),
                    integrator,
                    solver,
                    newton_iterations: newton,
                    steps,
                    failure,
                    wall_ms_per_step: wall / per * 1e3,
                    cpu_ms_per_step: cpu.map(|c| c / per * 1e3),
                    tip_mm,
                });
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_beam_has_the_grid_and_the_clamped_end_asked_for() {
        let beam = Cantilever {
            nodes: [3, 5, 2],
            cell: 0.01,
            material: nape_format::Material {
                youngs_modulus: 1e6,
                poisson_ratio: 0.3,
                density: 1000.0,
                rayleigh_alpha: 0.0,
                rayleigh_beta: 0.0,
            },
            pin_stiffness: 1e4,
            rate: 100,
            steps: 1,
        };
        let (m, tip) = model(&beam);
        let fe = &m.fe_bodies[0];
        assert_eq!(fe.nodes.len(), 30);
        assert_eq!(fe.element_kinds.len(), 2 * 4);
        assert_eq!(m.springs.len(), 3 * 2);
        assert_eq!(tip.len(), 6);
        assert!(tip.iter().all(|&n| (fe.nodes[n][1] - 0.04).abs() < 1e-12));
        let mass: f64 = fe.node_masses.iter().sum();
        assert!((mass - 1000.0 * 8.0 * 1e-6).abs() < 1e-12);
        m.validate().expect("a valid model");
    }
}
