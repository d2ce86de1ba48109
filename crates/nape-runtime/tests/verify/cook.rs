//! Cook's membrane (Cook 1974; the plane-stress benchmark of DESIGN §6): the tapered panel
//! with corners (0, 0), (48, 44), (48, 60), (0, 44), clamped at x = 0, a uniform shear
//! traction on the right edge summing to F = 1 per unit thickness, E = 1, ν = 1/3, plane
//! stress. Reference: the vertical displacement at the middle of the loaded edge, (48, 52),
//! tends to 23.96 (DESIGN §6); the standard bilinear quadrilateral (Q4, 2×2 Gauss points)
//! gives 11.85 on the 2 × 2 mesh and 23.92 on the 64 × 64 mesh (Bergan & Felippa 1985, as
//! tabulated in ENERCALC's verification case C-04). The top corner (48, 60) moves more: Q4
//! gives 23.83 there at 32 × 32 and 25.04 at 64 × 64 (printed below), so the point matters.
//!
//! Our elements are 3-D: the panel is a slab one element thick, an n × n mesh of the
//! quadrilateral (equal divisions of its edges) extruded along z, as hexes or as six Kuhn
//! tets per hex. Two settings:
//! - **plane strain with the equivalent material** (the main study): every node's u_z held,
//!   `E* = E (1 + 2ν) / (1 + ν)²`, `ν* = ν / (1 + ν)` (= 15/16 and 1/4), which is plane stress
//!   with (E, ν) exactly. The hex slab is then the Q4 element exactly (the problem is
//!   symmetric in z, the 2-point rule through the thickness integrates the constant exactly),
//!   so the published Q4 figures are checked digit for digit.
//! - **free faces**: the slab's z faces free, the true (E, ν), 0.1 thick: a thin 3-D plate,
//!   plane stress only approximately (one element through the thickness, u_z linear in z).
//!
//! Linear FEM: the kernels' rest stiffness (`Element::stiffness_block`) assembled and solved
//! here by a banded Cholesky factorization, the traction as consistent nodal loads (A/4 per
//! node of a rectangular face, A/3 of a triangle). One mesh is also solved through `World`
//! (corotated elements, clamp springs, the load as gravity on node masses, a load small
//! enough to be linear) and must agree with the linear solve.

use nalgebra::Point3;
use nape_format::{Anchor, Model, SpringKind};
use nape_runtime::fem::{ElementKind, Material};
use nape_runtime::{Integrator, Options, World};

use crate::statics::MixedMesh;
use nape_fixtures::lattice::{hex_corners, hex_to_tets};

const E: f64 = 1.0;
const NU: f64 = 1.0 / 3.0;
const REFERENCE: f64 = 23.96;
/// Traction on the loaded edge: F = 1 over its height 16, per unit thickness.
const TRACTION: f64 = 1.0 / 16.0;

/// The n × n slab of thickness `t`, hexes or Kuhn tets, node `(i, j, k)` at parameter
/// `(i / n, j / n)` of the quadrilateral and height `k t`.
fn membrane(kind: ElementKind, n: usize, t: f64) -> MixedMesh {
    let id = |i: usize, j: usize, k: usize| (j * (n + 1) + i) * 2 + k;
    let mut nodes = vec![Point3::origin(); 2 * (n + 1) * (n + 1)];
    for j in 0..=n {
        for i in 0..=n {
            let (s, r) = (i as f64 / n as f64, j as f64 / n as f64);
            for k in 0..2 {
                nodes[id(i, j, k)] =
                    Point3::new(48.0 * s, 44.0 * s + r * (44.0 - 28.0 * s), k as f64 * t);
            }
        }
    }
    let mut cells = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let hex = hex_corners(id, i, j, 0);
            match kind {
                ElementKind::Hex8 => cells.push((kind, hex.to_vec())),
                ElementKind::Tet4 => {
                    cells.extend(hex_to_tets(&hex, &nodes).into_iter().map(|c| (kind, c)))
                }
                ElementKind::Wedge6 => unreachable!("not studied"),
            }
        }
    }
    MixedMesh { nodes, cells }
}

