//! The lowest vibration modes of a free elastic body: the smallest eigenpairs of the
//! generalized symmetric problem `K φ = λ M φ` (K sparse, symmetric positive semi-definite;
//! M diagonal positive, lumped masses), restricted to the M-orthogonal complement of a given
//! null space (the rigid-body modes), by shift-invert block subspace iteration.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::{LinalgError, Llt, SymMatrix, check_dim, check_finite};

/// Subspace iterations [`lowest_modes`] makes before giving up with
/// [`LinalgError::NotConverged`]. Each one is a block of sparse triangular solves, an
/// M-orthonormalization and a Rayleigh–Ritz step.
pub const MAX_ITERATIONS: usize = 500;

/// The shift σ of the factored matrix `K + σ M`, as a fraction of the matrix scale
/// `mean(diag K) / mean(M)` (which is of the order of the largest eigenvalue).
pub const SHIFT_FRACTION: f64 = 1e-3;

/// The lowest modes of K φ = λ M φ orthogonal (in M) to a given null space.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Eigenvalues, ascending, rad²/s² when K is N/m and M kg.
    pub values: Vec<f64>,
    /// Eigenvectors, one Vec of length n per value, M-orthonormal (φᵢᵀ M φⱼ = δᵢⱼ) and
    /// M-orthogonal to the deflated vectors.
    pub vectors: Vec<Vec<f64>>,
    /// Subspace iterations used (shift-invert block solves after the random start block; 0
    /// when the block spans the whole complement of the deflated space, where the first
    /// Rayleigh–Ritz step is exact).
    pub iterations: usize,
}

/// Relative size (to the mean diagonal of K) of the residual floor for near-zero modes.
pub const MECHANISM_FLOOR: f64 = 1e-6;

