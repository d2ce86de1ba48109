//! Energy of the integrators on an FE problem through [`World`] (DESIGN §6: "undamped linear
//! system under trapezoidal conserves energy"): a 4 × 1 × 1 cm bar of 4 × 2 × 2 hexes (the
//! paper's muscle material, no Rayleigh damping, no gravity), its x = 0 face held by
//! zero-length springs to fixed world points (exactly linear forces), set vibrating by a
//! bending-like initial velocity of 1 mm/s at the tip. At that amplitude (below 1 µm) the
//! corotated elements are linear to about 1e-4 of the strain; with Newton iterations to
//! convergence, trapezoidal keeps the total energy to round-off level over about 20 periods of
//! the first bending mode, while backward Euler (same step) loses most of it.

use nape_format::{Anchor, Model, SpringKind};
use nape_runtime::fem::ElementKind;
use nape_runtime::{Integrator, Options, World};

use crate::common::{MUSCLE, box_mesh};
use crate::statics::MixedMesh;

const LENGTH: f64 = 0.04;

fn bar() -> Model {
    let grid = box_mesh(ElementKind::Hex8, [4, 2, 2], [LENGTH, 0.01, 0.01], 0.0);
    let mesh = MixedMesh {
        cells: grid
            .cells
            .iter()
            .map(|c| (ElementKind::Hex8, c.clone()))
            .collect(),
        nodes: grid.nodes,
    };
    let mut model = Model::default();
    model.fe_bodies.push(mesh.fe_body(&MUSCLE, 0.0, 0.0));
    for (v, p) in mesh.nodes.iter().enumerate() {
        if p.x.abs() < 1e-12 {
            let a = model.anchors.len() as u32;
            model.anchors.push(Anchor::FeNode {
                fe_body: 0,
                node: v as u32,
            });
            model.anchors.push(Anchor::World {
                point: [p.x, p.y, p.z],
            });
            model
                .springs
                .push(SpringKind::Constraint, [a, a + 1], 1.0e5, 0.0, 0.0);
        }
    }
    model
}

/// Largest relative energy error over the run and the final energy ratio.
fn run(integrator: Integrator) -> (f64, f64) {
    let model = bar();
    let options = Options {
        integrator,
        newton_iterations: 10,
        newton_tolerance: 1e-16,
        gravity: Some([0.0; 3]),
        end_of_step_evaluation: true,
        ..Options::default()
    };
    let mut world = World::new(&model, options).unwrap();
    let nodes = model.fe_bodies[0].nodes.clone();
    for (v, p) in nodes.iter().enumerate() {
        let s = p[0] / LENGTH;
        world
            .set_particle_velocity(v, [0.0, 0.2e-3 * s, 1e-3 * s * s])
            .unwrap();
    }
    world.step(1e-12).unwrap();
    let e0 = world.energy().total();
    assert!(e0 > 0.0);
    let mut drift: f64 = 0.0;
    for _ in 0..1000 {
        let r = world.step(1e-4).unwrap();
        assert_eq!(r.inverted_elements, 0);
        drift = drift.max((world.energy().total() - e0).abs() / e0);
    }
    (drift, world.energy().total() / e0)
}

#[test]
fn trapezoidal_conserves_the_energy_of_a_vibrating_fe_bar() {
    let (drift, end) = run(Integrator::Trapezoidal);
    println!(
        "FE bar, trapezoidal, 1000 steps of 0.1 ms: largest energy drift {drift:.3e}, final ratio {end:.12}"
    );
    let (be_drift, be_end) = run(Integrator::BackwardEuler);
    println!(
        "FE bar, backward Euler, same steps: largest energy drift {be_drift:.3e}, final ratio {be_end:.6}"
    );
    assert!(drift < 1e-8, "trapezoidal energy drift {drift:e}");
    assert!(be_end < 0.9, "backward Euler kept {be_end} of the energy");
}
