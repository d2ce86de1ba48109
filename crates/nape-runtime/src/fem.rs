//! Corotated linear finite elements: tet4, wedge6 and hex8 in VTK node order.
//!
//! # Elements
//! Linear isoparametric elements (cell types 10, 13, 12 of VTK, the node orders the rest of
//! nape writes). Natural coordinates and shape functions are those of `nape-volume`'s
//! `shape` module, so an anchor embedded there interpolates with the same weights here:
//! - tet: barycentric `(λ1, λ2, λ3)`, `N0 = 1 − λ1 − λ2 − λ3`, `Ni = λi`;
//! - wedge: triangle coordinates `(r, s)` times `ζ ∈ [−1, 1]`, from the triangle 0-1-2
//!   (`ζ = −1`) to 3-4-5 (`ζ = 1`);
//! - hex: trilinear on `(ξ, η, ζ) ∈ [−1, 1]³`, node 0 at `(−1, −1, −1)`, 1 at `(1, −1, −1)`,
//!   2 at `(1, 1, −1)`, 3 at `(−1, 1, −1)`, nodes 4–7 the same at `ζ = 1`.
//!
//! VTK winds a wedge's triangle 0-1-2 so that its normal points away from 3-4-5, which makes
//! the Jacobian of the map above negative on a valid wedge; the element takes that sign into
//! account ([`ElementKind::orientation`]): a valid element of any kind has positive volume.
//!
//! # Rest data
//! At each Gauss point `q` (tet: 1 point; wedge: the 3-point degree-2 triangle rule times
//! 2-point Gauss–Legendre; hex: 2×2×2 Gauss–Legendre) the element keeps the shape-function
//! gradients `gᵢ = J⁻ᵀ ∇_ξ Nᵢ` and the weight `w_q |det J|`. These rules integrate the
//! stiffness, the volume and the consistent-mass row sums exactly for undistorted elements
//! (tets, prisms, parallelepiped hexes), and the volume and row sums exactly for
//! any wedge and trilinear hex. The stiffness of isotropic linear elasticity (Lamé `λ`, `μ`) is
//! assembled in 3×3 node blocks,
//! `K_ij = Σ_q w_q |det J| (μ (gᵢ·gⱼ) I + μ gⱼ gᵢᵀ + λ gᵢ gⱼᵀ)`,
//! and the lumped mass of node `i` is the row sum of the consistent mass matrix,
//! `mᵢ = ρ ∫ Nᵢ dV` (so `Σ mᵢ = ρ V` exactly; `ρV/4` per node on a tet).
//!
//! # Corotation (stiffness warping)
//! Following Müller & Gross, "Interactive Virtual Materials" (GI 2004), each element carries
//! a rotation `R` out of the deformation gradient `F = Σ xᵢ gᵢᵀ` at its centroid, and the
//! linear force is evaluated in that rotated frame:
//! `fᵢ = −R Σⱼ K_ij (Rᵀ xⱼ − Xⱼ)`. The rest positions `X` enter unrotated and the current
//! positions are rotated back, so that a rigid motion gives exactly zero force; the variant
//! `R K Rᵀ x − R K X` with an unrotated rest term creates ghost forces (DESIGN §2).
//!
//! `R` is the rotation of the polar decomposition `F = R S`, taken from the SVD
//! `F = U Σ Vᵀ` as `R = U Vᵀ`. When `det F < 0` (an inverted element) `U Vᵀ` would be a
//! reflection; as Irving, Teran & Fedkiw, "Invertible Finite Elements for Robust Simulation
//! of Large Deformation" (SCA 2004) do, the smallest singular value and the matching column of
//! `U` are negated, so that `R` is a proper rotation and `S = Rᵀ F` has one negative
//! eigenvalue: the elastic force then pushes the element back through the inversion instead
//! of settling into the mirror image ([`polar_decomposition`]).
//!
//! Two tangents are offered ([`Tangent`]): the warped stiffness `R K_ij Rᵀ` of Müller &
//! Gross, which ignores how `R` changes with `x` (symmetric, positive semi-definite, exact at
//! rest and under rigid motions), and the consistent tangent, the exact derivative of the
//! force above including `∂R/∂x`. With `F = R S` and `δR = R [ω]×`, differentiating gives
//! `(tr S · I − S) ω = Σⱼ gⱼ × (Rᵀ δxⱼ)` (as in Twigg & Kačić-Alesić 2010 and McAdams et al.
//! 2011), so that the block is
//! `−∂fᵢ/∂xⱼ = R K_ij Rᵀ − R ([pᵢ]× − Σₖ K_ik [zₖ]×) (tr S · I − S)⁻¹ [gⱼ]× Rᵀ`
//! with `zₖ = Rᵀ xₖ` and `pᵢ = Σₖ K_ik (zₖ − Xₖ)`. It is not symmetric in general. Where
//! two singular values of `F` cancel (`σₐ + σ_b = 0`, only at a degenerate inverted state) the
//! rotation is not differentiable and the corresponding part is dropped.
//!
//! # Damping and inversion
//! Rayleigh damping `C = α M + β K` uses the lumped mass and the warped stiffness:
//! `f_d = −(α M + β R K Rᵀ) v` ([`Element::damping`]). An element is reported inverted when
//! `det F ≤ 0` at its centroid or at any Gauss point ([`ElementEval::inverted`]); its forces
//! stay finite.

// Node loops index several parallel per-node arrays and the n×n block array at once.
#![allow(clippy::needless_range_loop)]

use std::fmt;

use nalgebra::{Matrix3, Point3, Vector3};

/// The most nodes an element has (hex8): the size of the fixed buffers in [`ElementEval`].
pub const MAX_NODES: usize = 8;

/// `1/√3`, the 2-point Gauss–Legendre abscissa.
const GAUSS_2: f64 = 0.577_350_269_189_625_8;

/// The kind of a linear element, with VTK's node order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ElementKind {
    /// 4-node tetrahedron (VTK 10): positive when `(p1 − p0) × (p2 − p0) · (p3 − p0) > 0`.
    Tet4,
    /// 6-node wedge (VTK 13): triangle 0-1-2, whose right-hand normal points away from the
    /// opposite triangle 3-4-5, node `i + 3` above node `i`.
    Wedge6,
    /// 8-node hexahedron (VTK 12): quad 0-1-2-3, whose right-hand normal points towards the
    /// opposite quad 4-5-6-7, node `i + 4` above node `i`.
    Hex8,
}

