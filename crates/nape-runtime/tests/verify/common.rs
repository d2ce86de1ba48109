//! Test support: structured box meshes of each element kind (on `nape_fixtures::lattice`), global assembly into dense
//! nalgebra matrices, reference elements and random rotations.

use nalgebra::{DMatrix, DVector, Matrix3, Point3, Rotation3, Unit, Vector3};
use nape_fixtures::lattice::{hex_to_tets, hex_to_wedges, lattice_hexes, lattice_nodes};
use nape_runtime::fem::{Element, ElementEval, ElementKind, Material, Tangent};

pub const MUSCLE: Material = Material {
    youngs_modulus: 50e6,
    poisson_ratio: 0.4,
    density: 1060.0,
};

/// A mesh: node positions and cells (VTK order).
pub struct Mesh {
    pub kind: ElementKind,
    pub nodes: Vec<Point3<f64>>,
    pub cells: Vec<Vec<usize>>,
}

/// Deterministic pseudo-random numbers in [-1, 1) (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    pub fn vector(&mut self) -> Vector3<f64> {
        Vector3::new(self.next(), self.next(), self.next())
    }
}

/// The local faces of a kind, node lists in VTK local numbering.
pub fn local_faces(kind: ElementKind) -> &'static [&'static [usize]] {
    match kind {
        ElementKind::Tet4 => &[&[0, 1, 2], &[0, 1, 3], &[1, 2, 3], &[0, 2, 3]],
        ElementKind::Wedge6 => &[
            &[0, 1, 2],
            &[3, 4, 5],
            &[0, 1, 4, 3],
            &[1, 2, 5, 4],
            &[2, 0, 3, 5],
        ],
        ElementKind::Hex8 => &[
            &[0, 1, 2, 3],
            &[4, 5, 6, 7],
            &[0, 1, 5, 4],
            &[1, 2, 6, 5],
            &[2, 3, 7, 6],
            &[3, 0, 4, 7],
        ],
    }
}

/// A box `[0, size]` split into `n` hexahedra per axis, each one a hex, two wedges or six
/// tets (Kuhn's conforming split around the diagonal 0-6); interior nodes moved by up to
/// `jitter` times the smallest cell size (boundary nodes stay on the box).
pub fn box_mesh(kind: ElementKind, n: [usize; 3], size: [f64; 3], jitter: f64) -> Mesh {
    let h = [
        size[0] / n[0] as f64,
        size[1] / n[1] as f64,
        size[2] / n[2] as f64,
    ];
    let mut rng = Rng(7);
    let hmin = h.iter().copied().fold(f64::INFINITY, f64::min);
    let nodes: Vec<Point3<f64>> = lattice_nodes(n)
        .map(|[i, j, k]| {
            let mut p = Point3::new(i as f64 * h[0], j as f64 * h[1], k as f64 * h[2]);
            let interior = i > 0 && i < n[0] && j > 0 && j < n[1] && k > 0 && k < n[2];
            let r = rng.vector();
            if interior {
                p += r * (jitter * hmin);
            }
            p
        })
        .collect();
    let mut cells = Vec::new();
    for (_, hex) in lattice_hexes(n) {
        match kind {
            ElementKind::Hex8 => cells.push(hex.to_vec()),
            ElementKind::Wedge6 => cells.extend(hex_to_wedges(&hex)),
            ElementKind::Tet4 => cells.extend(hex_to_tets(&hex, &nodes)),
        }
    }
    Mesh { kind, nodes, cells }
}

impl Mesh {
    pub fn elements(&self, material: &Material) -> Vec<Element> {
        self.cells
            .iter()
            .map(|c| {
                let p: Vec<_> = c.iter().map(|&v| self.nodes[v]).collect();
                Element::new(self.kind, &p, material).expect("valid element")
            })
            .collect()
    }

    pub fn gather(&self, cell: usize, x: &[Point3<f64>]) -> Vec<Point3<f64>> {
        self.cells[cell].iter().map(|&v| x[v]).collect()
    }

