//! `nape-skfem-bridge <OUT.json>`: writes the inputs and nape's answers of the scikit-fem
//! comparison (DESIGN §6: "same mesh, same load: static solution equal to scikit-fem's"),
//! which `tests/python/test_skfem.py` reads and solves again with scikit-fem.
//!
//! Each case is a box of 6 × 3 × 3 cells of 1 cm (hexes, or six Kuhn tets per cell), its
//! interior nodes moved off the lattice by up to 0.2 of a cell (so the hexes are not
//! parallelepipeds), the paper's muscle material (E = 50 MPa, ν = 0.4, ρ = 1060 kg/m³),
//! clamped at x = 0 (every dof of those nodes), loaded by a uniform body force ρ g. nape's
//! side: the rest stiffness of `nape_runtime::fem::Element` (2×2×2 Gauss points for hexes,
//! one point for tets) and the load `mᵢ g` with the kernel's row-sum lumped masses, which is
//! the consistent load `∫ Nᵢ ρ g dV` of a uniform body force; the linear system is solved by
//! a dense Cholesky factorization. The file holds the points, the cells in VTK node order,
//! the material, gravity, the clamp plane, the load vector and nape's displacements
//! (shortest round-trip floats). It also holds nape's Cook's membrane displacements on hex
//! slabs (plane strain with the plane-stress-equivalent material), which the test compares
//! with scikit-fem's plane-stress bilinear quadrilaterals on the same 2-D mesh. Exit 0 on success, 1 if the file cannot be written, 2 on
//! wrong usage.

use std::process::ExitCode;

use nalgebra::{DMatrix, DVector, Point3, Vector3};
use nape_fixtures::lattice::{hex_corners, hex_to_tets, lattice_hexes, lattice_nodes};
use nape_runtime::fem::{Element, ElementKind, Material};
use serde_json::json;

const MATERIAL: Material = Material {
    youngs_modulus: 50e6,
    poisson_ratio: 0.4,
    density: 1060.0,
};
const GRAVITY: [f64; 3] = [1.0, -2.0, -9.8];
const CELLS: [usize; 3] = [6, 3, 3];
const H: f64 = 0.01;