/// The `count` smallest eigenpairs of `K φ = λ M φ` whose eigenvectors are M-orthogonal to
/// the span of `deflate`, with `M = diag(mass)`.
///
/// - `k`: symmetric positive semi-definite (a free body's stiffness); its null space must be
///   contained in the span of `deflate`, otherwise the undeflated null vectors come first
///   and their relative residual (below) is rounding noise, which fails to converge;
/// - `mass`: `n` finite positive lumped masses;
/// - `deflate`: vectors of length `n` spanning the space to exclude (typically the 6 rigid
///   modes; need not be orthonormal, linearly dependent ones are dropped; may be empty);
/// - `count`: modes wanted, at most `n − deflate.len()`; 0 returns no modes;
/// - `tol`: each returned pair meets `‖Kφ − λMφ‖₂ ≤ tol · (‖Kφ‖₂ + |λ| ‖Mφ‖₂ + f ‖φ‖₂)`,
///   `f` = [`MECHANISM_FLOOR`] × mean diag(K): the floor lets mechanisms (λ ≈ 0 beyond the
///   deflated vectors, e.g. two parts of a mesh hinged at one node) converge, whose residual
///   is round-off relative to nothing.
///
/// Method: shift-invert block subspace iteration with the sparse Cholesky of `K + σ M`,
/// `σ = SHIFT_FRACTION · mean(diag K) / mean(M)` (σ = 1 if that is not positive), block size
/// `p = min(n − deflate.len(), max(2·count, count + 8))`, starting from a deterministic
/// pseudo-random block. Every iteration maps the block `X ← (K + σM)⁻¹ M X`,
/// M-orthonormalizes it against the deflated vectors and itself (modified Gram–Schmidt,
/// two passes), and makes a Rayleigh–Ritz step on `XᵀKX`. A Ritz pair converges as
/// `((λᵢ + σ) / (λ_{p+1} + σ))^iterations`. Fails with [`LinalgError::NotConverged`] after
/// [`MAX_ITERATIONS`].
///
/// Errors: [`LinalgError::Dimension`] for a `mass` or `deflate` vector of the wrong length,
/// [`LinalgError::Mass`], [`LinalgError::NonFinite`] (in `k`),
/// [`LinalgError::NonFiniteVector`] (in `deflate`), [`LinalgError::ModeCount`],
/// [`LinalgError::Tolerance`], [`LinalgError::Pivot`] when `K + σM` is not positive definite
/// (K indefinite), [`LinalgError::NotConverged`].
pub fn lowest_modes(
    k: &SymMatrix,
    mass: &[f64],
    deflate: &[Vec<f64>],
    count: usize,
    tol: f64,
) -> Result<Modes, LinalgError> {
    let n = k.dim();
    check_dim(n, mass.len())?;
    if let Some((index, &value)) = mass
        .iter()
        .enumerate()
        .find(|&(_, &m)| !(m.is_finite() && m > 0.0))
    {
        return Err(LinalgError::Mass { index, value });
    }
    check_finite(k)?;
    for (index, d) in deflate.iter().enumerate() {
        check_dim(n, d.len())?;
        if d.iter().any(|v| !v.is_finite()) {
            return Err(LinalgError::NonFiniteVector { index });
        }
    }
    let available = n.saturating_sub(deflate.len());
    if count > available {
        return Err(LinalgError::ModeCount { count, available });
    }
    if !(tol.is_finite() && tol > 0.0) {
        return Err(LinalgError::Tolerance { tol });
    }
    if count == 0 {
        return Ok(Modes {
            values: Vec::new(),
            vectors: Vec::new(),
            iterations: 0,
        });
    }

    let basis = m_orthonormal_basis(deflate, mass);
    let p = available.min((2 * count).max(count + 8));

    // K + σM and its Cholesky factor.
    let diag_mean = (0..n).map(|i| k.get(i, i)).sum::<f64>() / n as f64;
    let mass_mean = mass.iter().sum::<f64>() / n as f64;
    let scale = diag_mean / mass_mean;
    let sigma = if scale.is_finite() && scale > 0.0 {
        SHIFT_FRACTION * scale
    } else {
        1.0
    };
    let mut shifted = k.clone();
    for (i, &m) in mass.iter().enumerate() {
        let s = shifted
            .slot(i, i)
            .ok_or_else(|| LinalgError::Analysis(format!("diagonal entry {i} not stored")))?;
        shifted.values_mut()[s] += sigma * m;
    }
    let mut llt = Llt::new(&shifted)?;
    llt.factorize(&shifted)?;

    let mut rng = SplitMix(0x6e61_7065_6d6f_6465);
    let mut x = DMatrix::<f64>::zeros(n, p);
    for v in x.as_mut_slice() {
        *v = rng.next();
    }
    let mut kx = DMatrix::<f64>::zeros(n, p);
    let mut iterations = 0;
    loop {
        m_orthonormalize(&mut x, &basis, mass, &mut rng);
        let (theta, worst) =
            rayleigh_ritz(k, mass, &mut x, &mut kx, count, MECHANISM_FLOOR * diag_mean)?;
        if worst <= tol {
            let vectors = (0..count)
                .map(|j| x.column(j).iter().copied().collect())
                .collect();
            return Ok(Modes {
                values: theta[..count].to_vec(),
                vectors,
                iterations,
            });
        }
        if iterations == MAX_ITERATIONS {
            return Err(LinalgError::NotConverged {
                iterations,
                residual: worst,
                tol,
            });
        }
        iterations += 1;
        for col in x.as_mut_slice().chunks_exact_mut(n) {
            for (v, &m) in col.iter_mut().zip(mass) {
                *v *= m;
            }
            llt.solve_in_place(col);
        }
    }
}

