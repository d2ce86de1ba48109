//! The FE patch test through [`World`]: a mixed mesh of hexes, wedges and tets (conforming:
//! hexes meet wedges on quads, wedges meet tets on triangles), its interior nodes moved off
//! the lattice, every boundary node tied by a zero-length spring to a fixed world anchor, no
//! gravity. The anchors are placed so that the linear field `x*(X) = Q (I + ε) X + b`
//! (ε symmetric, Q a rotation) is an equilibrium of the discrete problem: anchor `i` sits at
//! `x*ᵢ + Q tᵢ / k`, where `tᵢ = Σ_faces σ n A / (face nodes)` is the consistent traction load
//! of the uniform stress `σ = λ tr ε I + 2 μ ε` on the node's flat boundary faces (computed
//! from the face areas, independently of the element integration). The interior nodes carry
//! no load. The world starts at rest at the rest shape and is stepped to its static
//! equilibrium (backward Euler with a step of 1 s, which makes each step a Newton solve of the
//! static problem, velocities zeroed in between); the springs make that equilibrium unique,
//! so every node, interior ones included, must land on the linear field: for `Q = I` that is
//! the patch test of linear FEM, for a large `Q` the corotated elements must reproduce the
//! rotated field as well.

use nalgebra::{Matrix3, Point3, Vector3};
use nape_format::{Anchor, Model, SpringKind};
use nape_runtime::fem::{ElementKind, Material};
use nape_runtime::{Integrator, Options, World};

use crate::common::{MUSCLE, Rng, rotation};
use crate::statics::MixedMesh;
use nape_fixtures::lattice::{hex_to_tets, hex_to_wedges, lattice_hexes, lattice_nodes};

const H: f64 = 0.01;
const K_SPRING: f64 = 2.0e3;

/// A 5 × 4 × 4 lattice of 1 cm cells: columns `i < 2` hexes in layers `k < 3`, columns
/// `i ≥ 2` two wedges per cell in layers `k < 3` and six tets per cell in the top layer; the
/// cells `i < 2, k = 3` are left out (an L-shaped patch). Returns the mesh and, per node,
/// whether it is interior; interior nodes are moved by up to 0.25 h.
fn mixed_patch() -> (MixedMesh, Vec<bool>) {
    let n = [5usize, 4, 4];
    let nodes: Vec<_> = lattice_nodes(n)
        .map(|[i, j, k]| Point3::new(i as f64 * H, j as f64 * H, k as f64 * H))
        .collect();
    let mut cells = Vec::new();
    for ([i, _, k], hex) in lattice_hexes(n) {
        match (i < 2, k < 3) {
            (true, true) => cells.push((ElementKind::Hex8, hex.to_vec())),
            (true, false) => {}
            (false, true) => {
                for w in hex_to_wedges(&hex) {
                    cells.push((ElementKind::Wedge6, w));
                }
            }
            (false, false) => {
                for t in hex_to_tets(&hex, &nodes) {
                    cells.push((ElementKind::Tet4, t));
                }
            }
        }
    }
    // Drop the lattice nodes no cell uses, renumbering the rest in order.
    let mut used = vec![false; nodes.len()];
    for (_, c) in &cells {
        for &v in c {
            used[v] = true;
        }
    }
    let mut new_id = vec![usize::MAX; nodes.len()];
    let mut kept = Vec::new();
    for (v, p) in nodes.iter().enumerate() {
        if used[v] {
            new_id[v] = kept.len();
            kept.push(*p);
        }
    }
    for (_, c) in &mut cells {
        for v in c.iter_mut() {
            *v = new_id[*v];
        }
    }
    let mut mesh = MixedMesh { nodes: kept, cells };
    let mut interior = vec![true; mesh.nodes.len()];
    for f in mesh.boundary_faces() {
        for v in f.nodes {
            interior[v] = false;
        }
    }
    let mut rng = Rng(11);
    for (p, &inner) in mesh.nodes.iter_mut().zip(&interior) {
        let r = rng.vector();
        if inner {
            *p += r * (0.25 * H);
        }
    }
    (mesh, interior)
}

