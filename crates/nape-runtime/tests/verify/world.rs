//! The stepper against known solutions: free rigid body, pendulum period, joint drift and
//! limits, FE body and spring chain at static equilibrium, energy of the integrators on a
//! linear oscillator, failure detection. Hand-made models; `--nocapture` prints the figures.

use crate::common::{MUSCLE, box_mesh, dense_stiffness, lumped_masses};
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use nape_format::{
    Anchor, BindingKind, Body, ElementKind, FeBody, Joint, JointKind, JointTrack, Material, Model,
    Motion, Pose, Scene, SkinBinding, SpringKind,
};
use nape_runtime::fem::ElementKind as FemKind;
use nape_runtime::{Integrator, LinearSolver, Options, RuntimeError, World};

fn body(name: &str, motion: Motion, mass: f64, inertia: [f64; 6], pose: Pose) -> Body {
    Body {
        name: name.into(),
        role: name.into(),
        motion,
        mass,
        com: [0.0; 3],
        inertia,
        rest_pose: pose,
        surface_vertices: Vec::new(),
        surface_triangles: Vec::new(),
    }
}

fn pose(t: [f64; 3], q: UnitQuaternion<f64>) -> Pose {
    Pose {
        translation: t,
        rotation: [q.w, q.i, q.j, q.k],
    }
}

fn scene(gravity: [f64; 3]) -> Option<Scene> {
    Some(Scene {
        name: "test".into(),
        duration: 1.0,
        gravity,
        roi_z: [0.0, 1.0],
        joint_tracks: Vec::new(),
        activation_tracks: Vec::new(),
    })
}

/// Test options: energy evaluated at the end of every step, so that `World::energy` is the
/// state's after the step.
pub(crate) fn options(integrator: Integrator, newton: usize) -> Options {
    Options {
        integrator,
        newton_iterations: newton,
        newton_tolerance: 1e-12,
        end_of_step_evaluation: true,
        ..Options::default()
    }
}

#[test]
fn free_rigid_body_conserves_energy_and_angular_momentum() {
    // Asymmetric inertia, spinning near the unstable intermediate axis: it tumbles.
    let mut model = Model::default();
    model.bodies.push(body(
        "free",
        Motion::Dynamic,
        2.0,
        [0.01, 0.02, 0.03, 0.0, 0.0, 0.0],
        pose([0.0; 3], UnitQuaternion::identity()),
    ));
    let mut world = World::new(&model, options(Integrator::Trapezoidal, 30)).unwrap();
    world
        .set_body_velocity(0, [0.1, 0.0, 0.0], [0.05, 3.0, 0.05])
        .unwrap();
    let e0 = {
        world.step(1e-9).unwrap();
        world.energy().kinetic
    };
    let l0 = Vector3::from(world.body_angular_momentum(0));
    let (mut de, mut dl): (f64, f64) = (0.0, 0.0);
    let mut min_wy = f64::INFINITY;
    for _ in 0..4000 {
        world.step(1e-3).unwrap();
        let e = world.energy().kinetic;
        let l = Vector3::from(world.body_angular_momentum(0));
        de = de.max((e - e0).abs() / e0);
        dl = dl.max((l - l0).norm() / l0.norm());
        min_wy = min_wy.min(world.body_velocity(0).1[1]);
    }
    println!("free body, 4 s at 1 ms: energy drift {de:e}, angular momentum drift {dl:e}");
    // It really tumbles (ω_y reverses), and both invariants hold.
    assert!(min_wy < 0.0, "no tumbling: min ω_y {min_wy}");
    assert!(de < 1e-9, "energy drift {de:e}");
    assert!(dl < 1e-5, "angular momentum drift {dl:e}");
    // The centre of mass moves uniformly.
    let p = world.body_pose(0).translation;
    assert!((p[0] - 0.1 * world.time()).abs() < 1e-9, "{p:?}");
}