/// Consistent nodal loads of the uniform y traction on the face x = 48.
fn edge_load(mesh: &MixedMesh) -> Vec<f64> {
    let mut f = vec![0.0; 3 * mesh.nodes.len()];
    for face in mesh.boundary_faces() {
        if face
            .nodes
            .iter()
            .all(|&v| (mesh.nodes[v].x - 48.0).abs() < 1e-9)
        {
            for &v in &face.nodes {
                f[3 * v + 1] += TRACTION * face.area / face.nodes.len() as f64;
            }
        }
    }
    f
}

/// The mean vertical displacement of the slab's nodes at (48, y).
fn u_y_at(mesh: &MixedMesh, u: &[f64], y: f64) -> f64 {
    let c: Vec<usize> = (0..mesh.nodes.len())
        .filter(|&v| (mesh.nodes[v].x - 48.0).abs() < 1e-9 && (mesh.nodes[v].y - y).abs() < 1e-9)
        .collect();
    assert_eq!(c.len(), 2);
    c.iter().map(|&v| u[3 * v + 1]).sum::<f64>() / c.len() as f64
}

#[derive(Clone, Copy)]
enum Setting {
    PlaneStrainEquivalent,
    FreeFaces,
}

/// The reference displacement: u_y at the middle of the loaded edge.
fn tip(mesh: &MixedMesh, u: &[f64]) -> f64 {
    u_y_at(mesh, u, 52.0)
}

/// The linear displacement u_y of the n × n mesh at the middle of the loaded edge and at the
/// top corner.
fn linear_tip(kind: ElementKind, n: usize, setting: Setting, t: f64) -> (f64, f64) {
    let mesh = membrane(kind, n, t);
    let (material, hold_z) = match setting {
        Setting::PlaneStrainEquivalent => (
            Material {
                youngs_modulus: E * (1.0 + 2.0 * NU) / (1.0 + NU).powi(2),
                poisson_ratio: NU / (1.0 + NU),
                density: 1.0,
            },
            true,
        ),
        Setting::FreeFaces => (
            Material {
                youngs_modulus: E,
                poisson_ratio: NU,
                density: 1.0,
            },
            false,
        ),
    };
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    for (v, p) in mesh.nodes.iter().enumerate() {
        for c in 0..3 {
            fixed[3 * v + c] = p.x.abs() < 1e-12 || (hold_z && c == 2);
        }
    }
    let u = mesh.solve_linear(&material, &fixed, &edge_load(&mesh));
    // Per unit thickness: the load above is the traction times the slab's thickness.
    (tip(&mesh, &u), u_y_at(&mesh, &u, 60.0))
}

#[test]
fn cooks_membrane_converges_to_the_plane_stress_reference() {
    let levels = [2usize, 4, 8, 16, 32, 64];
    println!(
        "Cook's membrane, u_y at (48, 52) (reference {REFERENCE}) and at the corner (48, 60); plane strain with E* = 15/16, nu* = 1/4 (= plane stress E = 1, nu = 1/3); free faces: slab 0.1 thick, E = 1, nu = 1/3"
    );
    println!(
        "{:>6} {:>9} {:>8} {:>9} {:>8} {:>10} {:>8} {:>12}",
        "mesh", "hex8", "error", "tet4", "error", "hex8 free", "error", "hex8 corner"
    );
    let err = |x: f64| (x - REFERENCE) / REFERENCE;
    let mut rows = Vec::new();
    for &n in &levels {
        let (hex, corner) = linear_tip(ElementKind::Hex8, n, Setting::PlaneStrainEquivalent, 1.0);
        let (tet, _) = linear_tip(ElementKind::Tet4, n, Setting::PlaneStrainEquivalent, 1.0);
        // The free-face slab has u_z unknowns too: stopped at 32 × 32 to keep the test short.
        let (free, _) = if n <= 32 {
            linear_tip(ElementKind::Hex8, n, Setting::FreeFaces, 0.1)
        } else {
            (f64::NAN, f64::NAN)
        };
        println!(
            "{:>6} {hex:>9.4} {:>7.2}% {tet:>9.4} {:>7.2}% {free:>10.4} {:>7.2}% {corner:>12.4}",
            format!("{n}x{n}"),
            100.0 * err(hex),
            100.0 * err(tet),
            100.0 * err(free),
        );
        rows.push((hex, tet, free));
    }
    // Observed orders from the last three levels (error ~ h^p).
    let order = |a: f64, b: f64, c: f64| ((b - a) / (c - b)).log2();
    let k = rows.len();
    let (p_hex, p_tet) = (
        order(rows[k - 3].0, rows[k - 2].0, rows[k - 1].0),
        order(rows[k - 3].1, rows[k - 2].1, rows[k - 1].1),
    );
    println!("observed orders (32 -> 64): hex8 {p_hex:.2}, tet4 {p_tet:.2}");
    // The hex slab is the Q4 element: the published coarse and fine values.
    assert!((rows[0].0 - 11.85).abs() < 0.006, "2x2 hex {}", rows[0].0);
    assert!((rows[5].0 - 23.92).abs() < 0.006, "64x64 hex {}", rows[5].0);
    // Both kinds converge monotonically from below (stiff elements), the error shrinking at
    // every refinement.
    for w in rows.windows(2) {
        assert!(
            w[0].0 < w[1].0 && w[1].0 < REFERENCE,
            "hex not monotone: {rows:?}"
        );
        assert!(
            w[0].1 < w[1].1 && w[1].1 < REFERENCE,
            "tet not monotone: {rows:?}"
        );
    }
    for w in rows[..5].windows(2) {
        assert!(
            w[0].2 < w[1].2 && w[1].2 < REFERENCE,
            "free slab not monotone: {rows:?}"
        );
    }
    let (hex, tet, free) = (rows[5].0, rows[5].1, rows[4].2);
    assert!(-err(hex) < 0.003, "finest hex {hex}");
    assert!(-err(tet) < 0.03, "finest tet {tet}");
    assert!(-err(free) < 0.01, "finest free-face slab {free}");
}

