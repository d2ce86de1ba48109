//! Reduced FE pieces (`Options::reduced_modes`: a floating frame plus the lowest free–free
//! modes of each piece) against the full FE model and against exact solutions: with every
//! mode the hanging box reaches the full model's linear static equilibrium, fewer modes
//! approach it, a free piece falls as a rigid body without deforming, trapezoidal keeps the
//! energy of a vibrating reduced bar, and the nodes' state cannot be set from outside.

use nalgebra::Vector3;
use nape_runtime::{Integrator, Options, RuntimeError, World};

use crate::world::{hanging_box, hanging_box_static_gap};

fn reduced(modes: usize, integrator: Integrator, newton: usize) -> Options {
    Options {
        integrator,
        newton_iterations: newton,
        newton_tolerance: 1e-14,
        end_of_step_evaluation: true,
        reduced_modes: modes,
        ..Options::default()
    }
}

/// Largest node difference from the linear static solution of the hanging box, and the
/// solution's largest displacement. The springs are soft, as the neck's soft constraints:
/// their stretch makes most of the displacement and the box's deformation the rest.
/// (Clamped by stiff springs, the box deforms in shapes that its lowest free–free modes do
/// not contain: with 1e7 N/m, 12 modes miss 98 % of the static displacement;
/// docs/runtime.md, "Reduced FE pieces".)
fn hanging_box_static_error(modes: usize) -> (f64, f64) {
    let (err, scale, _, _) = hanging_box_static_gap(reduced(modes, Integrator::BackwardEuler, 10));
    (err, scale)
}

#[test]
fn a_reduced_box_approaches_the_linear_static_equilibrium_as_modes_are_added() {
    let mut errors = Vec::new();
    for modes in [3, 12, 1000] {
        let (err, scale) = hanging_box_static_error(modes);
        println!(
            "hanging box, {modes} modes (capped at 3n - 6): largest difference from the full linear static solution {err:.3e} m (displacement {scale:.3e} m)"
        );
        errors.push((err, scale));
    }
    // Every mode: the full linear model in the frame (the frame's rotation is ~1e-4 rad).
    let (all, scale) = errors[2];
    assert!(all < 1e-3 * scale, "{all} vs {scale}");
    // Fewer modes: a stiffer box, converging towards it.
    assert!(errors[0].0 > errors[1].0, "{errors:?}");
    assert!(errors[1].0 > all, "{errors:?}");
    assert!(errors[1].0 < 0.02 * scale, "{errors:?}");
}

#[test]
fn a_free_reduced_piece_falls_as_a_rigid_body() {
    let (mut model, _, _) = hanging_box(2.0e3);
    model.springs = Default::default();
    model.anchors.clear();
    let rest: Vec<Vector3<f64>> = model.fe_bodies[0]
        .nodes
        .iter()
        .map(|p| Vector3::from(*p))
        .collect();
    let mut world = World::new(&model, reduced(12, Integrator::BackwardEuler, 0)).unwrap();
    for _ in 0..30 {
        world.step(0.01).unwrap();
    }
    // Backward Euler with Rayleigh α = 20 1/s: v = g (1 − (1 + α h)^−n) / α, every node.
    let want = -9.8 * (1.0 - (1.0f64 + 20.0 * 0.01).powi(-30)) / 20.0;
    let x = world.fe_nodes(0);
    let drop = x[0] - rest[0];
    for (i, v) in world.particle_velocities()[..rest.len()].iter().enumerate() {
        assert!(
            (v.z - want).abs() < 1e-9 * want.abs(),
            "node {i}: {} vs {want}",
            v.z
        );
        assert!(v.x.abs() + v.y.abs() < 1e-12, "node {i}: {v:?}");
        let d = x[i] - rest[i];
        assert!(
            (d - drop).norm() < 1e-12,
            "node {i} moved {d:?}, node 0 {drop:?}"
        );
    }
}