impl ElementKind {
    /// Every kind.
    pub const ALL: [ElementKind; 3] = [ElementKind::Tet4, ElementKind::Wedge6, ElementKind::Hex8];

    /// Number of nodes.
    pub fn node_count(self) -> usize {
        match self {
            ElementKind::Tet4 => 4,
            ElementKind::Wedge6 => 6,
            ElementKind::Hex8 => 8,
        }
    }

    /// The VTK cell type id (10, 13, 12).
    pub fn vtk_type(self) -> u8 {
        match self {
            ElementKind::Tet4 => 10,
            ElementKind::Wedge6 => 13,
            ElementKind::Hex8 => 12,
        }
    }

    /// The kind of a VTK cell type id, if it is one of the three.
    pub fn from_vtk_type(id: u8) -> Option<ElementKind> {
        ElementKind::ALL.into_iter().find(|k| k.vtk_type() == id)
    }

    /// The sign of `det J` (the Jacobian of the natural-to-physical map) on a valid element:
    /// −1 for the wedge, whose VTK winding reverses the map, +1 otherwise.
    pub fn orientation(self) -> f64 {
        match self {
            ElementKind::Wedge6 => -1.0,
            _ => 1.0,
        }
    }

    /// Natural coordinates of the centroid of the reference element.
    pub fn centroid(self) -> [f64; 3] {
        match self {
            ElementKind::Tet4 => [0.25; 3],
            ElementKind::Wedge6 => [1.0 / 3.0, 1.0 / 3.0, 0.0],
            ElementKind::Hex8 => [0.0; 3],
        }
    }

    /// The Gauss rule: natural coordinates and weights (summing to the reference volume:
    /// 1/6, 1 and 8).
    pub fn quadrature(self) -> Vec<([f64; 3], f64)> {
        match self {
            ElementKind::Tet4 => vec![([0.25; 3], 1.0 / 6.0)],
            ElementKind::Wedge6 => {
                let tri = [
                    [1.0 / 6.0, 1.0 / 6.0],
                    [2.0 / 3.0, 1.0 / 6.0],
                    [1.0 / 6.0, 2.0 / 3.0],
                ];
                let mut q = Vec::with_capacity(6);
                for z in [-GAUSS_2, GAUSS_2] {
                    for [r, s] in tri {
                        q.push(([r, s, z], 1.0 / 6.0));
                    }
                }
                q
            }
            ElementKind::Hex8 => {
                let mut q = Vec::with_capacity(8);
                for z in [-GAUSS_2, GAUSS_2] {
                    for y in [-GAUSS_2, GAUSS_2] {
                        for x in [-GAUSS_2, GAUSS_2] {
                            q.push(([x, y, z], 1.0));
                        }
                    }
                }
                q
            }
        }
    }
}

const HEX_SIGNS: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Shape function values and their derivatives with respect to the natural coordinates at
/// `n`, one entry per node in VTK order (the first `kind.node_count()` entries are used).
pub fn shape_functions(
    kind: ElementKind,
    n: [f64; 3],
) -> ([f64; MAX_NODES], [[f64; 3]; MAX_NODES]) {
    let mut w = [0.0; MAX_NODES];
    let mut d = [[0.0; 3]; MAX_NODES];
    match kind {
        ElementKind::Tet4 => {
            w[..4].copy_from_slice(&[1.0 - n[0] - n[1] - n[2], n[0], n[1], n[2]]);
            d[0] = [-1.0, -1.0, -1.0];
            d[1] = [1.0, 0.0, 0.0];
            d[2] = [0.0, 1.0, 0.0];
            d[3] = [0.0, 0.0, 1.0];
        }
        ElementKind::Wedge6 => {
            let [r, s, z] = n;
            let l = [1.0 - r - s, r, s];
            let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
            for i in 0..3 {
                for (k, h, dh) in [(i, 0.5 * (1.0 - z), -0.5), (i + 3, 0.5 * (1.0 + z), 0.5)] {
                    w[k] = l[i] * h;
                    d[k] = [dl[i][0] * h, dl[i][1] * h, dh * l[i]];
                }
            }
        }
        ElementKind::Hex8 => {
            for (i, s) in HEX_SIGNS.iter().enumerate() {
                let f = [1.0 + s[0] * n[0], 1.0 + s[1] * n[1], 1.0 + s[2] * n[2]];
                w[i] = 0.125 * f[0] * f[1] * f[2];
                d[i] = [
                    0.125 * s[0] * f[1] * f[2],
                    0.125 * f[0] * s[1] * f[2],
                    0.125 * f[0] * f[1] * s[2],
                ];
            }
        }
    }
    (w, d)
}

/// An isotropic linear-elastic material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Young's modulus `E` in Pa (the paper's muscles: 50 MPa).
    pub youngs_modulus: f64,
    /// Poisson's ratio `ν`, in (−1, 0.5) (the paper's muscles: 0.4).
    pub poisson_ratio: f64,
    /// Density `ρ` in kg/m³.
    pub density: f64,
}

impl Material {
    /// The Lamé parameters `(λ, μ)`: `λ = E ν / ((1 + ν)(1 − 2ν))`, `μ = E / (2 (1 + ν))`.
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        (
            e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            e / (2.0 * (1.0 + nu)),
        )
    }

    /// Checks `E > 0`, `−1 < ν < 0.5` and `ρ ≥ 0`, all finite.
    pub fn validate(&self) -> Result<(), FemError> {
        let bad = |what, value| Err(FemError::Material { what, value });
        if !(self.youngs_modulus.is_finite() && self.youngs_modulus > 0.0) {
            return bad("Young's modulus must be positive", self.youngs_modulus);
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return bad("Poisson's ratio must lie in (-1, 0.5)", self.poisson_ratio);
        }
        if !(self.density.is_finite() && self.density >= 0.0) {
            return bad("density must be non-negative", self.density);
        }
        Ok(())
    }
}

/// Rayleigh damping coefficients: `C = α M + β K`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rayleigh {
    /// Mass-proportional coefficient `α` in 1/s.
    pub alpha: f64,
    /// Stiffness-proportional coefficient `β` in s.
    pub beta: f64,
}

