//! BDF2 (`Integrator::Bdf2`) through `World`: second order where backward Euler is first
//! order, L-stable where trapezoidal rings, its rigid rotations shifted correctly, restarted
//! with a backward Euler step when there is no usable history, and a failed step leaves the
//! (unshifted) state alone.

use nape_runtime::{Integrator, RuntimeError, World};

use crate::world::{options, oscillator, pendulum};

/// The oscillator's vertex (a spring of rest length 0.1 m to the origin) released from
/// `z = −0.12` at rest, stepped `steps` times by `dt`; its final height and the exact one.
fn released_oscillator(integrator: Integrator, k: f64, dt: f64, steps: usize) -> (f64, f64) {
    let m = 0.01;
    let mut world = World::new(&oscillator(k, m), options(integrator, 20)).unwrap();
    world.set_particle_position(0, [0.0, 0.0, -0.12]).unwrap();
    for _ in 0..steps {
        world.step(dt).unwrap();
    }
    let t = dt * steps as f64;
    let exact = -0.1 - 0.02 * ((k / m).sqrt() * t).cos();
    (world.particle_positions()[0][2], exact)
}

#[test]
fn bdf2_is_second_order_where_backward_euler_is_first() {
    // ω = 100 rad/s, 0.1 s (1.6 periods) at ω dt = 0.05, 0.025, 0.0125; Newton converged,
    // so the error is the integrator's.
    let mut errors = Vec::new();
    for integrator in [Integrator::Bdf2, Integrator::BackwardEuler] {
        let e: Vec<f64> = [2, 4, 8]
            .iter()
            .map(|&d| {
                let (got, want) = released_oscillator(integrator, 100.0, 1e-3 / d as f64, 100 * d);
                (got - want).abs()
            })
            .collect();
        let rates: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("linear oscillator, {integrator:?}: errors {e:?} m, orders {rates:.2?}");
        errors.push((e, rates));
    }
    let (bdf2, be) = (&errors[0], &errors[1]);
    assert!(
        bdf2.1.iter().all(|&r| r > 1.85 && r < 2.15),
        "BDF2 {bdf2:?}"
    );
    assert!(be.1.iter().all(|&r| r > 0.85 && r < 1.15), "BE {be:?}");
    assert!(bdf2.0[0] < 0.1 * be.0[0], "{errors:?}");
}

#[test]
fn bdf2_damps_an_unresolved_stiff_mode_that_trapezoidal_keeps() {
    // ω = 1e4 rad/s stepped at 10 ms (ω dt = 100): BDF2's amplification tends to zero, as
    // backward Euler's; trapezoidal's modulus tends to one.
    let amplitude = |integrator| {
        let (got, _) = released_oscillator(integrator, 1e6, 1e-2, 8);
        (got + 0.1).abs() / 0.02
    };
    let (bdf2, tr) = (
        amplitude(Integrator::Bdf2),
        amplitude(Integrator::Trapezoidal),
    );
    println!("stiff oscillator, 8 steps at ω dt = 100: BDF2 keeps {bdf2:.2e}, trapezoidal {tr:.3}");
    assert!(bdf2 < 1e-3, "{bdf2}");
    assert!(tr > 0.5, "{tr}");
}

