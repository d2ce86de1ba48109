//! Support for the static verification problems (`patch_world`, `cook`, `fe_energy`): meshes
//! that mix element kinds, their boundary faces, a banded Cholesky solve of the linear
//! static problem `K u = f` assembled from the kernels' rest stiffness, and the baked-model
//! FE body of a mesh.

use nalgebra::{Point3, Vector3};
use nape_format::{ElementKind as FormatKind, FeBody};
use nape_runtime::fem::{Element, ElementKind, Material};

use crate::common::local_faces;

/// A mesh whose cells may be of different kinds (VTK node order).
pub struct MixedMesh {
    pub nodes: Vec<Point3<f64>>,
    pub cells: Vec<(ElementKind, Vec<usize>)>,
}

/// A boundary face: its nodes, outward unit normal and area (planar faces assumed).
pub struct Face {
    pub nodes: Vec<usize>,
    pub normal: Vector3<f64>,
    pub area: f64,
}

impl MixedMesh {
    pub fn elements(&self, material: &Material) -> Vec<Element> {
        self.cells
            .iter()
            .map(|(kind, c)| {
                let p: Vec<_> = c.iter().map(|&v| self.nodes[v]).collect();
                Element::new(*kind, &p, material).expect("valid element")
            })
            .collect()
    }

    /// Faces used by exactly one cell (a quad shared by a hex and a wedge, or a triangle
    /// shared by a wedge and a tet, is interior), in a deterministic order.
    pub fn boundary_faces(&self) -> Vec<Face> {
        let mut count = std::collections::BTreeMap::<Vec<usize>, (usize, Vec<usize>, usize)>::new();
        for (ci, (kind, c)) in self.cells.iter().enumerate() {
            for f in local_faces(*kind) {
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
                let mut a = Vector3::zeros();
                for i in 0..p.len() {
                    a += p[i].coords.cross(&p[(i + 1) % p.len()].coords) * 0.5;
                }
                let c = &self.cells[cell].1;
                let centre: Vector3<f64> = c
                    .iter()
                    .map(|&v| self.nodes[v].coords)
                    .sum::<Vector3<f64>>()
                    / c.len() as f64;
                let fc: Vector3<f64> =
                    p.iter().map(|q| q.coords).sum::<Vector3<f64>>() / p.len() as f64;
                let area = a.norm();
                let mut normal = a / area;
                if normal.dot(&(fc - centre)) < 0.0 {
                    normal = -normal;
                }
                Face {
                    nodes,
                    normal,
                    area,
                }
            })
            .collect()
    }

    /// The baked-model FE body of this mesh: the kernels' lumped masses and rest volumes.
    pub fn fe_body(&self, material: &Material, alpha: f64, beta: f64) -> FeBody {
        let elements = self.elements(material);
        let mut masses = vec![0.0; self.nodes.len()];
        for (e, (_, c)) in elements.iter().zip(&self.cells) {
            for (l, &v) in c.iter().enumerate() {
                masses[v] += e.lumped_masses()[l];
            }
        }
        FeBody {
            name: "mesh".into(),
            nodes: self.nodes.iter().map(|p| [p.x, p.y, p.z]).collect(),
            node_masses: masses,
            element_kinds: self
                .cells
                .iter()
                .map(|(k, _)| match k {
                    ElementKind::Tet4 => FormatKind::Tet4,
                    ElementKind::Wedge6 => FormatKind::Wedge6,
                    ElementKind::Hex8 => FormatKind::Hex8,
                })
                .collect(),
            connectivity: self
                .cells
                .iter()
                .flat_map(|(_, c)| c.iter().map(|&v| v as u32))
                .collect(),
            rest_volumes: elements.iter().map(|e| e.volume()).collect(),
            material: nape_format::Material {
                youngs_modulus: material.youngs_modulus,
                poisson_ratio: material.poisson_ratio,
                density: material.density,
                rayleigh_alpha: alpha,
                rayleigh_beta: beta,
            },
        }
    }