/// The largest node distance from the linear field after the static solve, relative to the
/// largest displacement of the field, and the number of steps taken.
fn patch_error(q: Matrix3<f64>) -> (f64, f64) {
    let (mesh, interior) = mixed_patch();
    let eps = Matrix3::new(
        1.0e-3, 0.3e-3, -0.2e-3, 0.3e-3, -0.5e-3, 0.6e-3, -0.2e-3, 0.6e-3, 0.8e-3,
    );
    let b = Vector3::new(1e-3, -2e-3, 5e-4);
    let target: Vec<Vector3<f64>> = mesh
        .nodes
        .iter()
        .map(|p| q * (p.coords + eps * p.coords) + b)
        .collect();
    let material: Material = MUSCLE;
    let (lambda, mu) = material.lame();
    let sigma = Matrix3::identity() * (lambda * eps.trace()) + eps * (2.0 * mu);
    let mut traction = vec![Vector3::zeros(); mesh.nodes.len()];
    for f in mesh.boundary_faces() {
        let share = f.area / f.nodes.len() as f64;
        for &v in &f.nodes {
            traction[v] += sigma * f.normal * share;
        }
    }
    let mut model = Model::default();
    model.fe_bodies.push(mesh.fe_body(&material, 0.0, 0.0));
    for v in 0..mesh.nodes.len() {
        if interior[v] {
            continue;
        }
        let a = model.anchors.len() as u32;
        let anchor = target[v] + q * traction[v] / K_SPRING;
        model.anchors.push(Anchor::FeNode {
            fe_body: 0,
            node: v as u32,
        });
        model.anchors.push(Anchor::World {
            point: anchor.into(),
        });
        model
            .springs
            .push(SpringKind::Constraint, [a, a + 1], K_SPRING, 0.0, 0.0);
    }
    let options = Options {
        integrator: Integrator::BackwardEuler,
        newton_iterations: 30,
        newton_tolerance: 1e-15,
        gravity: Some([0.0; 3]),
        ..Options::default()
    };
    let mut world = World::new(&model, options).unwrap();
    let scale = target
        .iter()
        .zip(&mesh.nodes)
        .map(|(t, p)| (t - p.coords).norm())
        .fold(0.0, f64::max);
    let error = |world: &World| {
        world
            .fe_nodes(0)
            .iter()
            .zip(&target)
            .map(|(x, t)| (x - t).norm())
            .fold(0.0, f64::max)
            / scale
    };
    let mut steps = 0;
    let mut err = f64::INFINITY;
    while steps < 40 && err > 1e-12 {
        world.zero_velocities();
        let r = world.step(1.0).unwrap();
        assert_eq!(r.inverted_elements, 0);
        steps += 1;
        err = error(&world);
    }
    // The interior nodes alone: the part the patch test is about.
    let inner = world
        .fe_nodes(0)
        .iter()
        .zip(&target)
        .zip(&interior)
        .filter(|(_, i)| **i)
        .map(|((x, t), _)| (x - t).norm())
        .fold(0.0, f64::max)
        / scale;
    let counts = ElementKind::ALL.map(|k| mesh.cells.iter().filter(|(c, _)| *c == k).count());
    println!(
        "patch through World ({} nodes, {} interior; tets {}, wedges {}, hexes {}), rotation {:.2} rad: {steps} steps, node error {err:.2e}, interior {inner:.2e} of the largest displacement {scale:.3e} m",
        mesh.nodes.len(),
        interior.iter().filter(|i| **i).count(),
        counts[0],
        counts[1],
        counts[2],
        nalgebra::Rotation3::from_matrix(&q).angle(),
    );
    (err, steps as f64)
}

#[test]
fn a_mixed_mesh_held_by_springs_reproduces_a_linear_field_through_world() {
    let (mesh, interior) = mixed_patch();
    // Conforming: the only faces used once are on the outer surface of the L-shape, so the
    // count of interior nodes is the lattice's (3 × (2 + 2 + 3 + 3)).
    assert_eq!(interior.iter().filter(|i| **i).count(), 30);
    for f in mesh.boundary_faces() {
        let on_plane = (0..3).any(|c| {
            let v0 = mesh.nodes[f.nodes[0]][c];
            f.nodes
                .iter()
                .all(|&v| (mesh.nodes[v][c] - v0).abs() < 1e-15)
                && ((v0 / H).round() * H - v0).abs() < 1e-15
        });
        assert!(
            on_plane,
            "boundary face {:?} is not on the outer surface",
            f.nodes
        );
    }
    let (err, _) = patch_error(Matrix3::identity());
    assert!(err < 1e-9, "linear field not reproduced: {err:e}");
    let (err, _) = patch_error(rotation(Vector3::new(0.3, -1.0, 0.5), 0.6));
    assert!(err < 1e-9, "rotated linear field not reproduced: {err:e}");
}