/// A pendulum: a static base and a bob (mass m, inertia i about its centre) hanging a
/// distance d below a pivot at (0, 0, 1), started at angle `angle` about x.
pub(crate) fn pendulum(
    kind: JointKind,
    m: f64,
    i: f64,
    d: f64,
    angle: f64,
    limits: [[f64; 2]; 3],
) -> Model {
    let mut model = Model::default();
    model.bodies.push(body(
        "base",
        Motion::Static,
        1.0,
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        Pose::IDENTITY,
    ));
    let q = UnitQuaternion::from_scaled_axis(Vector3::x() * angle);
    let c = Vector3::new(0.0, 0.0, 1.0) + q * Vector3::new(0.0, 0.0, -d);
    model.bodies.push(body(
        "bob",
        Motion::Dynamic,
        m,
        [i, i, i, 0.0, 0.0, 0.0],
        pose(c.into(), q),
    ));
    model.joints.push(Joint {
        name: "pivot".into(),
        kind,
        parent: 0,
        child: 1,
        parent_frame: Pose {
            translation: [0.0, 0.0, 1.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        child_frame: Pose {
            translation: [0.0, 0.0, d],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        limits,
    });
    model.scene = scene([0.0, 0.0, -9.8]);
    model
}

fn measured_period(world: &mut World, dt: f64, steps: usize) -> f64 {
    let mut crossings = Vec::new();
    let mut prev = world.joint_angles(0)[0];
    for _ in 0..steps {
        world.step(dt).unwrap();
        let a = world.joint_angles(0)[0];
        if prev < 0.0 && a >= 0.0 {
            // Linear interpolation of the upward zero crossing.
            crossings.push(world.time() - dt * a / (a - prev));
        }
        prev = a;
    }
    assert!(crossings.len() >= 3, "too few periods: {crossings:?}");
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

#[test]
fn pendulum_small_amplitude_period_matches_theory() {
    let (m, i, d, g): (f64, f64, f64, f64) = (0.5, 2e-4, 0.1, 9.8);
    let want = 2.0 * std::f64::consts::PI * ((i + m * d * d) / (m * g * d)).sqrt();
    for (name, kind, limits) in [
        (
            "revolute",
            JointKind::Revolute {
                axis: [1.0, 0.0, 0.0],
            },
            [[-1.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
        ),
        ("ball", JointKind::Ball, [[-1.0, 1.0]; 3]),
    ] {
        let model = pendulum(kind, m, i, d, 0.02, limits);
        let mut world = World::new(&model, options(Integrator::Trapezoidal, 5)).unwrap();
        let got = measured_period(&mut world, 1e-3, 3000);
        let err = (got - want).abs() / want;
        println!("pendulum ({name}): period {got:.6} s, theory {want:.6} s, error {err:e}");
        assert!(err < 2e-4, "{name}: period {got} vs {want}");
        // Joint kept: the pivot error stays tiny.
        assert!(world.joint_error(0) < 1e-6, "{}", world.joint_error(0));
    }
}

#[test]
fn joint_drift_stays_bounded_on_a_double_pendulum() {
    // Two bobs on ball joints, released far from equilibrium, chaotic motion.
    let mut model = pendulum(JointKind::Ball, 0.5, 2e-4, 0.1, 1.2, [[-9.0, 9.0]; 3]);
    let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 1.0, 0.0));
    let pivot2 = Vector3::new(0.0, 0.0, 1.0)
        + UnitQuaternion::from_scaled_axis(Vector3::x() * 1.2) * Vector3::new(0.0, 0.0, -0.2);
    let c2 = pivot2 + q * Vector3::new(0.0, 0.0, -0.1);
    model.bodies.push(body(
        "bob2",
        Motion::Dynamic,
        0.3,
        [1e-4, 2e-4, 3e-4, 0.0, 0.0, 0.0],
        pose(c2.into(), q),
    ));
    model.joints.push(Joint {
        name: "elbow".into(),
        kind: JointKind::Ball,
        parent: 1,
        child: 2,
        parent_frame: Pose {
            translation: [0.0, 0.0, -0.1],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        child_frame: Pose {
            translation: [0.0, 0.0, 0.1],
            rotation: q.inverse().coords.into(),
        },
        limits: [[-9.0, 9.0]; 3],
    });
    // The child frame rotation must make the joint frames coincide at rest: child frame
    // rotation = q⁻¹ · (parent's world rotation).
    let rp = UnitQuaternion::from_scaled_axis(Vector3::x() * 1.2);
    let cf = q.inverse() * rp;
    model.joints[1].child_frame.rotation = [cf.w, cf.i, cf.j, cf.k];
    for (integrator, zeta) in [
        (Integrator::BackwardEuler, 0.2),
        (Integrator::Trapezoidal, 0.2),
    ] {
        let mut opts = options(integrator, 3);
        opts.stabilization = zeta;
        opts.newton_tolerance = 1e-10;
        let mut world = World::new(&model, opts).unwrap();
        let (mut worst_early, mut worst): (f64, f64) = (0.0, 0.0);
        for s in 0..6000 {
            world.step(1.0 / 240.0).unwrap();
            let e = world.joint_error(0).max(world.joint_error(1));
            worst = worst.max(e);
            if s < 600 {
                worst_early = worst_early.max(e);
            }
        }
        println!(
            "double pendulum ({integrator:?}), 25 s at 1/240 s: joint error max {worst:.3e} m (first 2.5 s {worst_early:.3e} m)"
        );
        // Without post-stabilisation the error reaches about 4e-3 m here.
        assert!(worst < 2e-4, "{integrator:?}: drift {worst}");
        assert!(
            worst < 3.0 * worst_early.max(1e-6),
            "{integrator:?}: drift grows"
        );
    }
}

#[test]
fn revolute_limit_stops_the_pendulum() {
    // Started at 0.5 rad, gravity swings it towards 0; the lower limit 0.2 stops it.
    let limits = [[0.2, 1.0], [0.0, 0.0], [0.0, 0.0]];
    let model = pendulum(
        JointKind::Revolute {
            axis: [1.0, 0.0, 0.0],
        },
        0.5,
        2e-4,
        0.1,
        0.5,
        limits,
    );
    let mut world = World::new(&model, options(Integrator::BackwardEuler, 3)).unwrap();
    let mut min_angle = f64::INFINITY;
    let mut active = 0;
    for _ in 0..600 {
        let r = world.step(1.0 / 240.0).unwrap();
        active = active.max(r.active_limits);
        min_angle = min_angle.min(world.joint_angles(0)[0]);
    }
    let end = world.joint_angles(0)[0];
    println!("limited pendulum: smallest angle {min_angle:.5} rad, final {end:.5} rad (limit 0.2)");
    assert!(active > 0);
    assert!(min_angle > 0.2 - 5e-3, "{min_angle}");
    assert!((end - 0.2).abs() < 2e-3, "{end}");
}

#[test]
fn kinematic_bodies_follow_the_joint_tracks() {
    let mut model = pendulum(JointKind::Ball, 0.5, 2e-4, 0.1, 0.0, [[-1.0, 1.0]; 3]);
    model.bodies[1].motion = Motion::Kinematic;
    if let Some(s) = model.scene.as_mut() {
        s.joint_tracks.push(JointTrack {
            joint: 0,
            times: vec![0.0, 1.0],
            values: vec![[0.0; 3], [0.4, -0.2, 0.6]],
        });
    }
    let mut world = World::new(&model, Options::default()).unwrap();
    for _ in 0..30 {
        world.step(1.0 / 60.0).unwrap();
    }
    let s = world.time();
    let angles = world.joint_angles(0);
    let want = [0.4 * s, -0.2 * s, 0.6 * s];
    for k in 0..3 {
        assert!(
            (angles[k] - want[k]).abs() < 1e-12,
            "{angles:?} vs {want:?}"
        );
    }
    assert!(world.joint_error(0) < 1e-12);
    // An override wins over the track, clamped to the limits.
    world.set_joint_values(0, [2.0, 0.0, 0.0]).unwrap();
    world.step(1.0 / 60.0).unwrap();
    assert!((world.joint_angles(0)[0] - 1.0).abs() < 1e-12);
}

/// A box of hexes hanging from zero-length constraint springs on its top nodes.
pub(crate) fn hanging_box(k: f64) -> (Model, crate::common::Mesh, Vec<usize>) {
    hanging_box_n([4, 2, 2], k)
}

/// [`hanging_box`] with `n` hexes per axis.
fn hanging_box_n(n: [usize; 3], k: f64) -> (Model, crate::common::Mesh, Vec<usize>) {
    let mesh = box_mesh(FemKind::Hex8, n, [0.04, 0.01, 0.01], 0.0);
    let elements = mesh.elements(&MUSCLE);
    let masses = lumped_masses(&mesh, &elements);
    let mut model = Model::default();
    model.fe_bodies.push(FeBody {
        name: "box".into(),
        nodes: mesh.nodes.iter().map(|p| [p.x, p.y, p.z]).collect(),
        node_masses: masses,
        element_kinds: vec![ElementKind::Hex8; mesh.cells.len()],
        connectivity: mesh.cells.iter().flatten().map(|&v| v as u32).collect(),
        rest_volumes: elements.iter().map(|e| e.volume()).collect(),
        material: Material {
            youngs_modulus: MUSCLE.youngs_modulus,
            poisson_ratio: MUSCLE.poisson_ratio,
            density: MUSCLE.density,
            rayleigh_alpha: 20.0,
            rayleigh_beta: 0.0,
        },
    });
    let top: Vec<usize> = (0..mesh.nodes.len())
        .filter(|&i| (mesh.nodes[i].z - 0.01).abs() < 1e-12)
        .collect();
    for &i in &top {
        let p = mesh.nodes[i];
        let a = model.anchors.len() as u32;
        model.anchors.push(Anchor::FeNode {
            fe_body: 0,
            node: i as u32,
        });
        model.anchors.push(Anchor::World {
            point: [p.x, p.y, p.z],
        });
        model
            .springs
            .push(SpringKind::Constraint, [a, a + 1], k, 0.0, 0.0);
    }
    model.scene = scene([0.0, 0.0, -9.8]);
    (model, mesh, top)
}

#[test]
fn an_fe_piece_that_nothing_holds_is_reported_and_falls() {
    let (mut model, _, _) = hanging_box(2.0e3);
    // A loose hex below the box, in the same FE body.
    let fe = &mut model.fe_bodies[0];
    let base = fe.nodes.len() as u32;
    for k in 0..2 {
        for (x, y) in [(0.0, 0.0), (0.01, 0.0), (0.01, 0.01), (0.0, 0.01)] {
            fe.nodes.push([x, y, -0.05 + 0.01 * k as f64]);
            fe.node_masses.push(1e-4);
        }
    }
    fe.element_kinds.push(ElementKind::Hex8);
    fe.connectivity.extend(base..base + 8);
    fe.rest_volumes.push(1e-6);
    let mut world = World::new(&model, options(Integrator::BackwardEuler, 0)).unwrap();
    let free = world.free_fe_components();
    assert_eq!(free.len(), 1, "{free:?}");
    assert_eq!((free[0].fe_body, free[0].nodes), (0, 8));
    assert!((free[0].mass - 8e-4).abs() < 1e-15);
    for _ in 0..30 {
        world.step(0.01).unwrap();
    }
    // Backward Euler with Rayleigh α = 20 1/s on the model's masses:
    // v = g (1 − (1 + α h)^−n) / α.
    let v = world.particle_velocities()[base as usize].z;
    let want = -9.8 * (1.0 - (1.0f64 + 20.0 * 0.01).powi(-30)) / 20.0;
    assert!((v - want).abs() < 1e-6 * want.abs(), "{v} vs {want}");
}

/// Steps the hanging box (2e3 N/m springs) for 4 s with `options` and returns the largest
/// node difference from the linear static solution, that solution's largest displacement,
/// the world and the model.
pub(crate) fn hanging_box_static_gap(options: Options) -> (f64, f64, World, Model) {
    let k = 2.0e3;
    let (model, mesh, top) = hanging_box(k);
    let elements = mesh.elements(&MUSCLE);
    let n = 3 * mesh.nodes.len();
    let mut kk: DMatrix<f64> = dense_stiffness(&mesh, &elements);
    let mut f = DVector::zeros(n);
    for (i, m) in model.fe_bodies[0].node_masses.iter().enumerate() {
        f[3 * i + 2] = -9.8 * m;
    }
    for &i in &top {
        for c in 0..3 {
            kk[(3 * i + c, 3 * i + c)] += k;
        }
    }
    let u = kk.lu().solve(&f).unwrap();
    let mut world = World::new(&model, options).unwrap();
    for _ in 0..400 {
        world.step(0.01).unwrap();
    }
    let x = world.fe_nodes(0);
    let mut err: f64 = 0.0;
    for (i, p) in mesh.nodes.iter().enumerate() {
        let d = x[i] - p.coords;
        for c in 0..3 {
            err = err.max((d[c] - u[3 * i + c]).abs());
        }
    }
    (err, u.amax(), world, model)
}

#[test]
fn fe_body_hanging_from_constraint_springs_reaches_the_linear_static_equilibrium() {
    let mut opts = options(Integrator::BackwardEuler, 10);
    opts.newton_tolerance = 1e-14;
    let (err, scale, world, model) = hanging_box_static_gap(opts);
    let springs = model.springs.len();
    println!(
        "hanging box: largest displacement {scale:.4e} m, difference from linear static {err:.3e} m"
    );
    assert!(err < 1e-4 * scale, "{err} vs {scale}");
    // The springs carry the weight: the vertical components of their tensions.
    let weight: f64 = 9.8 * model.fe_bodies[0].node_masses.iter().sum::<f64>();
    let carried: f64 = (0..springs)
        .map(|s| {
            let a = Vector3::from(world.anchor_position(2 * s));
            let b = Vector3::from(world.anchor_position(2 * s + 1));
            world.spring_forces()[s] * (b - a).z / (b - a).norm()
        })
        .sum();
    assert!(
        (carried - weight).abs() < 1e-6 * weight,
        "{carried} vs {weight}"
    );
}

#[test]
fn external_forces_equal_to_the_weight_reproduce_gravity() {
    let (model, _, _) = hanging_box(2.0e3);
    let run = |external: bool| {
        let mut opts = options(Integrator::BackwardEuler, 3);
        if external {
            opts.gravity = Some([0.0; 3]);
        }
        let mut world = World::new(&model, opts).unwrap();
        if external {
            for (i, m) in model.fe_bodies[0].node_masses.iter().enumerate() {
                world.set_particle_force(i, [0.0, 0.0, -9.8 * m]).unwrap();
            }
        }
        for _ in 0..100 {
            world.step(0.01).unwrap();
        }
        world.fe_nodes(0).to_vec()
    };
    let (by_gravity, by_forces) = (run(false), run(true));
    let moved: f64 = by_gravity
        .iter()
        .zip(&model.fe_bodies[0].nodes)
        .map(|(x, p)| (x - Vector3::from(*p)).norm())
        .fold(0.0, f64::max);
    let diff: f64 = by_gravity
        .iter()
        .zip(&by_forces)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(moved > 1e-6, "the box did not sag: {moved}");
    assert!(diff < 1e-9 * moved, "{diff} apart, sagged {moved}");
    // Out-of-range particles, static bodies and non-finite forces are refused; a dynamic
    // body under a constant force gains v = F t / m exactly (backward Euler, no gravity).
    let mut world = World::new(&model, options(Integrator::BackwardEuler, 0)).unwrap();
    let n = world.particle_count();
    assert!(world.set_particle_force(n, [1.0, 0.0, 0.0]).is_err());
    assert!(world.set_particle_force(0, [f64::NAN, 0.0, 0.0]).is_err());
    let mut free = Model::default();
    free.bodies.push(body(
        "free",
        Motion::Dynamic,
        2.0,
        [0.01, 0.02, 0.03, 0.0, 0.0, 0.0],
        pose([0.0; 3], UnitQuaternion::identity()),
    ));
    free.bodies.push(body(
        "base",
        Motion::Static,
        0.0,
        [0.0; 6],
        pose([0.0; 3], UnitQuaternion::identity()),
    ));
    let mut world = World::new(&free, options(Integrator::BackwardEuler, 0)).unwrap();
    assert!(world.set_body_force(1, [1.0, 0.0, 0.0]).is_err());
    world.set_body_force(0, [0.0, 3.0, 0.0]).unwrap();
    for _ in 0..50 {
        world.step(0.02).unwrap();
    }
    let v = world.body_velocity(0).0;
    assert!((v[1] - 3.0 * 1.0 / 2.0).abs() < 1e-12, "{v:?}");
    world.clear_external_forces();
    world.step(0.02).unwrap();
    assert!((world.body_velocity(0).0[1] - v[1]).abs() < 1e-12);
}

/// A chain of skin vertices: vertex 0 carried by a static body, the others simulated and
/// linked by epidermal springs of rest length `l`.
fn chain(count: usize, m: f64, k: f64, d: f64, l: f64) -> Model {
    let mut model = Model::default();
    model.bodies.push(body(
        "base",
        Motion::Static,
        1.0,
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        Pose::IDENTITY,
    ));
    model.anchors.push(Anchor::Rigid {
        body: 0,
        point: [0.0; 3],
    });
    for v in 0..=count {
        model.skin.vertices.push([0.0, 0.0, -(v as f64) * l]);
        model.skin.vertex_masses.push(if v == 0 { 0.0 } else { m });
        model.skin.bindings.push(SkinBinding {
            kind: if v == 0 {
                BindingKind::Static
            } else {
                BindingKind::Rigid
            },
            anchor: 0,
        });
        model.anchors.push(Anchor::SkinVertex { vertex: v as u32 });
    }
    for v in 0..count {
        let s = model
            .springs
            .push(SpringKind::Epidermal, [v as u32 + 1, v as u32 + 2], k, d, l);
        model.skin.springs.push(s);
    }
    model.scene = scene([0.0, 0.0, -9.8]);
    model
}

#[test]
fn spring_chain_hangs_at_the_analytic_equilibrium() {
    let (count, m, k, l) = (6, 0.01, 50.0, 0.02);
    let model = chain(count, m, k, 0.5, l);
    let mut world = World::new(&model, options(Integrator::BackwardEuler, 10)).unwrap();
    for _ in 0..600 {
        world.step(0.02).unwrap();
    }
    let mut skin = Vec::new();
    world.skin_positions(&mut skin);
    let mut z = 0.0;
    let mut err: f64 = 0.0;
    for v in 1..=count {
        // Spring v−1 carries the vertices v..count.
        z -= l + m * 9.8 * (count - v + 1) as f64 / k;
        err = err.max((skin[v][2] - z).abs());
    }
    println!(
        "spring chain: largest error {err:.3e} m (total sag {:.4} m)",
        -z
    );
    assert!(err < 1e-9, "{err}");
    assert!(skin[0] == [0.0, 0.0, 0.0]);
}

pub(crate) fn oscillator(k: f64, m: f64) -> Model {
    let mut model = chain(1, m, k, 0.0, 0.1);
    model.scene = scene([0.0; 3]);
    model
}

#[test]
fn trapezoidal_conserves_and_backward_euler_dissipates_oscillator_energy() {
    let (k, m) = (100.0, 0.01);
    let dt = 1e-3;
    let model = oscillator(k, m);
    for integrator in [Integrator::Trapezoidal, Integrator::BackwardEuler] {
        let mut world = World::new(&model, options(integrator, 0)).unwrap();
        world.set_particle_position(0, [0.0, 0.0, -0.12]).unwrap();
        world.set_particle_velocity(0, [0.0, 0.0, 0.3]).unwrap();
        world.step(1e-12).unwrap();
        let e0 = world.energy().total();
        let (mut drift, mut increased): (f64, bool) = (0.0, false);
        let mut prev = e0;
        for _ in 0..5000 {
            let r = world.step(dt).unwrap();
            let e = world.energy().total();
            drift = drift.max((e - e0).abs() / e0);
            increased |= e > prev * (1.0 + 1e-12);
            prev = e;
            assert!(r.energy_growth.is_none(), "{r:?}");
        }
        let end = world.energy().total() / e0;
        println!(
            "oscillator ({integrator:?}), 5 s at 1 ms: energy ratio {end:.6}, largest drift {drift:.3e}"
        );
        match integrator {
            Integrator::Trapezoidal => assert!(drift < 1e-10, "{drift}"),
            Integrator::BackwardEuler => {
                assert!(!increased);
                assert!(end < 0.5, "{end}");
            }
            Integrator::Bdf2 => unreachable!("not in this test"),
        }
    }
}

#[test]
fn an_exploding_system_is_an_error_and_leaves_the_state_alone() {
    // A spring of negative stiffness pushes the vertex away exponentially.
    let mut model = oscillator(-1e4, 0.01);
    model.springs.rest_length[0] = 0.1;
    let mut world = World::new(&model, options(Integrator::Trapezoidal, 0)).unwrap();
    world.set_particle_velocity(0, [0.0, 0.0, -0.01]).unwrap();
    let mut failure = None;
    for _ in 0..2000 {
        let before = (world.time(), world.particle_positions()[0]);
        match world.step(1e-3) {
            Ok(_) => {}
            Err(e) => {
                assert_eq!(world.time(), before.0);
                assert_eq!(world.particle_positions()[0], before.1);
                failure = Some(e);
                break;
            }
        }
    }
    let failure = failure.expect("the blow-up was not detected");
    println!("negative stiffness: {failure}");
    assert!(matches!(
        failure,
        RuntimeError::Exploded { .. } | RuntimeError::NonFinite
    ));
    // Bad inputs are refused, not stepped.
    assert!(matches!(world.step(f64::NAN), Err(RuntimeError::Input(_))));
    let mut ok = World::new(&nape_format::sample::sample_model(), Options::default()).unwrap();
    assert!(matches!(
        ok.set_activation(0, f64::NAN),
        Err(RuntimeError::Input(_))
    ));
}

#[test]
fn energy_growth_of_a_closed_system_is_flagged() {
    // Negative damping (d < 0) pumps energy into an oscillator: not a blow-up within the
    // steps taken, but more energy than the system was given.
    let mut model = oscillator(100.0, 0.01);
    model.springs.d[0] = -0.05;
    for end_of_step_evaluation in [true, false] {
        let opts = Options {
            end_of_step_evaluation,
            ..options(Integrator::Trapezoidal, 0)
        };
        let mut world = World::new(&model, opts).unwrap();
        world.set_particle_velocity(0, [0.0, 0.0, 0.3]).unwrap();
        let mut flagged = 0;
        for _ in 0..200 {
            if world.step(1e-3).unwrap().energy_growth.is_some() {
                flagged += 1;
            }
        }
        // Without end-of-step evaluations the check runs one step late.
        assert!(flagged > 10, "{end_of_step_evaluation}: {flagged}");
    }
    // The same oscillator with positive damping is never flagged either way.
    let mut model = oscillator(100.0, 0.01);
    model.springs.d[0] = 0.05;
    for end_of_step_evaluation in [true, false] {
        let opts = Options {
            end_of_step_evaluation,
            ..options(Integrator::Trapezoidal, 0)
        };
        let mut world = World::new(&model, opts).unwrap();
        world.set_particle_velocity(0, [0.0, 0.0, 0.3]).unwrap();
        for _ in 0..200 {
            assert!(world.step(1e-3).unwrap().energy_growth.is_none());
        }
    }
}

#[test]
fn the_sample_model_steps_with_backward_euler() {
    // The sample model is not physical (a crossed spring compressed to a third of its rest
    // length hammers the mandible into its limit, a wedge floats free): trapezoidal with
    // one linearized solve rings and explodes on it, backward Euler steps it.
    let model = nape_format::sample::sample_model();
    let opts = Options {
        integrator: Integrator::BackwardEuler,
        ..Options::default()
    };
    let mut world = World::new(&model, opts).unwrap();
    for _ in 0..60 {
        world.step(1.0 / 60.0).unwrap();
    }
    let mut skin = Vec::new();
    world.skin_positions(&mut skin);
    assert_eq!(skin.len(), 4);
    assert!(skin.iter().flatten().all(|c| c.is_finite()));
    // The static skin vertex rides on the kinematic skull.
    let pose = world.body_pose(1);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        pose.rotation[0],
        pose.rotation[1],
        pose.rotation[2],
        pose.rotation[3],
    ));
    let rest = &model.bodies[1].rest_pose;
    let q0 = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        rest.rotation[0],
        rest.rotation[1],
        rest.rotation[2],
        rest.rotation[3],
    ));
    let local =
        q0.inverse() * (Vector3::from(model.skin.vertices[3]) - Vector3::from(rest.translation));
    let want = q * local + Vector3::from(pose.translation);
    assert!((Vector3::from(skin[3]) - want).norm() < 1e-12);
}

/// The hanging box, its springs tied to a kinematic arm that swings it: the warped
/// stiffness changes every step.
fn swung_box() -> Model {
    let (mut model, mesh, top) = hanging_box(2.0e3);
    model.anchors.clear();
    model.springs = Default::default();
    model.bodies.push(body(
        "base",
        Motion::Static,
        1.0,
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        Pose::IDENTITY,
    ));
    let origin = [0.02, 0.005, 0.01];
    model.bodies.push(body(
        "arm",
        Motion::Kinematic,
        1.0,
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        Pose {
            translation: origin,
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
    ));
    model.joints.push(Joint {
        name: "shoulder".into(),
        kind: JointKind::Ball,
        parent: 0,
        child: 1,
        parent_frame: Pose {
            translation: [0.02, 0.005, 0.05],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        child_frame: Pose {
            translation: [0.0, 0.0, 0.04],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        limits: [[-1.0, 1.0]; 3],
    });
    for &i in &top {
        let p = mesh.nodes[i];
        let a = model.anchors.len() as u32;
        model.anchors.push(Anchor::FeNode {
            fe_body: 0,
            node: i as u32,
        });
        model.anchors.push(Anchor::Rigid {
            body: 1,
            point: [p.x - origin[0], p.y - origin[1], p.z - origin[2]],
        });
        model
            .springs
            .push(SpringKind::Constraint, [a, a + 1], 2.0e3, 0.0, 0.0);
    }
    if let Some(s) = model.scene.as_mut() {
        s.joint_tracks.push(JointTrack {
            joint: 0,
            times: vec![0.0, 0.5],
            values: vec![[0.0; 3], [0.6, 0.3, 0.0]],
        });
    }
    model
}

#[test]
fn a_stale_factor_preconditioner_tracks_the_direct_solve_with_fewer_factorizations() {
    // An old factorization is only a preconditioner here.
    let model = swung_box();
    let mut runs = Vec::new();
    let stale = LinearSolver::StaleFactor {
        refactor_every: 20,
        max_iterations: 20,
        tolerance: 1e-12,
    };
    for (solver, warp) in [(LinearSolver::Direct, false), (stale, false), (stale, true)] {
        let opts = Options {
            linear_solver: solver,
            integrator: Integrator::Trapezoidal,
            warp_stale_factor: warp,
            ..Options::default()
        };
        let mut world = World::new(&model, opts).unwrap();
        assert!(world.free_fe_components().is_empty());
        let (mut factorizations, mut iterations) = (0, 0);
        for _ in 0..60 {
            let r = world.step(1.0 / 60.0).unwrap();
            factorizations += r.factorizations;
            iterations += r.linear_iterations;
        }
        println!(
            "swung box, {solver:?}, warped {warp}: {factorizations} factorizations, {iterations} GMRES iterations in 60 steps"
        );
        runs.push((world.fe_nodes(0).to_vec(), factorizations, iterations));
    }
    assert!(runs[1].1 * 5 <= runs[0].1, "{} vs {}", runs[1].1, runs[0].1);
    // Rotating the old factor with the box makes it a better preconditioner.
    assert!(runs[2].2 < runs[1].2, "{} vs {}", runs[2].2, runs[1].2);
    let diff = runs[1..]
        .iter()
        .flat_map(|r| r.0.iter().zip(&runs[0].0).map(|(a, b)| (a - b).norm()))
        .fold(0.0, f64::max);
    println!("swung box: largest node difference stale vs direct {diff:.3e} m");
    assert!(diff < 1e-9, "{diff}");
}

#[test]
fn a_passive_actuator_stores_energy_that_trapezoidal_conserves() {
    // A skin vertex of 20 g hanging from a Peck muscle alone (activation 0), bobbing between
    // 0.100 and 0.112 m, inside (l_o, l_max) = (0.08, 0.16): a linear passive spring of
    // stiffness γ f_o / (l_max − l_o) = 7.5 N/m.
    let mut model = chain(1, 0.02, 100.0, 0.0, 0.1);
    model.springs = Default::default();
    model.skin.springs.clear();
    model.actuators.push(nape_format::Actuator {
        name: "passive".into(),
        anchors: [1, 2],
        f_o: 40.0,
        l_o: 0.08,
        l_max: 0.16,
        gamma: 0.015,
        d_m: 0.0,
        tendon_ratio: 0.0,
    });
    let mut world = World::new(&model, options(Integrator::Trapezoidal, 0)).unwrap();
    world.step(1e-12).unwrap();
    let e0 = world.energy().total();
    let mut lengths = (f64::INFINITY, 0.0f64);
    let mut drift: f64 = 0.0;
    for _ in 0..2000 {
        let r = world.step(1e-3).unwrap();
        assert!(r.energy_growth.is_none(), "{r:?} e0 {e0}");
        drift = drift.max((world.energy().total() - e0).abs() / e0.abs());
        let l = -world.particle_positions()[0].z;
        lengths = (lengths.0.min(l), lengths.1.max(l));
    }
    println!("passive actuator oscillator: lengths {lengths:?} m, energy drift {drift:.3e}");
    assert!(lengths.0 > 0.0999 && lengths.1 > 0.11 && lengths.1 < 0.113);
    assert!(drift < 1e-9, "{drift}");
}

#[test]
fn a_dynamic_body_on_a_driven_parent_is_carried_along() {
    // The pendulum's base becomes a kinematic body turned by a track about the pivot's
    // vertical; without gravity the bob (hanging straight down) must turn with it, the
    // joint kept closed.
    let mut model = pendulum(JointKind::Ball, 0.5, 2e-4, 0.1, 0.0, [[-3.0, 3.0]; 3]);
    model.scene = scene([0.0; 3]);
    // A static ground, the old base now kinematic on a ball joint at the pivot.
    model.bodies[0].motion = Motion::Kinematic;
    model.bodies.push(body(
        "ground",
        Motion::Static,
        1.0,
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        Pose::IDENTITY,
    ));
    model.joints.push(Joint {
        name: "turntable".into(),
        kind: JointKind::Ball,
        parent: 2,
        child: 0,
        parent_frame: Pose {
            translation: [0.0, 0.0, 1.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        child_frame: Pose {
            translation: [0.0, 0.0, 1.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        limits: [[-3.0, 3.0]; 3],
    });
    if let Some(s) = model.scene.as_mut() {
        s.joint_tracks.push(JointTrack {
            joint: 1,
            times: vec![0.0, 1.0],
            values: vec![[0.0; 3], [0.3, 0.0, 0.0]],
        });
    }
    let mut world = World::new(&model, options(Integrator::BackwardEuler, 3)).unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..60 {
        world.step(1.0 / 60.0).unwrap();
        worst = worst.max(world.joint_error(0));
    }
    // The driven base turned by 0.3 rad about x at the pivot; the bob, carried along by the
    // joint, swings behind it (no gravity to bring it back) but stays attached.
    let base = world.body_pose(0);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        base.rotation[0],
        base.rotation[1],
        base.rotation[2],
        base.rotation[3],
    ));
    assert!((q.angle() - 0.3).abs() < 1e-9, "{}", q.angle());
    println!("bob on a driven base: joint error at most {worst:.2e} m");
    assert!(worst < 1e-6, "{worst}");
    let bob = Vector3::from(world.body_pose(1).translation);
    assert!(((bob - Vector3::new(0.0, 0.0, 1.0)).norm() - 0.1).abs() < 1e-6);
}

/// FNV-1a over the state rounded to 1e-10 m (m/s), so that the digest pins the algorithm
/// and not the last bits of a particular CPU's floating point.
fn digest(values: impl Iterator<Item = f64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in ((v * 1e10).round() as i64).to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

#[test]
fn golden_digest_pins_deterministic_stepping() {
    // 30 backward-Euler steps of the swung box; two worlds agree bit for bit, and the
    // rounded state matches the recorded digest (update it only for an intended change of
    // the mechanics, saying why in the commit).
    let model = swung_box();
    let run = || {
        let mut world = World::new(&model, Options::default()).unwrap();
        for _ in 0..30 {
            world.step(1.0 / 60.0).unwrap();
        }
        let x = world.particle_positions().to_vec();
        let v = world.particle_velocities().to_vec();
        (x, v)
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b, "stepping is not deterministic");
    let d = digest(a.0.iter().chain(&a.1).flat_map(|p| [p.x, p.y, p.z]));
    println!("golden digest {d:#018x}");
    assert_eq!(d, GOLDEN);
}

/// Recorded with the first version of the stepper (BE, direct, post-stabilised).
const GOLDEN: u64 = 0xdd84_268b_718b_b8e7;

#[test]
fn two_threads_step_like_one() {
    // 384 hexes: enough for the threaded FE evaluation; swing the box's suspension by
    // prescribing nothing, just gravity and the Rayleigh-damped fall into the springs.
    let (model, _, _) = hanging_box_n([16, 6, 4], 2.0e3);
    let run = |threads: usize| {
        let opts = Options {
            threads,
            ..Options::default()
        };
        let mut world = World::new(&model, opts).unwrap();
        for _ in 0..20 {
            world.step(1.0 / 60.0).unwrap();
        }
        world.particle_positions().to_vec()
    };
    let (one, two) = (run(1), run(2));
    let diff = one
        .iter()
        .zip(&two)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let sag = one
        .iter()
        .zip(&model.fe_bodies[0].nodes)
        .map(|(a, b)| (a - Vector3::from(*b)).norm())
        .fold(0.0, f64::max);
    println!("one vs two threads: largest difference {diff:.3e} m (sag {sag:.3e} m)");
    assert!(sag > 1e-7);
    assert!(diff < 1e-9 * sag.max(1e-3), "{diff}");
}