/// The Rayleigh–Ritz step on an M-orthonormal block `x`: replaces `x` by its Ritz vectors
/// (ascending Ritz values) and `kx` by `K x`; returns the Ritz values and the largest
/// relative residual among the first `count` pairs.
fn rayleigh_ritz(
    k: &SymMatrix,
    mass: &[f64],
    x: &mut DMatrix<f64>,
    kx: &mut DMatrix<f64>,
    count: usize,
    floor: f64,
) -> Result<(Vec<f64>, f64), LinalgError> {
    let n = x.nrows();
    let p = x.ncols();
    for (xc, kc) in x
        .as_slice()
        .chunks_exact(n)
        .zip(kx.as_mut_slice().chunks_exact_mut(n))
    {
        k.mul_vec(xc, kc);
    }
    let h = x.tr_mul(kx);
    let h = (&h + h.transpose()) * 0.5;
    let eig = SymmetricEigen::try_new(h, f64::EPSILON, 10_000).ok_or_else(|| {
        LinalgError::Analysis("dense symmetric eigensolver did not converge".into())
    })?;
    let mut order: Vec<usize> = (0..p).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let theta: Vec<f64> = order.iter().map(|&j| eig.eigenvalues[j]).collect();
    let q = DMatrix::from_fn(p, p, |i, j| eig.eigenvectors[(i, order[j])]);
    *x = &*x * &q;
    *kx = &*kx * &q;
    let mut worst: f64 = 0.0;
    for (j, &lambda) in theta.iter().enumerate().take(count) {
        let (mut r2, mut k2, mut m2, mut x2) = (0.0, 0.0, 0.0, 0.0);
        for ((&xi, &ki), &mi) in x.column(j).iter().zip(kx.column(j).iter()).zip(mass) {
            let mx = mi * xi;
            r2 += (ki - lambda * mx).powi(2);
            k2 += ki * ki;
            m2 += mx * mx;
            x2 += xi * xi;
        }
        let denom = k2.sqrt() + lambda.abs() * m2.sqrt() + floor * x2.sqrt();
        let rel = if denom > 0.0 {
            r2.sqrt() / denom
        } else {
            f64::INFINITY
        };
        worst = worst.max(if rel.is_nan() { f64::INFINITY } else { rel });
    }
    Ok((theta, worst))
}

/// `aᵀ M b`.
fn m_dot(a: &[f64], b: &[f64], mass: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(mass)
        .map(|((&x, &y), &m)| x * m * y)
        .sum()
}

/// Subtracts from `v` its M-projections on the M-orthonormal `against` (one pass).
fn m_project_out<'a>(v: &mut [f64], against: impl Iterator<Item = &'a [f64]>, mass: &[f64]) {
    for u in against {
        let c = m_dot(u, v, mass);
        for (vi, &ui) in v.iter_mut().zip(u) {
            *vi -= c * ui;
        }
    }
}

/// A component left after orthogonalization below this fraction of the vector's M-norm is
/// taken as linear dependence.
const DEPENDENT: f64 = 1e-10;

/// An M-orthonormal basis of the span of `vectors` (dependent vectors dropped).
fn m_orthonormal_basis(vectors: &[Vec<f64>], mass: &[f64]) -> Vec<Vec<f64>> {
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(vectors.len());
    for v in vectors {
        let mut w = v.clone();
        let before = m_dot(&w, &w, mass).sqrt();
        for _ in 0..2 {
            m_project_out(&mut w, basis.iter().map(Vec::as_slice), mass);
        }
        let after = m_dot(&w, &w, mass).sqrt();
        if after > DEPENDENT * before && after > 0.0 {
            w.iter_mut().for_each(|x| *x /= after);
            basis.push(w);
        }
    }
    basis
}

/// M-orthonormalizes the columns of `x` against `basis` and each other (modified
/// Gram–Schmidt, two passes); a column that turns out dependent is replaced by a fresh
/// pseudo-random one.
fn m_orthonormalize(x: &mut DMatrix<f64>, basis: &[Vec<f64>], mass: &[f64], rng: &mut SplitMix) {
    let n = x.nrows();
    let p = x.ncols();
    let data = x.as_mut_slice();
    for j in 0..p {
        let (done, rest) = data.split_at_mut(j * n);
        let col = &mut rest[..n];
        for _attempt in 0..4 {
            let before = m_dot(col, col, mass).sqrt();
            for _ in 0..2 {
                m_project_out(col, basis.iter().map(Vec::as_slice), mass);
                m_project_out(col, done.chunks_exact(n), mass);
            }
            let after = m_dot(col, col, mass).sqrt();
            if after.is_finite() && after > DEPENDENT * before && after > 0.0 {
                col.iter_mut().for_each(|v| *v /= after);
                break;
            }
            col.iter_mut().for_each(|v| *v = rng.next());
        }
    }
}