/// Why an element could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum FemError {
    /// The number of rest positions does not match the kind.
    NodeCount {
        /// The element kind.
        kind: ElementKind,
        /// The number of positions given.
        got: usize,
    },
    /// A material parameter is out of range.
    Material {
        /// What is wrong.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The rest element is inverted or degenerate: `det J` (times the kind's orientation)
    /// is not positive at a Gauss point or at the centroid.
    Degenerate {
        /// The smallest oriented `det J` found (m³ per unit reference volume).
        min_det_j: f64,
    },
}

impl fmt::Display for FemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FemError::NodeCount { kind, got } => write!(
                f,
                "a {kind:?} element needs {} nodes, got {got}",
                kind.node_count()
            ),
            FemError::Material { what, value } => write!(f, "{what} (got {value})"),
            FemError::Degenerate { min_det_j } => write!(
                f,
                "rest element is inverted or degenerate (smallest oriented det J {min_det_j:e})"
            ),
        }
    }
}

impl std::error::Error for FemError {}

/// The polar decomposition `F = R S` with a proper rotation `R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polar {
    /// The rotation `R` (`det R = +1`).
    pub rotation: Matrix3<f64>,
    /// The symmetric stretch `S = Rᵀ F` (one negative eigenvalue when `det F < 0`).
    pub stretch: Matrix3<f64>,
    /// The eigenvalues of `S`: the singular values of `F`, the smallest one negated when
    /// `det F < 0`.
    pub singular_values: Vector3<f64>,
    /// The eigenvectors of `S` (the right singular vectors of `F`), as columns.
    pub axes: Matrix3<f64>,
    /// `det F`.
    pub det_f: f64,
}

/// The polar decomposition of `f` by SVD, with the inversion fix: when `U Vᵀ` would be a
/// reflection, the smallest singular value and the matching column of `U` are negated
/// (Irving, Teran & Fedkiw 2004), so `R = U Vᵀ` is always a proper rotation.
///
/// The SVD is the one of McAdams et al., "Computing the Singular Value Decomposition of 3×3
/// matrices with minimal branching and elementary floating point operations" (2011), run to
/// convergence: cyclic Jacobi rotations diagonalize `FᵀF = V Λ Vᵀ` (`V` a proper rotation),
/// the columns of `B = F V` are sorted by decreasing norm, and Givens rotations factor
/// `B = U Σ` with `U` a proper rotation and `Σ` diagonal. The last diagonal entry of `Σ`
/// carries the sign of `det F`, which is exactly the inversion fix; a rank-deficient `F`
/// needs no division. About ten times faster than a general SVD (see the element bench).
pub fn polar_decomposition(f: &Matrix3<f64>) -> Polar {
    let (u, sigma, v, _) = svd3(f);
    let rotation = u * v.transpose();
    let stretch = v * Matrix3::from_diagonal(&sigma) * v.transpose();
    Polar {
        rotation,
        stretch,
        singular_values: sigma,
        axes: v,
        det_f: f.determinant(),
    }
}

/// The rotation of the polar decomposition of `f` by Newton's iteration
/// `X ← (X + X⁻ᵀ) / 2` from `X = F` (Higham 1986), which keeps the rotation and maps each
/// singular value `σ ↦ (σ + 1/σ) / 2`, so that it converges quadratically whatever the
/// rotation: about five iterations for strains of a few percent, each one a 3×3 cofactor
/// matrix — a third of [`polar_decomposition`]'s cost. `None` when `det F ≤ 0` (the
/// inversion fix needs the SVD) or after 12 iterations (a nearly flat element).
pub fn polar_rotation(f: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut x = *f;
    for _ in 0..12 {
        let c = cofactor(&x);
        // det X along the first row: X⁻ᵀ = cof(X) / det X.
        let det = x[(0, 0)] * c[(0, 0)] + x[(0, 1)] * c[(0, 1)] + x[(0, 2)] * c[(0, 2)];
        if det.is_nan() || det <= 0.0 {
            return None;
        }
        let next = (x + c / det) * 0.5;
        let change = (next - x).norm_squared();
        x = next;
        // The error after this iteration is about the square of the change.
        if change <= 1e-26 {
            return Some(x);
        }
    }
    None
}

/// The cofactor matrix of `m` (`cof(M) = det M · M⁻ᵀ`).
fn cofactor(m: &Matrix3<f64>) -> Matrix3<f64> {
    let a = |r: usize, c: usize| m[(r, c)];
    Matrix3::new(
        a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1),
        a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2),
        a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0),
        a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2),
        a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0),
        a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1),
        a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1),
        a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2),
        a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0),
    )
}

/// `F = U diag(σ) Vᵀ` with proper rotations `U`, `V`, `|σ₀| ≥ |σ₁| ≥ |σ₂|` and only `σ₂`
/// possibly negative (see [`polar_decomposition`]); also the number of Jacobi sweeps run.
fn svd3(f: &Matrix3<f64>) -> (Matrix3<f64>, Vector3<f64>, Matrix3<f64>, usize) {
    // Jacobi eigen-decomposition of the symmetric A = FᵀF: each rotation zeroes a_pq
    // exactly (the update of Numerical Recipes' `jacobi`); quadratic convergence.
    let a = f.transpose() * f;
    let mut d = [a[(0, 0)], a[(1, 1)], a[(2, 2)]];
    let mut off = [a[(0, 1)], a[(0, 2)], a[(1, 2)]];
    let mut v = Matrix3::identity();
    let scale = d[0].abs() + d[1].abs() + d[2].abs();
    let mut sweeps = 0;
    while sweeps < 16 {
        if off.iter().all(|x| x.abs() <= 1e-17 * scale) {
            break;
        }
        sweeps += 1;
        // (p, q, and the indices in `off` of a_pq, a_pr, a_qr with r the third index)
        for (p, q, pq, pr, qr) in [(0, 1, 0, 1, 2), (0, 2, 1, 0, 2), (1, 2, 2, 0, 1)] {
            let apq = off[pq];
            if apq == 0.0 {
                continue;
            }
            let theta = (d[q] - d[p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            d[p] -= t * apq;
            d[q] += t * apq;
            off[pq] = 0.0;
            let (arp, arq) = (off[pr], off[qr]);
            off[pr] = c * arp - s * arq;
            off[qr] = s * arp + c * arq;
            for k in 0..3 {
                let (vp, vq) = (v[(k, p)], v[(k, q)]);
                v[(k, p)] = c * vp - s * vq;
                v[(k, q)] = s * vp + c * vq;
            }
        }
    }
    // Sort by decreasing eigenvalue; a swap negates one column to keep V proper.
    let mut lambda = d;
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if lambda[j] > lambda[i] {
            lambda.swap(i, j);
            v.swap_columns(i, j);
            let neg = -v.column(j);
            v.set_column(j, &neg);
        }
    }
    // QR of B = F V by Givens rotations: B = U Σ, U proper.
    let mut b = f * v;
    let mut u = Matrix3::identity();
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        let (x, y) = (b[(p, p)], b[(q, p)]);
        // `hypot` guards against overflow that entries of a deformation gradient below
        // 1e150 cannot reach; it cost 2 % of a step.
        let r = if x.abs().max(y.abs()) < 1e150 {
            (x * x + y * y).sqrt()
        } else {
            x.hypot(y)
        };
        if r == 0.0 {
            continue;
        }
        let (c, s) = (x / r, y / r);
        // b ← G b and u ← u Gᵀ for the Givens rotation G in the (p, q) plane: only rows
        // p, q of b and columns p, q of u change.
        for k in 0..3 {
            let (bp, bq) = (b[(p, k)], b[(q, k)]);
            b[(p, k)] = c * bp + s * bq;
            b[(q, k)] = c * bq - s * bp;
            let (up, uq) = (u[(k, p)], u[(k, q)]);
            u[(k, p)] = c * up + s * uq;
            u[(k, q)] = c * uq - s * up;
        }
    }
    (u, Vector3::new(b[(0, 0)], b[(1, 1)], b[(2, 2)]), v, sweeps)
}