#[test]
fn cooks_membrane_through_world_matches_the_linear_solve() {
    // The free-face hex slab, 8 × 8, solved statically by stepping a World: clamp by stiff
    // zero-length springs (1e8, about 1e9 times the slab's stiffness) to the rest positions
    // of the x = 0 nodes, the edge load as gravity (g = 1 along y) on node masses equal to
    // the nodal loads (the other nodes 1e-9 of the mean load), scaled by 1e-6 so that the
    // corotated answer is the linear one to about u / L ≈ 5e-7. (With clamp springs of 1e6
    // the difference was 1.8e-6 at load scales 1e-6 and 1e-7 alike: the clamp's compliance.)
    let (n, t, scale) = (8, 0.1, 1e-6);
    let mesh = membrane(ElementKind::Hex8, n, t);
    let material = Material {
        youngs_modulus: E,
        poisson_ratio: NU,
        density: 1.0,
    };
    let load = edge_load(&mesh);
    let mut fe = mesh.fe_body(&material, 0.0, 0.0);
    let mean = load.iter().sum::<f64>() / mesh.nodes.len() as f64;
    for (v, m) in fe.node_masses.iter_mut().enumerate() {
        *m = scale * (load[3 * v + 1] + 1e-9 * mean);
    }
    let mut model = Model::default();
    model.fe_bodies.push(fe);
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
                .push(SpringKind::Constraint, [a, a + 1], 1e8, 0.0, 0.0);
        }
    }
    let options = Options {
        integrator: Integrator::BackwardEuler,
        newton_iterations: 5,
        newton_tolerance: 1e-20,
        gravity: Some([0.0, 1.0, 0.0]),
        ..Options::default()
    };
    let mut world = World::new(&model, options).unwrap();
    let tip_of = |world: &World| {
        let u: Vec<f64> = world
            .fe_nodes(0)
            .iter()
            .zip(&mesh.nodes)
            .flat_map(|(x, p)| [x.x - p.x, x.y - p.y, x.z - p.z])
            .collect();
        tip(&mesh, &u) / scale
    };
    let (mut previous, mut steps) = (0.0, 0);
    loop {
        world.zero_velocities();
        world.step(1e3).unwrap();
        steps += 1;
        let now = tip_of(&world);
        if (now - previous).abs() < 1e-12 * now.abs() || steps == 50 {
            break;
        }
        previous = now;
    }
    let through_world = tip_of(&world);
    let (linear, _) = linear_tip(ElementKind::Hex8, n, Setting::FreeFaces, t);
    let diff = (through_world - linear).abs() / linear;
    println!(
        "Cook's membrane hex8 8x8 free faces: World static solve {through_world:.8} ({steps} steps), linear solve {linear:.8}, relative difference {diff:.2e}"
    );
    assert!(diff < 1e-6, "{through_world} vs {linear}");
}