/// Largest relative energy drift of a reduced bar set swinging on its springs, over 0.1 s
/// after the push, at step `h`.
fn swinging_bar_drift(h: f64) -> f64 {
    let (mut model, mesh, _) = hanging_box(2.0e4);
    model.fe_bodies[0].material.rayleigh_alpha = 0.0;
    let mut options = reduced(12, Integrator::Trapezoidal, 10);
    options.gravity = Some([0.0; 3]);
    let mut world = World::new(&model, options).unwrap();
    // Push the far end sideways for 2 ms, then let go.
    let tip = (0..mesh.nodes.len())
        .max_by(|&a, &b| mesh.nodes[a].x.total_cmp(&mesh.nodes[b].x))
        .unwrap();
    world.set_particle_force(tip, [0.0, 0.5, 0.2]).unwrap();
    let steps = (2e-3 / h).round() as usize;
    for _ in 0..steps {
        world.step(h).unwrap();
    }
    world.clear_external_forces();
    world.step(h).unwrap();
    let e0 = world.energy().total();
    assert!(e0 > 0.0, "{e0}");
    let mut drift: f64 = 0.0;
    for _ in 0..50 * steps {
        world.step(h).unwrap();
        drift = drift.max((world.energy().total() - e0).abs() / e0);
    }
    drift
}

#[test]
fn trapezoidal_energy_error_of_a_swinging_reduced_bar_is_second_order() {
    // The frame's rotation makes the springs' pull nonlinear in the coordinates, so
    // trapezoidal keeps the energy to O(h²), as on the swinging spring (oscillator.rs).
    let coarse = swinging_bar_drift(2e-5);
    let fine = swinging_bar_drift(1e-5);
    println!(
        "reduced bar swinging on its springs, trapezoidal: largest energy drift {coarse:.3e} at 20 µs, {fine:.3e} at 10 µs (ratio {:.2})",
        coarse / fine
    );
    assert!(coarse < 1e-4, "{coarse:e}");
    let ratio = coarse / fine;
    assert!(
        (3.0..5.5).contains(&ratio),
        "energy error ratio {ratio} (second order: 4)"
    );
}