/// SplitMix64: deterministic pseudo-random start vectors in [-1, 1).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A free 3-D spring lattice: `nx × ny × nz` nodes on a jittered unit grid, axial springs
    /// of random stiffness along the edges, face diagonals and body diagonals of every cell;
    /// random lumped masses. Returns (K, masses, the 6 rigid modes: 3 translations and 3
    /// rotations about the origin, neither normalized nor orthogonal).
    fn lattice(nx: usize, ny: usize, nz: usize, seed: u64) -> (SymMatrix, Vec<f64>, Vec<Vec<f64>>) {
        let mut rng = SplitMix(seed);
        let id = |i: usize, j: usize, l: usize| (l * ny + j) * nx + i;
        let nodes = nx * ny * nz;
        let mut pos = vec![[0.0; 3]; nodes];
        for l in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    pos[id(i, j, l)] = [
                        i as f64 + 0.15 * rng.next(),
                        j as f64 + 0.15 * rng.next(),
                        l as f64 + 0.15 * rng.next(),
                    ];
                }
            }
        }
        let mut springs = Vec::new();
        for l in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    for dl in 0..2 {
                        for dj in 0..2 {
                            for di in 0..2 {
                                if (di, dj, dl) == (0, 0, 0)
                                    || i + di >= nx
                                    || j + dj >= ny
                                    || l + dl >= nz
                                {
                                    continue;
                                }
                                springs.push((id(i, j, l), id(i + di, j + dj, l + dl)));
                            }
                        }
                    }
                    // The other diagonals of the cell's faces and body.
                    for (a, b) in [
                        ((i + 1, j, l), (i, j + 1, l)),
                        ((i + 1, j, l), (i, j, l + 1)),
                        ((i, j + 1, l), (i, j, l + 1)),
                        ((i + 1, j, l), (i, j + 1, l + 1)),
                        ((i, j + 1, l), (i + 1, j, l + 1)),
                        ((i, j, l + 1), (i + 1, j + 1, l)),
                    ] {
                        if a.0 < nx && a.1 < ny && a.2 < nz && b.0 < nx && b.1 < ny && b.2 < nz {
                            springs.push((id(a.0, a.1, a.2), id(b.0, b.1, b.2)));
                        }
                    }
                }
            }
        }
        let n = 3 * nodes;
        let mut pairs = Vec::new();
        for &(a, b) in &springs {
            for r in 0..3 {
                for c in 0..3 {
                    pairs.push((3 * a + r, 3 * a + c));
                    pairs.push((3 * b + r, 3 * b + c));
                    pairs.push((3 * a + r, 3 * b + c));
                }
            }
        }
        let mut k = SymMatrix::from_pattern(n, pairs);
        for &(a, b) in &springs {
            let d: Vec<f64> = (0..3).map(|c| pos[b][c] - pos[a][c]).collect();
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            let e: Vec<f64> = d.iter().map(|v| v / len).collect();
            let stiff = 1000.0 * (1.0 + 0.5 * rng.next());
            let mut add = |i: usize, j: usize, v: f64| {
                // Each symmetric pair once: blocks on the diagonal only for i ≥ j.
                if let Some(s) = k.slot(i, j) {
                    k.values_mut()[s] += v;
                }
            };
            for r in 0..3 {
                for c in 0..3 {
                    let v = stiff * e[r] * e[c];
                    if r >= c {
                        add(3 * a + r, 3 * a + c, v);
                        add(3 * b + r, 3 * b + c, v);
                    }
                    add(3 * a + r, 3 * b + c, -v);
                }
            }
        }
        let mass: Vec<f64> = (0..n)
            .map(|i| 0.01 * (1.25 + 0.75 * SplitMix(seed ^ (i as u64 / 3)).next()))
            .collect();
        let mut rigid = Vec::new();
        for c in 0..3 {
            let mut t = vec![0.0; n];
            for a in 0..nodes {
                t[3 * a + c] = 1.0;
            }
            rigid.push(t);
        }
        for axis in 0..3 {
            let mut w = [0.0; 3];
            w[axis] = 1.0;
            let mut r = vec![0.0; n];
            for (a, x) in pos.iter().enumerate() {
                r[3 * a] = w[1] * x[2] - w[2] * x[1];
                r[3 * a + 1] = w[2] * x[0] - w[0] * x[2];
                r[3 * a + 2] = w[0] * x[1] - w[1] * x[0];
            }
            rigid.push(r);
        }
        (k, mass, rigid)
    }

    /// Dense oracle: all eigenpairs of `M^{-1/2} K M^{-1/2}` restricted to the complement of
    /// `M^{1/2} · span(deflate)` (the deflated directions shifted far above the spectrum),
    /// ascending, as (λ, φ = M^{-1/2} y).
    fn dense_modes(k: &SymMatrix, mass: &[f64], deflate: &[Vec<f64>]) -> (Vec<f64>, DMatrix<f64>) {
        let n = k.dim();
        let kd = k.to_dense();
        let s: Vec<f64> = mass.iter().map(|m| 1.0 / m.sqrt()).collect();
        let mut a = DMatrix::from_fn(n, n, |i, j| s[i] * kd[i * n + j] * s[j]);
        // Orthonormal basis (Euclidean) of M^{1/2} D.
        let unit = vec![1.0; n];
        let scaled: Vec<Vec<f64>> = deflate
            .iter()
            .map(|d| d.iter().zip(mass).map(|(v, m)| v * m.sqrt()).collect())
            .collect();
        let q = m_orthonormal_basis(&scaled, &unit);
        let big = 1e3 * a.norm();
        let p = DMatrix::from_fn(n, n, |i, j| {
            let qq: f64 = q.iter().map(|v| v[i] * v[j]).sum();
            f64::from(u8::from(i == j)) - qq
        });
        a = &p * &a * &p;
        for v in &q {
            for i in 0..n {
                for j in 0..n {
                    a[(i, j)] += big * v[i] * v[j];
                }
            }
        }
        let eig = SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]));
        let m = n - q.len();
        let values = order[..m].iter().map(|&j| eig.eigenvalues[j]).collect();
        let phi = DMatrix::from_fn(n, m, |i, j| s[i] * eig.eigenvectors[(i, order[j])]);
        (values, phi)
    }

    /// The largest relative residual of the pairs, as [`lowest_modes`] defines it.
    fn worst_residual(k: &SymMatrix, mass: &[f64], modes: &Modes) -> f64 {
        let n = k.dim();
        let mut kx = vec![0.0; n];
        let mut worst: f64 = 0.0;
        for (&lambda, v) in modes.values.iter().zip(&modes.vectors) {
            k.mul_vec(v, &mut kx);
            let r: f64 = (0..n)
                .map(|i| (kx[i] - lambda * mass[i] * v[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            let kn = kx.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mn = (0..n).map(|i| (mass[i] * v[i]).powi(2)).sum::<f64>().sqrt();
            worst = worst.max(r / (kn + lambda.abs() * mn));
        }
        worst
    }

    /// The largest deviation from M-orthonormality of the vectors, and the largest
    /// M-cosine between a vector and a deflated one.
    fn orthogonality(mass: &[f64], modes: &Modes, deflate: &[Vec<f64>]) -> (f64, f64) {
        let mut ortho: f64 = 0.0;
        for (i, a) in modes.vectors.iter().enumerate() {
            for (j, b) in modes.vectors.iter().enumerate() {
                let want = f64::from(u8::from(i == j));
                ortho = ortho.max((m_dot(a, b, mass) - want).abs());
            }
        }
        let mut defl: f64 = 0.0;
        for d in deflate {
            let dn = m_dot(d, d, mass).sqrt();
            for a in &modes.vectors {
                defl = defl.max(m_dot(a, d, mass).abs() / dn);
            }
        }
        (ortho, defl)
    }

    /// Checks `modes` against the dense oracle: values to `1e-8` relative, every vector in
    /// the oracle's eigenspace of its value (the span of the oracle vectors whose values lie
    /// within `1e-6` relative, so that degenerate clusters may come in any rotation).
    fn check_against_oracle(k: &SymMatrix, mass: &[f64], deflate: &[Vec<f64>], modes: &Modes) {
        let (values, phi) = dense_modes(k, mass, deflate);
        let lmax = values.last().copied().unwrap_or(1.0);
        for (i, (&got, &want)) in modes.values.iter().zip(&values).enumerate() {
            assert!(
                (got - want).abs() <= 1e-8 * want.abs().max(1e-6 * lmax),
                "value {i}: {got} vs oracle {want}"
            );
            let cluster: Vec<usize> = (0..values.len())
                .filter(|&j| (values[j] - want).abs() <= 1e-6 * want.abs().max(1e-6 * lmax))
                .collect();
            let v = &modes.vectors[i];
            // M-projection of v on the cluster's M-orthonormal oracle vectors.
            let mut rest = v.clone();
            for &j in &cluster {
                let u: Vec<f64> = phi.column(j).iter().copied().collect();
                let c = m_dot(&u, v, mass);
                for (r, ui) in rest.iter_mut().zip(&u) {
                    *r -= c * ui;
                }
            }
            let off = m_dot(&rest, &rest, mass).sqrt();
            assert!(
                off <= 1e-6,
                "vector {i} leaves its oracle eigenspace by {off}"
            );
        }
    }

    #[test]
    fn modes_match_dense_oracle_on_a_free_lattice() {
        let (k, mass, rigid) = lattice(4, 3, 3, 7);
        assert_eq!(k.dim(), 108);
        let modes = lowest_modes(&k, &mass, &rigid, 12, 1e-11).expect("converges");
        assert_eq!(modes.values.len(), 12);
        assert!(modes.values.windows(2).all(|w| w[0] <= w[1]));
        assert!(
            modes.values[0] > 0.0,
            "a rigid mode leaked: {}",
            modes.values[0]
        );
        assert!(worst_residual(&k, &mass, &modes) <= 1e-11);
        let (ortho, defl) = orthogonality(&mass, &modes, &rigid);
        assert!(ortho <= 1e-10 && defl <= 1e-10, "{ortho} {defl}");
        check_against_oracle(&k, &mass, &rigid, &modes);
        assert!(modes.iterations > 0);
    }

    #[test]
    fn modes_with_the_whole_complement_in_the_block() {
        // 2 x 2 x 2 nodes: 24 unknowns, 18 elastic modes; ask for all of them.
        let (k, mass, rigid) = lattice(2, 2, 2, 3);
        let modes = lowest_modes(&k, &mass, &rigid, 18, 1e-10).expect("converges");
        assert_eq!(modes.values.len(), 18);
        check_against_oracle(&k, &mass, &rigid, &modes);
        let (ortho, defl) = orthogonality(&mass, &modes, &rigid);
        assert!(ortho <= 1e-10 && defl <= 1e-10, "{ortho} {defl}");
    }

    #[test]
    fn modes_with_dependent_deflation_vectors() {
        let (k, mass, mut rigid) = lattice(3, 3, 2, 11);
        let extra: Vec<f64> = rigid[0]
            .iter()
            .zip(&rigid[4])
            .map(|(a, b)| 2.0 * a - 0.5 * b)
            .collect();
        rigid.push(extra);
        let modes = lowest_modes(&k, &mass, &rigid, 8, 1e-10).expect("converges");
        check_against_oracle(&k, &mass, &rigid[..6], &modes);
    }

    #[test]
    fn modes_without_deflation_find_the_rigid_modes_of_a_grounded_lattice() {
        // Ground the lattice (add a diagonal spring to every unknown): K is SPD, no null
        // space, nothing to deflate.
        let (mut k, mass, _) = lattice(3, 2, 2, 5);
        for i in 0..k.dim() {
            let s = k.slot(i, i).expect("diagonal");
            k.values_mut()[s] += 0.5;
        }
        let modes = lowest_modes(&k, &mass, &[], 6, 1e-10).expect("converges");
        check_against_oracle(&k, &mass, &[], &modes);
    }

    #[test]
    fn modes_of_a_2000_unknown_lattice() {
        let (k, mass, rigid) = lattice(9, 9, 8, 1);
        assert_eq!(k.dim(), 1944);
        let tol = 1e-10;
        let start = std::time::Instant::now();
        let modes = lowest_modes(&k, &mass, &rigid, 20, tol).expect("converges");
        let elapsed = start.elapsed();
        println!(
            "modes: n = {}, 20 modes, {} iterations, {:.3} s (λ from {:.4e} to {:.4e})",
            k.dim(),
            modes.iterations,
            elapsed.as_secs_f64(),
            modes.values[0],
            modes.values[19]
        );
        assert_eq!(modes.values.len(), 20);
        assert!(modes.values.windows(2).all(|w| w[0] <= w[1]));
        assert!(modes.values[0] > 0.0);
        let worst = worst_residual(&k, &mass, &modes);
        assert!(worst <= tol, "residual {worst}");
        let (ortho, defl) = orthogonality(&mass, &modes, &rigid);
        assert!(ortho <= 1e-10 && defl <= 1e-10, "{ortho} {defl}");
    }

    #[test]
    fn modes_zero_count_is_empty() {
        let (k, mass, rigid) = lattice(2, 2, 2, 1);
        let modes = lowest_modes(&k, &mass, &rigid, 0, 1e-8).expect("empty");
        assert!(modes.values.is_empty() && modes.vectors.is_empty());
    }

    #[test]
    fn modes_input_errors() {
        let (k, mass, rigid) = lattice(2, 2, 2, 1);
        assert_eq!(
            lowest_modes(&k, &mass, &rigid, 19, 1e-8),
            Err(LinalgError::ModeCount {
                count: 19,
                available: 18
            })
        );
        let mut bad = mass.clone();
        bad[5] = 0.0;
        assert_eq!(
            lowest_modes(&k, &bad, &rigid, 3, 1e-8),
            Err(LinalgError::Mass {
                index: 5,
                value: 0.0
            })
        );
        bad[5] = -1.0;
        assert!(matches!(
            lowest_modes(&k, &bad, &rigid, 3, 1e-8),
            Err(LinalgError::Mass { index: 5, .. })
        ));
        bad[5] = f64::NAN;
        assert!(matches!(
            lowest_modes(&k, &bad, &rigid, 3, 1e-8),
            Err(LinalgError::Mass { index: 5, .. })
        ));
        assert_eq!(
            lowest_modes(&k, &mass[..23], &rigid, 3, 1e-8),
            Err(LinalgError::Dimension {
                expected: 24,
                got: 23
            })
        );
        let mut kn = k.clone();
        let s = kn.slot(4, 1).expect("in pattern");
        kn.values_mut()[s] = f64::NAN;
        assert_eq!(
            lowest_modes(&kn, &mass, &rigid, 3, 1e-8),
            Err(LinalgError::NonFinite { slot: s })
        );
        let mut rn = rigid.clone();
        rn[2][0] = f64::INFINITY;
        assert_eq!(
            lowest_modes(&k, &mass, &rn, 3, 1e-8),
            Err(LinalgError::NonFiniteVector { index: 2 })
        );
        let mut rs = rigid.clone();
        rs[3].pop();
        assert!(matches!(
            lowest_modes(&k, &mass, &rs, 3, 1e-8),
            Err(LinalgError::Dimension { .. })
        ));
        assert_eq!(
            lowest_modes(&k, &mass, &rigid, 3, 0.0),
            Err(LinalgError::Tolerance { tol: 0.0 })
        );
        // A null vector left undeflated cannot meet a relative residual: an error, not
        // silent garbage.
        assert!(matches!(
            lowest_modes(&k, &mass, &rigid[..5], 3, 1e-10),
            Err(LinalgError::NotConverged { .. })
        ));
    }
}