#[test]
fn a_bdf2_pendulum_keeps_its_swing_and_period_at_a_large_step() {
    // A revolute pendulum from 0.2 rad at 10 ms (ω dt ≈ 0.1) for three periods, one
    // linearized solve a step: the shifted rotations and body-frame velocities carry the
    // rigid body, and the joint's reaction at its lever arm keeps the constraint geometry's
    // restoring torque implicit (without it BDF2's extrapolated start integrates that torque
    // explicitly and the swing grew to 1.8 times the start; trapezoidal's grows to 1.5 times
    // here, as its joint geometry is the start's too).
    let (m, i, d, g): (f64, f64, f64, f64) = (0.5, 2e-4, 0.1, 9.8);
    let period = 2.0 * std::f64::consts::PI * ((i + m * d * d) / (m * g * d)).sqrt();
    let model = pendulum(
        nape_format::JointKind::Revolute {
            axis: [1.0, 0.0, 0.0],
        },
        m,
        i,
        d,
        0.2,
        [[-1.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
    );
    let dt = 1e-2;
    let steps = (3.0 * period / dt).round() as usize;
    let last_period = (period / dt).round() as usize;
    let mut world = World::new(&model, options(Integrator::Bdf2, 0)).unwrap();
    let (mut swing, mut prev, mut crossings): (f64, f64, Vec<f64>) = (0.0, 0.2, Vec::new());
    for s in 0..steps {
        world.step(dt).unwrap();
        let a = world.joint_angles(0)[0];
        if s >= steps - last_period {
            swing = swing.max(a.abs());
        }
        if prev < 0.0 && a >= 0.0 {
            crossings.push(world.time() - dt * a / (a - prev));
        }
        prev = a;
    }
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let kept = swing / 0.2;
    println!(
        "BDF2 pendulum, 3 periods at 10 ms: swing {kept:.4} of the start, period {measured:.4} s (theory {period:.4} s), joint error {:.1e} m",
        world.joint_error(0)
    );
    assert!(kept > 0.95 && kept < 1.0, "swing {kept}");
    assert!(
        (measured / period - 1.0).abs() < 0.01,
        "{measured} vs {period}"
    );
    assert!(world.joint_error(0) < 1e-6);
}

#[test]
fn bdf2_restarts_with_a_backward_euler_step_after_the_state_is_set() {
    let model = oscillator(100.0, 0.01);
    let mut bdf2 = World::new(&model, options(Integrator::Bdf2, 0)).unwrap();
    let mut be = World::new(&model, options(Integrator::BackwardEuler, 0)).unwrap();
    let set = |w: &mut World, z: f64, vz: f64| {
        w.set_particle_position(0, [0.0, 0.0, z]).unwrap();
        w.set_particle_velocity(0, [0.0, 0.0, vz]).unwrap();
    };
    // The first step has no history: a backward Euler step, to the last bit.
    set(&mut bdf2, -0.12, 0.0);
    set(&mut be, -0.12, 0.0);
    bdf2.step(1e-3).unwrap();
    be.step(1e-3).unwrap();
    assert_eq!(bdf2.particle_positions(), be.particle_positions());
    // Later steps are BDF2 steps, not backward Euler ones.
    bdf2.step(1e-3).unwrap();
    be.step(1e-3).unwrap();
    assert_ne!(bdf2.particle_positions(), be.particle_positions());
    // A state set from outside has no past: backward Euler again.
    set(&mut bdf2, -0.09, 0.2);
    set(&mut be, -0.09, 0.2);
    bdf2.step(1e-3).unwrap();
    be.step(1e-3).unwrap();
    assert_eq!(bdf2.particle_positions(), be.particle_positions());
    assert_eq!(bdf2.particle_velocities(), be.particle_velocities());
}

#[test]
fn a_failed_bdf2_step_leaves_the_unshifted_state() {
    // A spring of negative stiffness pushes the vertex away exponentially.
    let mut model = oscillator(-1e4, 0.01);
    model.springs.rest_length[0] = 0.1;
    let mut world = World::new(&model, options(Integrator::Bdf2, 0)).unwrap();
    world.set_particle_velocity(0, [0.0, 0.0, -0.01]).unwrap();
    for _ in 0..2000 {
        let before = (
            world.time(),
            world.particle_positions()[0],
            world.particle_velocities()[0],
        );
        if let Err(e) = world.step(1e-3) {
            assert!(matches!(
                e,
                RuntimeError::Exploded { .. } | RuntimeError::NonFinite
            ));
            assert_eq!(world.time(), before.0);
            assert_eq!(world.particle_positions()[0], before.1);
            assert_eq!(world.particle_velocities()[0], before.2);
            return;
        }
    }
    panic!("the blow-up was not detected");
}