/// Which tangent [`Element::corotated`] computes along with the force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tangent {
    /// Force only.
    None,
    /// The warped stiffness `R K Rᵀ` (Müller & Gross 2004): symmetric, `∂R/∂x` ignored.
    Warped,
    /// The exact derivative of the corotated force, `∂R/∂x` included (not symmetric).
    Consistent,
}

/// The result of evaluating an element: forces, tangent and deformation measures, in fixed
/// buffers sized for the largest element (reuse one per thread: nothing allocates).
#[derive(Clone, Debug)]
pub struct ElementEval {
    /// Number of nodes of the element evaluated last.
    pub nodes: usize,
    /// The elastic force on each node, in N (first `nodes` entries).
    pub forces: [Vector3<f64>; MAX_NODES],
    /// The tangent stiffness `−∂fᵢ/∂xⱼ` in N/m, block `(i, j)` at `i * nodes + j` (first
    /// `nodes²` entries; left untouched with [`Tangent::None`]).
    pub tangent: [Matrix3<f64>; MAX_NODES * MAX_NODES],
    /// The rotation `R` of the centroid deformation gradient's polar decomposition.
    pub rotation: Matrix3<f64>,
    /// The full polar decomposition (SVD) of the centroid deformation gradient: always from
    /// [`Element::corotated`]; from [`Element::corotated_force`] only when the element was
    /// inverted or nearly flat (else `None`).
    pub polar: Option<Polar>,
    /// The smallest `det F` over the centroid and the Gauss points.
    pub min_det_f: f64,
}

impl Default for ElementEval {
    fn default() -> Self {
        ElementEval {
            nodes: 0,
            forces: [Vector3::zeros(); MAX_NODES],
            tangent: [Matrix3::zeros(); MAX_NODES * MAX_NODES],
            rotation: Matrix3::identity(),
            polar: None,
            min_det_f: 1.0,
        }
    }
}

impl ElementEval {
    /// Whether the element is inverted (or flat): `det F ≤ 0` at the centroid or at a Gauss
    /// point.
    pub fn inverted(&self) -> bool {
        self.min_det_f.is_nan() || self.min_det_f <= 0.0
    }

    /// The tangent block `−∂fᵢ/∂xⱼ`.
    pub fn tangent_block(&self, i: usize, j: usize) -> &Matrix3<f64> {
        &self.tangent[i * self.nodes + j]
    }
}

/// One element's rest data: everything the corotated force needs, computed once.
#[derive(Clone, Debug)]
pub struct Element {
    kind: ElementKind,
    rest: Vec<Vector3<f64>>,
    volume: f64,
    masses: Vec<f64>,
    centroid_gradients: Vec<Vector3<f64>>,
    quadrature_weights: Vec<f64>,
    quadrature_gradients: Vec<Vector3<f64>>,
    stiffness: Vec<Matrix3<f64>>,
    lame: (f64, f64),
}

