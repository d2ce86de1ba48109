//! Time per `World::step` (backward Euler, one linearized solve, direct factorization) on
//! procedural muscle slabs of growing resolution: a hexahedral slab 60 × 20 × 5 mm split
//! into `n × n/3 × 2` hexes, tied at one end to a static base and at the other to a
//! kinematic body that swings it, under gravity; and, if `NAPE_BENCH_MODEL` names a baked
//! `.nape` file, on that model's scene at dt = 1/60 s.

use criterion::{Criterion, criterion_group, criterion_main};
use nape_format::{
    Anchor, Body, ElementKind, FeBody, Joint, JointKind, JointTrack, Material, Model, Motion, Pose,
    Scene, SpringKind,
};
use nape_runtime::{Options, World};
use std::hint::black_box;

fn body(name: &str, motion: Motion, origin: [f64; 3]) -> Body {
    Body {
        name: name.into(),
        role: name.into(),
        motion,
        mass: 1.0,
        com: [0.0; 3],
        inertia: [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0],
        rest_pose: Pose {
            translation: origin,
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        surface_vertices: Vec::new(),
        surface_triangles: Vec::new(),
    }
}

fn slab(n: usize) -> Model {
    let (nx, ny, nz) = (n, (n / 3).max(1), 2usize);
    let (lx, ly, lz) = (0.06, 0.02, 0.005);
    let id = |i: usize, j: usize, k: usize| (k * (ny + 1) + j) * (nx + 1) + i;
    let mut nodes = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                nodes.push([
                    lx * i as f64 / nx as f64,
                    ly * j as f64 / ny as f64,
                    lz * k as f64 / nz as f64,
                ]);
            }
        }
    }
    let mut connectivity = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                for (a, b, c) in [
                    (i, j, k),
                    (i + 1, j, k),
                    (i + 1, j + 1, k),
                    (i, j + 1, k),
                    (i, j, k + 1),
                    (i + 1, j, k + 1),
                    (i + 1, j + 1, k + 1),
                    (i, j + 1, k + 1),
                ] {
                    connectivity.push(id(a, b, c) as u32);
                }
            }
        }
    }
    let elements = nx * ny * nz;
    let volume = lx * ly * lz / elements as f64;
    let density = 1060.0;
    let mut node_masses = vec![0.0; nodes.len()];
    for &c in &connectivity {
        node_masses[c as usize] += density * volume / 8.0;
    }
    let mut model = Model::default();
    model.bodies.push(body("base", Motion::Static, [0.0; 3]));
    model
        .bodies
        .push(body("arm", Motion::Kinematic, [lx, ly / 2.0, 0.0]));
    model.joints.push(Joint {
        name: "swing".into(),
        kind: JointKind::Ball,
        parent: 0,
        child: 1,
        parent_frame: Pose {
            translation: [lx, ly / 2.0, 0.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        child_frame: Pose::IDENTITY,
        limits: [[-1.0, 1.0]; 3],
    });
    for (i, p) in nodes.iter().enumerate() {
        let end = if p[0] == 0.0 {
            Some((0, [p[0], p[1], p[2]]))
        } else if (p[0] - lx).abs() < 1e-12 {
            Some((1, [0.0, p[1] - ly / 2.0, p[2]]))
        } else {
            None
        };
        if let Some((b, point)) = end {
            let a = model.anchors.len() as u32;
            model.anchors.push(Anchor::FeNode {
                fe_body: 0,
                node: i as u32,
            });
            model.anchors.push(Anchor::Rigid { body: b, point });
            model
                .springs
                .push(SpringKind::Constraint, [a, a + 1], 2.0e3, 0.0, 0.0);
        }
    }
    model.fe_bodies.push(FeBody {
        name: "slab".into(),
        nodes,
        node_masses,
        element_kinds: vec![ElementKind::Hex8; elements],
        connectivity,
        rest_volumes: vec![volume; elements],
        material: Material {
            youngs_modulus: 50e6,
            poisson_ratio: 0.4,
            density,
            rayleigh_alpha: 2.0,
            rayleigh_beta: 0.001,
        },
    });
    model.scene = Some(Scene {
        name: "swing".into(),
        duration: 1.0,
        gravity: [0.0, 0.0, -9.8],
        roi_z: [-1.0, 1.0],
        joint_tracks: vec![JointTrack {
            joint: 0,
            times: vec![0.0, 1.0],
            values: vec![[0.0; 3], [0.5, 0.0, 0.3]],
        }],
        activation_tracks: Vec::new(),
    });
    model
}

fn bench(c: &mut Criterion) {
    let options = Options {
        end_of_step_evaluation: false,
        ..Options::default()
    };
    for n in [12usize, 24, 48] {
        let model = slab(n);
        let mut world = World::new(&model, options).expect("valid slab");
        let dofs = world.dofs();
        c.bench_function(&format!("step_slab_{dofs}_dofs"), |b| {
            b.iter(|| black_box(world.step(1.0 / 240.0).expect("step")))
        });
    }
    if let Ok(path) = std::env::var("NAPE_BENCH_MODEL") {
        let model = nape_format::read_file(std::path::Path::new(&path)).expect("readable model");
        let mut world = World::new(&model, options).expect("steppable model");
        c.bench_function("step_baked_model", |b| {
            b.iter(|| black_box(world.step(1.0 / 60.0).expect("step")))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