/// Deterministic numbers in [-1, 1) (SplitMix64).
fn next(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The jittered box mesh: points and cells (VTK order).
fn mesh(kind: ElementKind) -> (Vec<Point3<f64>>, Vec<Vec<usize>>) {
    let n = CELLS;
    let mut state = 5;
    let nodes: Vec<Point3<f64>> = lattice_nodes(n)
        .map(|[i, j, k]| {
            let mut p = Point3::new(i as f64 * H, j as f64 * H, k as f64 * H);
            let r = Vector3::new(next(&mut state), next(&mut state), next(&mut state));
            if i > 0 && i < n[0] && j > 0 && j < n[1] && k > 0 && k < n[2] {
                p += r * (0.2 * H);
            }
            p
        })
        .collect();
    let mut cells = Vec::new();
    for (_, hex) in lattice_hexes(n) {
        match kind {
            ElementKind::Tet4 => cells.extend(hex_to_tets(&hex, &nodes)),
            _ => cells.push(hex.to_vec()),
        }
    }
    (nodes, cells)
}

/// The rest stiffness of a mesh of one kind (kernels' blocks) and its lumped masses.
fn assemble(
    kind: ElementKind,
    nodes: &[Point3<f64>],
    cells: &[Vec<usize>],
    material: &Material,
) -> Result<(DMatrix<f64>, Vec<f64>), String> {
    let ndof = 3 * nodes.len();
    let mut k = DMatrix::zeros(ndof, ndof);
    let mut masses = vec![0.0; nodes.len()];
    for c in cells {
        let p: Vec<_> = c.iter().map(|&v| nodes[v]).collect();
        let e = Element::new(kind, &p, material).map_err(|e| e.to_string())?;
        for (a, &va) in c.iter().enumerate() {
            masses[va] += e.lumped_masses()[a];
            for (b, &vb) in c.iter().enumerate() {
                let mut view = k.fixed_view_mut::<3, 3>(3 * va, 3 * vb);
                view += e.stiffness_block(a, b);
            }
        }
    }
    Ok((k, masses))
}

/// `K u = f` with the `fixed` dofs held at zero, by dense Cholesky.
fn solve(k: &DMatrix<f64>, f: &[f64], fixed: impl Fn(usize) -> bool) -> Result<Vec<f64>, String> {
    let free: Vec<usize> = (0..f.len()).filter(|&d| !fixed(d)).collect();
    let kr = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let fr = DVector::from_fn(free.len(), |i, _| f[free[i]]);
    let ur = kr
        .cholesky()
        .ok_or("the stiffness is not positive definite")?
        .solve(&fr);
    let mut u = vec![0.0; f.len()];
    for (i, &d) in free.iter().enumerate() {
        u[d] = ur[i];
    }
    Ok(u)
}

/// Cook's membrane (see `crates/nape-runtime/tests/verify/cook.rs`) as an n × n hex slab one
/// unit thick, plane strain with the plane-stress-equivalent material of E = 1, ν = 1/3
/// (E* = 15/16, ν* = 1/4, every u_z held), clamped at x = 0, the shear traction 1/16 on the
/// face x = 48 as consistent nodal loads: nape's u_y at the middle of the loaded edge
/// (48, 52) and at the top corner (48, 60).
fn cook(n: usize) -> Result<(f64, f64), String> {
    let id = |i: usize, j: usize, k: usize| (j * (n + 1) + i) * 2 + k;
    let mut nodes = vec![Point3::origin(); 2 * (n + 1) * (n + 1)];
    for j in 0..=n {
        for i in 0..=n {
            let (s, r) = (i as f64 / n as f64, j as f64 / n as f64);
            for k in 0..2 {
                nodes[id(i, j, k)] =
                    Point3::new(48.0 * s, 44.0 * s + r * (44.0 - 28.0 * s), k as f64);
            }
        }
    }
    let mut cells = Vec::new();
    for j in 0..n {
        for i in 0..n {
            cells.push(hex_corners(id, i, j, 0).to_vec());
        }
    }
    let material = Material {
        youngs_modulus: 15.0 / 16.0,
        poisson_ratio: 0.25,
        density: 1.0,
    };
    let (k, _) = assemble(ElementKind::Hex8, &nodes, &cells, &material)?;
    let mut f = vec![0.0; 3 * nodes.len()];
    // Each rectangle of the loaded face, 16/n by 1, gives a quarter of its load to a corner.
    for j in 0..n {
        for (jj, kk) in [(j, 0), (j + 1, 0), (j, 1), (j + 1, 1)] {
            f[3 * id(n, jj, kk) + 1] += (1.0 / 16.0) * (16.0 / n as f64) / 4.0;
        }
    }
    let u = solve(&k, &f, |d| nodes[d / 3].x == 0.0 || d % 3 == 2)?;
    let at = |j: usize| (u[3 * id(n, j, 0) + 1] + u[3 * id(n, j, 1) + 1]) / 2.0;
    Ok((at(n / 2), at(n)))
}

fn run(out: &str) -> Result<(), String> {
    let mut cases = Vec::new();
    for (name, kind, cell_type) in [
        ("tet4", ElementKind::Tet4, "tetra"),
        ("hex8", ElementKind::Hex8, "hexahedron"),
    ] {
        let (nodes, cells) = mesh(kind);
        let (k, masses) = assemble(kind, &nodes, &cells, &MATERIAL)?;
        // A uniform body force: the lumped (row-sum) masses times g are its consistent load.
        let f: Vec<f64> = (0..k.nrows())
            .map(|d| masses[d / 3] * GRAVITY[d % 3])
            .collect();
        let u = solve(&k, &f, |d| nodes[d / 3].x == 0.0)?;
        cases.push(json!({
            "name": name,
            "cell_type": cell_type,
            "points": nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
            "cells": cells,
            "youngs_modulus": MATERIAL.youngs_modulus,
            "poisson_ratio": MATERIAL.poisson_ratio,
            "density": MATERIAL.density,
            "gravity": GRAVITY,
            "clamped_x": 0.0,
            "load": f.chunks(3).collect::<Vec<_>>(),
            "displacement": u.chunks(3).collect::<Vec<_>>(),
        }));
    }
    let mut membrane = Vec::new();
    for n in [2, 4, 8, 16] {
        let (middle, corner) = cook(n)?;
        membrane.push(json!({ "n": n, "u_y_middle": middle, "u_y_corner": corner }));
    }
    let text = serde_json::to_string_pretty(&json!({ "cases": cases, "cook": membrane }))
        .map_err(|e| e.to_string())?;
    // Written to a temporary file beside the output and renamed into place.
    let partial = format!("{out}.partial");
    std::fs::write(&partial, text).map_err(|e| format!("{partial}: {e}"))?;
    std::fs::rename(&partial, out).map_err(|e| format!("{out}: {e}"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [out] = args.as_slice() else {
        eprintln!("usage: nape-skfem-bridge <OUT.json>");
        return ExitCode::from(2);
    };
    match run(out) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nape-skfem-bridge: {e}");
            ExitCode::from(1)
        }
    }
}