    /// The linear static solution `K u = f` (rest stiffness of the kernels, 3 dofs per node,
    /// `fixed` dofs held at zero), by a banded Cholesky factorization over the free dofs in
    /// node order.
    pub fn solve_linear(&self, material: &Material, fixed: &[bool], load: &[f64]) -> Vec<f64> {
        let elements = self.elements(material);
        let ndof = 3 * self.nodes.len();
        assert_eq!(fixed.len(), ndof);
        let mut reduced = vec![usize::MAX; ndof];
        let mut free = Vec::new();
        for d in 0..ndof {
            if !fixed[d] {
                reduced[d] = free.len();
                free.push(d);
            }
        }
        let mut b = 0;
        for (_, c) in &self.cells {
            let dofs: Vec<usize> = c
                .iter()
                .flat_map(|&v| (0..3).map(move |r| 3 * v + r))
                .filter(|&d| !fixed[d])
                .map(|d| reduced[d])
                .collect();
            if let (Some(lo), Some(hi)) = (dofs.iter().min(), dofs.iter().max()) {
                b = b.max(hi - lo);
            }
        }
        let mut band = Band::new(free.len(), b);
        for (e, (_, c)) in elements.iter().zip(&self.cells) {
            for (la, &va) in c.iter().enumerate() {
                for (lb, &vb) in c.iter().enumerate() {
                    let blk = e.stiffness_block(la, lb);
                    for r in 0..3 {
                        for s in 0..3 {
                            let (p, q) = (3 * va + r, 3 * vb + s);
                            if fixed[p] || fixed[q] {
                                continue;
                            }
                            let (p, q) = (reduced[p], reduced[q]);
                            if p >= q {
                                *band.get(p, q) += blk[(r, s)];
                            }
                        }
                    }
                }
            }
        }
        band.factor();
        let mut rhs: Vec<f64> = free.iter().map(|&d| load[d]).collect();
        band.solve(&mut rhs);
        let mut u = vec![0.0; ndof];
        for (i, &d) in free.iter().enumerate() {
            u[d] = rhs[i];
        }
        u
    }
}

/// A symmetric positive definite band matrix (lower band stored), factored in place by
/// Cholesky.
pub struct Band {
    n: usize,
    b: usize,
    a: Vec<f64>,
}

impl Band {
    pub fn new(n: usize, b: usize) -> Band {
        Band {
            n,
            b,
            a: vec![0.0; n * (b + 1)],
        }
    }

    pub fn get(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.a[i * (self.b + 1) + (i - j)]
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i * (self.b + 1) + (i - j)]
    }

    pub fn factor(&mut self) {
        let w = self.b + 1;
        for j in 0..self.n {
            let lo = j.saturating_sub(self.b);
            let rj = j * w;
            let mut d = self.a[rj];
            for k in lo..j {
                d -= self.a[rj + (j - k)].powi(2);
            }
            assert!(d > 0.0, "not positive definite at {j}");
            let d = d.sqrt();
            self.a[rj] = d;
            for i in j + 1..(j + self.b + 1).min(self.n) {
                let ri = i * w;
                let mut s = self.a[ri + (i - j)];
                for k in i.saturating_sub(self.b)..j {
                    s -= self.a[ri + (i - k)] * self.a[rj + (j - k)];
                }
                self.a[ri + (i - j)] = s / d;
            }
        }
    }

    pub fn solve(&self, rhs: &mut [f64]) {
        for i in 0..self.n {
            let mut s = rhs[i];
            for k in i.saturating_sub(self.b)..i {
                s -= self.at(i, k) * rhs[k];
            }
            rhs[i] = s / self.at(i, i);
        }
        for i in (0..self.n).rev() {
            let mut s = rhs[i];
            for k in i + 1..(i + self.b + 1).min(self.n) {
                s -= self.at(k, i) * rhs[k];
            }
            rhs[i] = s / self.at(i, i);
        }
    }
}