/// `[a]×`, the cross-product matrix: `[a]× b = a × b`.
fn cross_matrix(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Physical gradients of the shape functions at natural point `n`, and the oriented
/// `det J` there.
fn gradients(kind: ElementKind, rest: &[Vector3<f64>], n: [f64; 3]) -> (Vec<Vector3<f64>>, f64) {
    let (_, d) = shape_functions(kind, n);
    let count = kind.node_count();
    let mut j = Matrix3::zeros();
    for (x, di) in rest.iter().zip(&d[..count]) {
        j += x * Vector3::from(*di).transpose();
    }
    let det = j.determinant() * kind.orientation();
    let grads = match j.try_inverse() {
        Some(inv) => {
            let inv_t = inv.transpose();
            d[..count]
                .iter()
                .map(|di| inv_t * Vector3::from(*di))
                .collect()
        }
        None => vec![Vector3::zeros(); count],
    };
    (grads, det)
}

impl Element {
    /// Builds an element of `kind` from its rest node positions (VTK order, metres).
    pub fn new(
        kind: ElementKind,
        rest: &[Point3<f64>],
        material: &Material,
    ) -> Result<Element, FemError> {
        material.validate()?;
        let count = kind.node_count();
        if rest.len() != count {
            return Err(FemError::NodeCount {
                kind,
                got: rest.len(),
            });
        }
        let rest: Vec<Vector3<f64>> = rest.iter().map(|p| p.coords).collect();
        let (centroid_gradients, det_c) = gradients(kind, &rest, kind.centroid());
        let mut min_det_j = det_c;
        let (lambda, mu) = material.lame();
        let mut stiffness = vec![Matrix3::zeros(); count * count];
        let mut masses = vec![0.0; count];
        let mut quadrature_weights = Vec::new();
        let mut quadrature_gradients = Vec::new();
        let mut volume = 0.0;
        for (n, w) in kind.quadrature() {
            let (g, det) = gradients(kind, &rest, n);
            min_det_j = min_det_j.min(det);
            let wq = w * det.abs();
            volume += wq;
            let (shape, _) = shape_functions(kind, n);
            for i in 0..count {
                masses[i] += material.density * wq * shape[i];
                for j in 0..count {
                    let gij = g[i].dot(&g[j]);
                    stiffness[i * count + j] += (Matrix3::identity() * (mu * gij)
                        + g[j] * g[i].transpose() * mu
                        + g[i] * g[j].transpose() * lambda)
                        * wq;
                }
            }
            quadrature_weights.push(wq);
            quadrature_gradients.extend(g);
        }
        if min_det_j.is_nan() || min_det_j <= 0.0 {
            return Err(FemError::Degenerate { min_det_j });
        }
        Ok(Element {
            kind,
            rest,
            volume,
            masses,
            centroid_gradients,
            quadrature_weights,
            quadrature_gradients,
            stiffness,
            lame: (lambda, mu),
        })
    }

    /// The element kind.
    pub fn kind(&self) -> ElementKind {
        self.kind
    }

    /// The rest volume in m³.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The rest node positions (VTK order).
    pub fn rest_positions(&self) -> &[Vector3<f64>] {
        &self.rest
    }

    /// The lumped node masses in kg: row sums of the consistent mass matrix, `ρ ∫ Nᵢ dV`.
    pub fn lumped_masses(&self) -> &[f64] {
        &self.masses
    }

    /// The rest stiffness block `K_ij` in N/m.
    pub fn stiffness_block(&self, i: usize, j: usize) -> &Matrix3<f64> {
        &self.stiffness[i * self.kind.node_count() + j]
    }

    /// `p = K y` for node vectors `y` (first `node_count` entries of each slice): the rest
    /// stiffness applied to displacements in the element's rotated frame. A linear
    /// tetrahedron's `K_ij = V (λ gᵢ gⱼᵀ + μ gⱼ gᵢᵀ + μ (gᵢ·gⱼ) I)` (gᵢ its shape-function
    /// gradients) makes this `pᵢ = V σ gᵢ` with the stress `σ = λ tr ε I + 2 μ ε` of the
    /// strain `ε = sym Σⱼ yⱼ gⱼᵀ`: 13 3-vector products instead of 16 block products.
    pub fn apply_stiffness(&self, y: &[Vector3<f64>], p: &mut [Vector3<f64>]) {
        let n = self.kind.node_count();
        if self.kind == ElementKind::Tet4 {
            let g = &self.centroid_gradients;
            let mut grad = Matrix3::zeros();
            for k in 0..4 {
                grad += y[k] * g[k].transpose();
            }
            let (lambda, mu) = self.lame;
            let eps = (grad + grad.transpose()) * 0.5;
            let sigma =
                (Matrix3::identity() * (lambda * eps.trace()) + eps * (2.0 * mu)) * self.volume;
            for i in 0..4 {
                p[i] = sigma * g[i];
            }
            return;
        }
        for i in 0..n {
            let mut pi = Vector3::zeros();
            for j in 0..n {
                pi += self.stiffness[i * n + j] * y[j];
            }
            p[i] = pi;
        }
    }

    /// Calls `add(i, j, s R K_ij Rᵀ)` for every block of the lower triangle (`j ≤ i`) of
    /// the stiffness rotated by `r` and scaled by `s`: the warped tangent's blocks. For a
    /// linear tetrahedron from the rotated gradients `rᵢ = R gᵢ`:
    /// `R K_ij Rᵀ = V (λ rᵢ rⱼᵀ + μ rⱼ rᵢᵀ + μ (gᵢ·gⱼ) I)`.
    pub fn rotated_stiffness_blocks(
        &self,
        r: &Matrix3<f64>,
        s: f64,
        mut add: impl FnMut(usize, usize, &Matrix3<f64>),
    ) {
        let n = self.kind.node_count();
        if self.kind == ElementKind::Tet4 {
            let g = &self.centroid_gradients;
            let rg = [r * g[0], r * g[1], r * g[2], r * g[3]];
            let (lambda, mu) = self.lame;
            let (l, m) = (lambda * self.volume * s, mu * self.volume * s);
            for i in 0..4 {
                for j in 0..=i {
                    let mut b = rg[i] * (rg[j] * l).transpose() + rg[j] * (rg[i] * m).transpose();
                    let d = m * g[i].dot(&g[j]);
                    b[(0, 0)] += d;
                    b[(1, 1)] += d;
                    b[(2, 2)] += d;
                    add(i, j, &b);
                }
            }
            return;
        }
        let rt = r.transpose();
        for i in 0..n {
            for j in 0..=i {
                add(i, j, &(r * (self.stiffness[i * n + j] * rt) * s));
            }
        }
    }

    /// The number of Gauss points.
    pub fn quadrature_count(&self) -> usize {
        self.quadrature_weights.len()
    }

    /// The weight `w_q |det J|` of Gauss point `q` (its share of the volume, m³).
    pub fn quadrature_weight(&self, q: usize) -> f64 {
        self.quadrature_weights[q]
    }

    /// The deformation gradient `F = Σ xᵢ gᵢᵀ` at the centroid, for current positions `x`.
    pub fn deformation_gradient(&self, x: &[Point3<f64>]) -> Matrix3<f64> {
        deformation(x, &self.centroid_gradients)
    }

    /// The deformation gradient at Gauss point `q`.
    pub fn deformation_gradient_at(&self, q: usize, x: &[Point3<f64>]) -> Matrix3<f64> {
        let n = self.kind.node_count();
        deformation(x, &self.quadrature_gradients[q * n..(q + 1) * n])
    }

    /// The (corotated, small-strain) Cauchy stress at Gauss point `q`, in Pa:
    /// `σ = R (λ tr ε I + 2 μ ε) Rᵀ` with `ε = sym(Rᵀ F_q) − I`. With `R = I` this is the
    /// stress of plain linear elasticity.
    pub fn stress(&self, q: usize, x: &[Point3<f64>], rotation: &Matrix3<f64>) -> Matrix3<f64> {
        let g = rotation.transpose() * self.deformation_gradient_at(q, x);
        let eps = (g + g.transpose()) * 0.5 - Matrix3::identity();
        let (lambda, mu) = self.lame;
        rotation
            * (Matrix3::identity() * (lambda * eps.trace()) + eps * (2.0 * mu))
            * rotation.transpose()
    }

    /// The plain linear force `fᵢ = −Σⱼ K_ij (xⱼ − Xⱼ)` (no corotation), in N: exact for small
    /// displacements, wrong under rotations. Writes the first `node_count` entries of `out`.
    pub fn linear_force(&self, x: &[Point3<f64>], out: &mut [Vector3<f64>]) {
        let n = self.kind.node_count();
        for i in 0..n {
            let mut f = Vector3::zeros();
            for j in 0..n {
                f -= self.stiffness[i * n + j] * (x[j].coords - self.rest[j]);
            }
            out[i] = f;
        }
    }

    /// The corotated elastic force at current positions `x` (VTK order, metres) and, as
    /// asked, a tangent; see the module documentation. Inverted elements are reported in
    /// `out` ([`ElementEval::inverted`]) and get finite forces that push them back.
    pub fn corotated(&self, x: &[Point3<f64>], tangent: Tangent, out: &mut ElementEval) {
        let f = self.deformation_gradient(x);
        let polar = polar_decomposition(&f);
        out.polar = Some(polar);
        let mut z = [Vector3::zeros(); MAX_NODES];
        let mut p = [Vector3::zeros(); MAX_NODES];
        self.rotated_force(x, polar.rotation, polar.det_f, out, &mut z, &mut p);
        let n = self.kind.node_count();
        let r = polar.rotation;
        let rt = r.transpose();
        match tangent {
            Tangent::None => {}
            Tangent::Warped => {
                for b in 0..n * n {
                    out.tangent[b] = r * self.stiffness[b] * rt;
                }
            }
            Tangent::Consistent => {
                // (tr S I − S)⁻¹ in the eigenbasis of S: eigenvalues σ_b + σ_c.
                let s = polar.singular_values;
                let scale = s.amax().max(f64::MIN_POSITIVE);
                let mut inv = Vector3::zeros();
                for a in 0..3 {
                    let e = s[(a + 1) % 3] + s[(a + 2) % 3];
                    inv[a] = if e.abs() > 1e-12 * scale {
                        1.0 / e
                    } else {
                        0.0
                    };
                }
                let g_inv = polar.axes * Matrix3::from_diagonal(&inv) * polar.axes.transpose();
                // Right factors G⁻¹ [gⱼ]× Rᵀ, one per node.
                let mut right = [Matrix3::zeros(); MAX_NODES];
                for j in 0..n {
                    right[j] = g_inv * cross_matrix(&self.centroid_gradients[j]) * rt;
                }
                let mut zx = [Matrix3::zeros(); MAX_NODES];
                for k in 0..n {
                    zx[k] = cross_matrix(&z[k]);
                }
                for i in 0..n {
                    let mut q = cross_matrix(&p[i]);
                    for k in 0..n {
                        q -= self.stiffness[i * n + k] * zx[k];
                    }
                    let rq = r * q;
                    for j in 0..n {
                        out.tangent[i * n + j] = r * self.stiffness[i * n + j] * rt - rq * right[j];
                    }
                }
            }
        }
    }

    /// The corotated elastic force alone (no tangent), as [`Element::corotated`] with
    /// [`Tangent::None`], its rotation by Newton's polar iteration ([`polar_rotation`]) and
    /// by the SVD only for inverted or nearly flat elements: the runtime's per-step path.
    pub fn corotated_force(&self, x: &[Point3<f64>], out: &mut ElementEval) {
        let f = self.deformation_gradient(x);
        let (rotation, det_f) = match polar_rotation(&f) {
            Some(r) => {
                out.polar = None;
                (r, f.determinant())
            }
            None => {
                let polar = polar_decomposition(&f);
                out.polar = Some(polar);
                (polar.rotation, polar.det_f)
            }
        };
        let mut z = [Vector3::zeros(); MAX_NODES];
        let mut p = [Vector3::zeros(); MAX_NODES];
        self.rotated_force(x, rotation, det_f, out, &mut z, &mut p);
    }

    /// Forces `−R K (Rᵀ x − X)` for the rotation `r` into `out` (with the rotation, node
    /// count and smallest `det F`); leaves `Rᵀ xₖ` in `z` and `K (Rᵀ x − X)` in `p`.
    fn rotated_force(
        &self,
        x: &[Point3<f64>],
        r: Matrix3<f64>,
        det_f: f64,
        out: &mut ElementEval,
        z: &mut [Vector3<f64>; MAX_NODES],
        p: &mut [Vector3<f64>; MAX_NODES],
    ) {
        let n = self.kind.node_count();
        out.nodes = n;
        let mut min_det = det_f;
        if self.kind != ElementKind::Tet4 {
            for q in 0..self.quadrature_count() {
                min_det = min_det.min(self.deformation_gradient_at(q, x).determinant());
            }
        }
        out.min_det_f = min_det;
        out.rotation = r;
        let rt = r.transpose();
        let mut y = [Vector3::zeros(); MAX_NODES];
        for k in 0..n {
            z[k] = rt * x[k].coords;
            y[k] = z[k] - self.rest[k];
        }
        self.apply_stiffness(&y[..n], &mut p[..n]);
        for i in 0..n {
            out.forces[i] = -(r * p[i]);
        }
    }

    /// Rayleigh damping forces `f_d = −(α M + β R K Rᵀ) v` for node velocities `v` (m/s) and
    /// the element rotation `rotation` (from [`ElementEval::polar`]), written to the first
    /// `node_count` entries of `forces`; with `blocks`, also the damping matrix blocks
    /// `C_ij = −∂f_dᵢ/∂vⱼ` (N·s/m, block `(i, j)` at `i * node_count + j`). The dependence of
    /// `R` on the positions is not differentiated.
    pub fn damping(
        &self,
        rotation: &Matrix3<f64>,
        v: &[Vector3<f64>],
        rayleigh: Rayleigh,
        forces: &mut [Vector3<f64>],
        mut blocks: Option<&mut [Matrix3<f64>]>,
    ) {
        let n = self.kind.node_count();
        let rt = rotation.transpose();
        let mut w = [Vector3::zeros(); MAX_NODES];
        for k in 0..n {
            w[k] = rt * v[k];
        }
        for i in 0..n {
            let mut kv = Vector3::zeros();
            for j in 0..n {
                kv += self.stiffness[i * n + j] * w[j];
            }
            forces[i] = -(v[i] * (rayleigh.alpha * self.masses[i]) + rotation * kv * rayleigh.beta);
            if let Some(c) = blocks.as_deref_mut() {
                for j in 0..n {
                    let mut cij = rotation * self.stiffness[i * n + j] * rt * rayleigh.beta;
                    if i == j {
                        cij += Matrix3::identity() * (rayleigh.alpha * self.masses[i]);
                    }
                    c[i * n + j] = cij;
                }
            }
        }
    }
}

fn deformation(x: &[Point3<f64>], grads: &[Vector3<f64>]) -> Matrix3<f64> {
    let mut f = Matrix3::zeros();
    for (xi, gi) in x.iter().zip(grads) {
        f += xi.coords * gi.transpose();
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vtk_ids_round_trip() {
        for k in ElementKind::ALL {
            assert_eq!(ElementKind::from_vtk_type(k.vtk_type()), Some(k));
        }
        assert_eq!(ElementKind::from_vtk_type(5), None);
    }

    #[test]
    fn quadrature_weights_sum_to_the_reference_volume() {
        for (k, v) in ElementKind::ALL.into_iter().zip([1.0 / 6.0, 1.0, 8.0]) {
            let s: f64 = k.quadrature().iter().map(|(_, w)| w).sum();
            assert!((s - v).abs() < 1e-15, "{k:?}");
        }
    }

    #[test]
    fn shape_functions_partition_unity_and_derivatives_match_differences() {
        let h = 1e-6;
        for k in ElementKind::ALL {
            let n = [0.2, 0.3, 0.1];
            let (w, d) = shape_functions(k, n);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for axis in 0..3 {
                let (mut a, mut b) = (n, n);
                a[axis] -= h;
                b[axis] += h;
                let (wa, _) = shape_functions(k, a);
                let (wb, _) = shape_functions(k, b);
                for i in 0..k.node_count() {
                    assert!(((wb[i] - wa[i]) / (2.0 * h) - d[i][axis]).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn bad_inputs_are_refused_with_a_reason() {
        let m = Material {
            youngs_modulus: 1e6,
            poisson_ratio: 0.5,
            density: 1000.0,
        };
        let tet = [
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ];
        let e = Element::new(ElementKind::Tet4, &tet, &m).unwrap_err();
        assert!(e.to_string().contains("Poisson"), "{e}");
        let m = Material {
            poisson_ratio: 0.3,
            ..m
        };
        let e = Element::new(ElementKind::Hex8, &tet, &m).unwrap_err();
        assert_eq!(e.to_string(), "a Hex8 element needs 8 nodes, got 4");
        let flipped = [tet[0], tet[2], tet[1], tet[3]];
        let e = Element::new(ElementKind::Tet4, &flipped, &m).unwrap_err();
        assert!(matches!(e, FemError::Degenerate { min_det_j } if min_det_j < 0.0));
        assert!(Element::new(ElementKind::Tet4, &tet, &m).is_ok());
    }

    #[test]
    fn vtk_wedges_are_positive_and_the_other_winding_is_refused() {
        let m = Material {
            youngs_modulus: 1e6,
            poisson_ratio: 0.3,
            density: 1000.0,
        };
        assert_eq!(ElementKind::Wedge6.orientation(), -1.0);
        // VTK: triangle 0-1-2 normal (−z) points away from 3-4-5.
        let vtk = [
            Point3::origin(),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(0.0, 1.0, 1.0),
            Point3::new(1.0, 0.0, 1.0),
        ];
        let e = Element::new(ElementKind::Wedge6, &vtk, &m).expect("VTK wedge");
        assert!((e.volume() - 0.5).abs() < 1e-15);
        let (w, _) = shape_functions(ElementKind::Wedge6, ElementKind::Wedge6.centroid());
        assert!(w[..6].iter().all(|x| (x - 1.0 / 6.0).abs() < 1e-15));
        let mut other = vtk;
        other.swap(1, 2);
        other.swap(4, 5);
        assert!(matches!(
            Element::new(ElementKind::Wedge6, &other, &m),
            Err(FemError::Degenerate { .. })
        ));
    }

    /// A pseudo-random matrix with entries in [-1, 1).
    fn matrix(seed: &mut u64) -> Matrix3<f64> {
        Matrix3::from_fn(|_, _| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
    }

    #[test]
    fn polar_decomposition_agrees_with_a_general_svd() {
        let mut seed = 1;
        let rank_two = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.1, 0.5, 0.1, 0.2);
        let mut cases: Vec<Matrix3<f64>> = (0..2000).map(|_| matrix(&mut seed)).collect();
        cases.extend([
            Matrix3::identity(),
            Matrix3::zeros(),
            Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
            Matrix3::from_diagonal(&Vector3::new(3.0, 1e-9, 2.0)),
            rank_two.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)),
            Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0) * 2.0,
        ]);
        let mut most_sweeps = 0;
        for f in cases {
            most_sweeps = most_sweeps.max(svd3(&f).3);
            let p = polar_decomposition(&f);
            let scale = f.norm().max(1e-300);
            assert!((p.rotation.determinant() - 1.0).abs() < 1e-12, "{f}");
            assert!((p.rotation.transpose() * p.rotation - Matrix3::identity()).norm() < 1e-12);
            assert!(
                (p.rotation * p.stretch - f).norm() < 1e-12 * scale.max(1.0),
                "{f}"
            );
            assert!((p.stretch - p.stretch.transpose()).norm() < 1e-12 * scale.max(1.0));
            let s = p.singular_values;
            assert!(s[0] >= s[1].abs() - 1e-12 && s[1] >= s[2].abs() - 1e-12 && s[1] >= 0.0);
            assert!((p.axes.determinant() - 1.0).abs() < 1e-12);
            // Against nalgebra's SVD: singular values, and the rotation where it is unique
            // (det F > 0, no repeated near-zero singular values).
            let svd = f.svd(true, true);
            let mut reference: Vec<f64> = svd.singular_values.iter().copied().collect();
            reference.sort_by(|a, b| b.total_cmp(a));
            for k in 0..3 {
                assert!(
                    (s[k].abs() - reference[k]).abs() < 1e-12 * scale.max(1.0),
                    "{f}"
                );
            }
            if p.det_f > 1e-6 * scale.powi(3) {
                let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
                assert!(
                    (p.rotation - u * vt).norm() < 1e-9 * (reference[0] / reference[2]),
                    "{f}"
                );
            }
            assert!(p.det_f.signum() == s[2].signum() || p.det_f.abs() < 1e-12 * scale.powi(3));
        }
        // Jacobi converges quadratically: a handful of sweeps, never the cap.
        assert!(most_sweeps <= 6, "{most_sweeps} sweeps");
    }

    #[test]
    fn newton_polar_rotation_agrees_with_the_svd_and_refuses_inverted_elements() {
        let mut seed = 7;
        let (mut agreed, mut refused) = (0, 0);
        for k in 0..4000 {
            // Random matrices, and element-like ones: a rotation times a stretch of a few
            // percent.
            let f = if k % 2 == 0 {
                matrix(&mut seed)
            } else {
                let axis = Vector3::new(0.3, -0.5, 0.8) + matrix(&mut seed).column(0);
                let r = nalgebra::Rotation3::new(axis * 1.7).into_inner();
                r * (Matrix3::identity() + matrix(&mut seed) * 0.05)
            };
            let p = polar_decomposition(&f);
            match polar_rotation(&f) {
                Some(r) => {
                    assert!(p.det_f > 0.0, "{f}");
                    assert!(
                        (r - p.rotation).norm() < 1e-10 / p.singular_values[2],
                        "{f}"
                    );
                    assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-13);
                    agreed += 1;
                }
                None => {
                    // Inverted elements fall back to the SVD, and matrices far from a
                    // rotation (Newton's 12 iterations reach a condition number of about
                    // 50), never an element-like one.
                    let s = p.singular_values;
                    assert!(p.det_f <= 0.0 || (k % 2 == 0 && s[0] > 20.0 * s[2]), "{f}");
                    refused += 1;
                }
            }
        }
        assert!(
            agreed > 2500 && refused > 500,
            "{agreed} agreed, {refused} refused"
        );
        assert!(polar_rotation(&Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, -0.5))).is_none());
    }

    #[test]
    fn corotated_force_equals_the_svd_path() {
        let material = Material {
            youngs_modulus: 50e6,
            poisson_ratio: 0.4,
            density: 1060.0,
        };
        let mut seed = 3;
        for kind in ElementKind::ALL {
            let corners: &[[f64; 3]] = match kind {
                ElementKind::Tet4 => &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
                // VTK order: triangle 0-1-2 faces away from 3-4-5.
                ElementKind::Wedge6 => &[
                    [0., 0., 0.],
                    [0., 1., 0.],
                    [1., 0., 0.],
                    [0., 0., 1.],
                    [0., 1., 1.],
                    [1., 0., 1.],
                ],
                ElementKind::Hex8 => &[
                    [0., 0., 0.],
                    [1., 0., 0.],
                    [1., 1., 0.],
                    [0., 1., 0.],
                    [0., 0., 1.],
                    [1., 0., 1.],
                    [1., 1., 1.],
                    [0., 1., 1.],
                ],
            };
            let rest: Vec<Point3<f64>> = corners.iter().map(|&c| Point3::from(c) * 0.01).collect();
            let e = Element::new(kind, &rest, &material).expect("reference element");
            let r = nalgebra::Rotation3::new(Vector3::new(0.4, 1.1, -0.7)).into_inner();
            let x: Vec<Point3<f64>> = rest
                .iter()
                .map(|p| Point3::from(r * (p.coords + matrix(&mut seed).column(0) * 2e-4)))
                .collect();
            let (mut a, mut b) = (ElementEval::default(), ElementEval::default());
            e.corotated(&x, Tangent::None, &mut a);
            e.corotated_force(&x, &mut b);
            assert!(b.polar.is_none(), "{kind:?} took the SVD fallback");
            assert!((a.rotation - b.rotation).norm() < 1e-12, "{kind:?}");
            for k in 0..kind.node_count() {
                assert!((a.forces[k] - b.forces[k]).norm() < 1e-9 * a.forces[k].norm().max(1.0));
            }
            assert_eq!(a.min_det_f, b.min_det_f);
        }
    }

    #[test]
    fn the_tetrahedron_stiffness_shortcuts_equal_the_stiffness_blocks() {
        let material = Material {
            youngs_modulus: 50e6,
            poisson_ratio: 0.4,
            density: 1060.0,
        };
        let mut seed = 11;
        let rest: Vec<Point3<f64>> = [
            [0., 0., 0.],
            [1.1, 0.1, 0.],
            [0.2, 0.9, 0.1],
            [0.1, 0.2, 1.2],
        ]
        .iter()
        .map(|&c| Point3::from(c) * 0.004)
        .collect();
        let e = Element::new(ElementKind::Tet4, &rest, &material).expect("tetrahedron");
        let y: Vec<Vector3<f64>> = (0..4).map(|_| matrix(&mut seed).column(0) * 1e-4).collect();
        let mut p = [Vector3::zeros(); 4];
        e.apply_stiffness(&y, &mut p);
        for i in 0..4 {
            let want: Vector3<f64> = (0..4).map(|j| e.stiffness_block(i, j) * y[j]).sum();
            assert!(
                (p[i] - want).norm() <= 1e-12 * want.norm().max(1e-30),
                "node {i}"
            );
        }
        let r = nalgebra::Rotation3::new(Vector3::new(0.7, -0.2, 1.9)).into_inner();
        let mut seen = 0;
        e.rotated_stiffness_blocks(&r, 0.3, |i, j, b| {
            let want = r * e.stiffness_block(i, j) * r.transpose() * 0.3;
            assert!(
                (b - want).norm() <= 1e-12 * want.norm().max(1.0),
                "block ({i}, {j})"
            );
            seen += 1;
        });
        assert_eq!(seen, 10);
    }

    #[test]
    fn polar_decomposition_of_a_reflection_is_a_rotation() {
        let f = Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, -0.5));
        let p = polar_decomposition(&f);
        assert!((p.rotation.determinant() - 1.0).abs() < 1e-12);
        assert!((p.rotation * p.stretch - f).norm() < 1e-12);
        assert!((p.stretch - p.stretch.transpose()).norm() < 1e-12);
        assert!((p.det_f + 1.0).abs() < 1e-12);
        let mut s: Vec<f64> = p.singular_values.iter().copied().collect();
        s.sort_by(f64::total_cmp);
        assert!((s[0] + 0.5).abs() < 1e-12 && (s[2] - 2.0).abs() < 1e-12);
    }
}