#[test]
fn the_nodes_of_a_reduced_piece_cannot_be_set_directly() {
    let (model, _, _) = hanging_box(2.0e3);
    let mut world = World::new(&model, reduced(6, Integrator::BackwardEuler, 0)).unwrap();
    let e = world.set_particle_velocity(0, [1.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(e, RuntimeError::Input(_)), "{e}");
    assert!(e.to_string().contains("reduced FE piece"), "{e}");
    let e = world.set_particle_position(0, [1.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(e, RuntimeError::Input(_)), "{e}");
    // A force on a node acts on the piece.
    world.set_particle_force(0, [0.0, 0.0, 1.0]).unwrap();
    let before = world.fe_nodes(0)[0].z;
    world.step(0.01).unwrap();
    assert!(world.fe_nodes(0)[0].z > before, "the node did not move up");
}

/// Mass-weighted mean velocity of FE nodes `range` of the sample's FE body.
fn mean_velocity(world: &World, masses: &[f64], nodes: &[usize]) -> Vector3<f64> {
    let v = world.particle_velocities();
    let m: f64 = nodes.iter().map(|&i| masses[i]).sum();
    nodes
        .iter()
        .fold(Vector3::zeros(), |a, &i| a + v[i] * masses[i])
        / m
}

#[test]
fn the_sample_model_reduced_has_the_full_models_momentum_balance_and_survives_large_steps() {
    // The sample's springs pull its three one-element pieces with up to ~800 N at rest: a
    // hard case for light frames (without their rotational geometric stiffness they blew up
    // at any step). Its single tie (hex to tet) does not hold the two rigidly, so it stays a
    // spring between two reduced pieces.
    let model = nape_format::sample::sample_model();
    let masses = model.fe_bodies[0].node_masses.clone();
    let pieces: [Vec<usize>; 3] = [(0..8).collect(), (8..14).collect(), (14..18).collect()];
    let dt = 1e-9;
    let mut full = World::new(&model, reduced(0, Integrator::BackwardEuler, 0)).unwrap();
    let mut red = World::new(&model, reduced(4, Integrator::BackwardEuler, 0)).unwrap();
    full.step(dt).unwrap();
    red.step(dt).unwrap();
    for p in &pieces {
        let a = mean_velocity(&full, &masses, p) / dt;
        let b = mean_velocity(&red, &masses, p) / dt;
        assert!(
            (a - b).norm() <= 1e-5 * a.norm().max(10.0),
            "piece {p:?}: {a} vs {b}"
        );
    }
    // At 1/60 s the sample is far from resolved (its pieces weigh grams: at dt/10 and dt/40
    // both the full and the reduced model exceed the runtime's 100 m/s explosion limit
    // within 2 s, and at 1/60 s neither comes to rest but keeps moving at 5–40 m/s, a path
    // that rounding changes). What must hold is that backward Euler's large step stays
    // bounded and detects no failure for 2 s, as it does for the full model; without the
    // frames' geometric stiffness the reduced model failed at the first steps.
    for modes in [0, 4] {
        let mut world = World::new(&model, reduced(modes, Integrator::BackwardEuler, 0)).unwrap();
        for k in 0..120 {
            if let Err(e) = world.step(1.0 / 60.0) {
                panic!("{modes} modes: step {k} failed: {e}");
            }
        }
    }
}

/// The hanging box with a hex (8 nodes, 0.8 g, same FE body) below it, its own piece: its top
/// corners coincide with the box's bottom corners and are tied to them by zero-length springs
/// (linear, so that the full model and the reduced one with every mode have one static
/// equilibrium; a tie with a rest length also has the geometric stiffness of its tension,
/// which the modes, linear at rest, leave out, as they do the elements').
fn box_with_a_tied_hex() -> nape_format::Model {
    use nape_format::{Anchor, ElementKind, SpringKind};
    let (mut model, _, _) = hanging_box(2.0e3);
    let fe = &mut model.fe_bodies[0];
    let base = fe.nodes.len() as u32;
    let corners = [(0.0, 0.0), (0.01, 0.0), (0.01, 0.01), (0.0, 0.01)];
    for z in [-0.01, 0.0] {
        for (x, y) in corners {
            fe.nodes.push([x, y, z]);
            fe.node_masses.push(1e-4);
        }
    }
    fe.element_kinds.push(ElementKind::Hex8);
    fe.connectivity.extend(base..base + 8);
    fe.rest_volumes.push(1e-6);
    for (c, (x, y)) in corners.iter().enumerate() {
        let above = fe
            .nodes
            .iter()
            .position(|p| (p[0] - x).abs() + (p[1] - y).abs() + p[2].abs() < 1e-12)
            .unwrap() as u32;
        let a = model.anchors.len() as u32;
        model.anchors.push(Anchor::FeNode {
            fe_body: 0,
            node: base + 4 + c as u32,
        });
        model.anchors.push(Anchor::FeNode {
            fe_body: 0,
            node: above,
        });
        model
            .springs
            .push(SpringKind::Tie, [a, a + 1], 1.0e4, 0.0, 0.0);
    }
    model
}

#[test]
fn ties_inside_a_reduced_piece_become_its_modal_stiffness() {
    let model = box_with_a_tied_hex();
    let hex_weight = 9.8 * 8e-4;
    let ties: Vec<usize> = (0..model.springs.len())
        .filter(|&s| model.springs.kind[s] == nape_format::SpringKind::Tie)
        .collect();
    let settle = |modes: usize| {
        let mut world = World::new(&model, reduced(modes, Integrator::BackwardEuler, 10)).unwrap();
        for _ in 0..400 {
            world.step(0.01).unwrap();
        }
        world
    };
    let full = settle(0);
    // The two pieces are one reduced piece: one frame and its modes. Two ties (along one
    // edge) would leave a hinge: then the pieces stay apart, the ties springs.
    let four = World::new(&model, reduced(4, Integrator::BackwardEuler, 0)).unwrap();
    assert_eq!(four.dofs(), 6 + 4, "the tied pieces were not merged");
    let mut hinged = model.clone();
    let keep: Vec<usize> = (0..hinged.springs.len())
        .filter(|&s| hinged.springs.kind[s] != nape_format::SpringKind::Tie || s < ties[2])
        .collect();
    let s = &mut hinged.springs;
    (s.kind, s.anchors, s.k, s.d, s.rest_length) = (
        keep.iter().map(|&i| s.kind[i]).collect(),
        keep.iter().map(|&i| s.anchors[i]).collect(),
        keep.iter().map(|&i| s.k[i]).collect(),
        keep.iter().map(|&i| s.d[i]).collect(),
        keep.iter().map(|&i| s.rest_length[i]).collect(),
    );
    let hinged = World::new(&hinged, reduced(4, Integrator::BackwardEuler, 0)).unwrap();
    assert_eq!(hinged.dofs(), 2 * (6 + 4), "two ties merged the pieces");
    // With every mode, the static equilibrium is the full model's.
    let all = settle(1000);
    let (a, b) = (full.fe_nodes(0), all.fe_nodes(0));
    let rest = &model.fe_bodies[0].nodes;
    let (gap, moved) = a
        .iter()
        .zip(b)
        .zip(rest)
        .fold((0.0f64, 0.0f64), |(g, m), ((p, q), r)| {
            (g.max((p - q).norm()), m.max((p - Vector3::from(*r)).norm()))
        });
    println!(
        "hex tied below the box: full vs reduced (every mode) {gap:.3e} m, moved {moved:.3e} m"
    );
    assert!(gap < 1e-3 * moved, "{gap} vs {moved}");
    // The absorbed ties still report their tensions: together they carry the hex.
    for world in [&full, &all] {
        let carried: f64 = ties.iter().map(|&s| world.spring_forces()[s]).sum();
        assert!(
            (carried - hex_weight).abs() < 1e-3 * hex_weight,
            "ties carry {carried} N of {hex_weight} N"
        );
    }
}

#[test]
fn pieces_below_the_size_limit_stay_full_fe() {
    // The sample's hex (8 nodes) reduced, its wedge (6) and tet (4) kept: the unknowns of
    // the full model less the hex's nodes plus a frame and 4 modes, and at the first instant
    // every piece's momentum balance is the full model's.
    let model = nape_format::sample::sample_model();
    let masses = model.fe_bodies[0].node_masses.clone();
    let partly = Options {
        reduced_min_nodes: 7,
        ..reduced(4, Integrator::BackwardEuler, 0)
    };
    let dt = 1e-9;
    let mut full = World::new(&model, reduced(0, Integrator::BackwardEuler, 0)).unwrap();
    let mut part = World::new(&model, partly).unwrap();
    assert_eq!(part.dofs(), full.dofs() - 3 * 8 + 6 + 4);
    full.step(dt).unwrap();
    part.step(dt).unwrap();
    for p in [
        (0..8).collect::<Vec<_>>(),
        (8..14).collect(),
        (14..18).collect(),
    ] {
        let a = mean_velocity(&full, &masses, &p) / dt;
        let b = mean_velocity(&part, &masses, &p) / dt;
        assert!(
            (a - b).norm() <= 1e-5 * a.norm().max(10.0),
            "piece {p:?}: {a} vs {b}"
        );
    }
    // The kept pieces' nodes keep their own state; the reduced one's refuse it.
    assert!(part.set_particle_velocity(8, [0.0; 3]).is_ok());
    assert!(part.set_particle_velocity(0, [0.0; 3]).is_err());
    let mut part = World::new(&model, partly).unwrap();
    for k in 0..120 {
        if let Err(e) = part.step(1.0 / 60.0) {
            panic!("step {k} failed: {e}");
        }
    }
}