    /// Boundary faces (node lists) with their outward unit normal and area: faces used by one
    /// cell only.
    pub fn boundary_faces(&self) -> Vec<(Vec<usize>, Vector3<f64>, f64)> {
        let local = local_faces(self.kind);
        let mut count = std::collections::BTreeMap::<Vec<usize>, (usize, Vec<usize>, usize)>::new();
        for (ci, c) in self.cells.iter().enumerate() {
            for f in local {
                let nodes: Vec<usize> = f.iter().map(|&l| c[l]).collect();
                let mut key = nodes.clone();
                key.sort_unstable();
                count.entry(key).or_insert((0, nodes, ci)).0 += 1;
            }
        }
        count
            .into_values()
            .filter(|(n, _, _)| *n == 1)
            .map(|(_, nodes, cell)| {
                let p: Vec<_> = nodes.iter().map(|&v| self.nodes[v]).collect();
                // Planar polygon: area vector by the shoelace sum.
                let mut a = Vector3::zeros();
                for i in 0..p.len() {
                    a += p[i].coords.cross(&p[(i + 1) % p.len()].coords) * 0.5;
                }
                let centre: Vector3<f64> = self.cells[cell]
                    .iter()
                    .map(|&v| self.nodes[v].coords)
                    .sum::<Vector3<f64>>()
                    / self.cells[cell].len() as f64;
                let fc: Vector3<f64> =
                    p.iter().map(|q| q.coords).sum::<Vector3<f64>>() / p.len() as f64;
                let area = a.norm();
                let mut n = a / area;
                if n.dot(&(fc - centre)) < 0.0 {
                    n = -n;
                }
                (nodes, n, area)
            })
            .collect()
    }
}

/// Corotated (or plain linear) internal forces of a mesh at positions `x`.
pub fn internal_forces(
    mesh: &Mesh,
    elements: &[Element],
    x: &[Point3<f64>],
    corotated: bool,
) -> Vec<Vector3<f64>> {
    let mut f = vec![Vector3::zeros(); x.len()];
    let mut eval = ElementEval::default();
    let mut lin = [Vector3::zeros(); 8];
    for (c, e) in elements.iter().enumerate() {
        let xe = mesh.gather(c, x);
        let fe: &[Vector3<f64>] = if corotated {
            e.corotated(&xe, Tangent::None, &mut eval);
            &eval.forces
        } else {
            e.linear_force(&xe, &mut lin);
            &lin
        };
        for (l, &v) in mesh.cells[c].iter().enumerate() {
            f[v] += fe[l];
        }
    }
    f
}

/// Dense global stiffness (rest stiffness, 3 dofs per node).
pub fn dense_stiffness(mesh: &Mesh, elements: &[Element]) -> DMatrix<f64> {
    let n = mesh.nodes.len() * 3;
    let mut k = DMatrix::zeros(n, n);
    for (c, e) in elements.iter().enumerate() {
        let cell = &mesh.cells[c];
        for (a, &va) in cell.iter().enumerate() {
            for (b, &vb) in cell.iter().enumerate() {
                let blk = e.stiffness_block(a, b);
                let mut view = k.fixed_view_mut::<3, 3>(3 * va, 3 * vb);
                view += blk;
            }
        }
    }
    k
}

/// Lumped nodal masses of a mesh.
pub fn lumped_masses(mesh: &Mesh, elements: &[Element]) -> Vec<f64> {
    let mut m = vec![0.0; mesh.nodes.len()];
    for (c, e) in elements.iter().enumerate() {
        for (l, &v) in mesh.cells[c].iter().enumerate() {
            m[v] += e.lumped_masses()[l];
        }
    }
    m
}

/// Reduces a system to the free dofs.
pub fn restrict(
    k: &DMatrix<f64>,
    f: &DVector<f64>,
    free: &[usize],
) -> (DMatrix<f64>, DVector<f64>) {
    let kr = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let fr = DVector::from_fn(free.len(), |i, _| f[free[i]]);
    (kr, fr)
}

/// A random rotation from an axis and an angle in [0, max_angle].
pub fn rotation(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let axis = if axis.norm() < 1e-6 {
        Vector3::z()
    } else {
        axis
    };
    Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle).into_inner()
}

/// The reference element of `kind` with unit-ish size, each node moved by `jitter`
/// (a generic valid shape), scaled by `scale` metres.
pub fn reference_element(
    kind: ElementKind,
    rng: &mut Rng,
    jitter: f64,
    scale: f64,
) -> Vec<Point3<f64>> {
    let base: Vec<[f64; 3]> = match kind {
        ElementKind::Tet4 => vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        ElementKind::Wedge6 => vec![
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 1.0],
            [1.0, 0.0, 1.0],
        ],
        ElementKind::Hex8 => vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ],
    };
    base.into_iter()
        .map(|p| Point3::from((Vector3::from(p) + rng.vector() * jitter) * scale))
        .collect()
}
