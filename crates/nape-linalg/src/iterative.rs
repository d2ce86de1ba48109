//! Krylov solvers: preconditioned conjugate gradients and restarted GMRES.

use crate::SymMatrix;

/// `z = P⁻¹ r` for an approximation `P` of the system matrix.
pub trait Preconditioner {
    /// Applies the preconditioner to `r`, writing `z`.
    fn apply(&mut self, r: &[f64], z: &mut [f64]);
}

/// The identity preconditioner (plain CG / GMRES).
impl Preconditioner for () {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
    }
}

/// What an iterative solve reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterInfo {
    /// Iterations (matrix-vector products after the initial residual).
    pub iterations: usize,
    /// Final relative residual `|b − A x| / |b|` (absolute when `b = 0`).
    pub relative_residual: f64,
    /// Whether the tolerance was reached.
    pub converged: bool,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn residual(a: &SymMatrix, b: &[f64], x: &[f64], r: &mut [f64]) {
    a.mul_vec(x, r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
}

/// Preconditioned conjugate gradients for symmetric positive definite `a` (and an SPD
/// preconditioner), starting from the guess in `x`, until `|b − A x| ≤ tol |b|` or
/// `max_iter` iterations.
pub fn pcg(
    a: &SymMatrix,
    b: &[f64],
    x: &mut [f64],
    precond: &mut impl Preconditioner,
    tol: f64,
    max_iter: usize,
) -> IterInfo {
    let n = b.len();
    let bn = norm(b);
    let scale = if bn > 0.0 { bn } else { 1.0 };
    let mut r = vec![0.0; n];
    residual(a, b, x, &mut r);
    let mut rel = norm(&r) / scale;
    if rel <= tol {
        return IterInfo {
            iterations: 0,
            relative_residual: rel,
            converged: true,
        };
    }
    let mut z = vec![0.0; n];
    precond.apply(&r, &mut z);
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    for it in 1..=max_iter {
        a.mul_vec(&p, &mut q);
        let pq = dot(&p, &q);
        if pq <= 0.0 || !pq.is_finite() {
            return IterInfo {
                iterations: it,
                relative_residual: rel,
                converged: false,
            };
        }
        let alpha = rz / pq;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        rel = norm(&r) / scale;
        if rel <= tol {
            return IterInfo {
                iterations: it,
                relative_residual: rel,
                converged: true,
            };
        }
        precond.apply(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    IterInfo {
        iterations: max_iter,
        relative_residual: rel,
        converged: false,
    }
}

/// Restarted GMRES(`restart`) with right preconditioning, for any nonsingular `a` (here
/// symmetric, possibly indefinite, such as a KKT matrix) and any preconditioner (a stale
/// `L D Lᵀ` of a nearby matrix), from the guess in `x`, until the true residual satisfies
/// `|b − A x| ≤ tol |b|` or `max_iter` total iterations.
pub fn gmres(
    a: &SymMatrix,
    b: &[f64],
    x: &mut [f64],
    precond: &mut impl Preconditioner,
    tol: f64,
    restart: usize,
    max_iter: usize,
) -> IterInfo {
    let n = b.len();
    let m = restart.max(1);
    let bn = norm(b);
    let scale = if bn > 0.0 { bn } else { 1.0 };
    let mut r = vec![0.0; n];
    let mut w = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(m + 1);
    let mut h = vec![vec![0.0; m]; m + 1];
    let (mut cs, mut sn, mut g) = (vec![0.0; m], vec![0.0; m], vec![0.0; m + 1]);
    let mut total = 0usize;
    loop {
        residual(a, b, x, &mut r);
        let beta = norm(&r);
        let rel = beta / scale;
        if rel <= tol || total >= max_iter || !rel.is_finite() {
            return IterInfo {
                iterations: total,
                relative_residual: rel,
                converged: rel <= tol,
            };
        }
        basis.clear();
        basis.push(r.iter().map(|v| v / beta).collect());
        g.fill(0.0);
        g[0] = beta;
        let mut k_used = 0;
        for k in 0..m {
            if total >= max_iter {
                break;
            }
            total += 1;
            precond.apply(&basis[k], &mut z);
            a.mul_vec(&z, &mut w);
            for (j, v) in basis.iter().enumerate() {
                let hj = dot(&w, v);
                h[j][k] = hj;
                for i in 0..n {
                    w[i] -= hj * v[i];
                }
            }
            let hk1 = norm(&w);
            h[k + 1][k] = hk1;
            for j in 0..k {
                let t = cs[j] * h[j][k] + sn[j] * h[j + 1][k];
                h[j + 1][k] = -sn[j] * h[j][k] + cs[j] * h[j + 1][k];
                h[j][k] = t;
            }
            let d = (h[k][k] * h[k][k] + h[k + 1][k] * h[k + 1][k]).sqrt();
            if d == 0.0 {
                k_used = k;
                break;
            }
            cs[k] = h[k][k] / d;
            sn[k] = h[k + 1][k] / d;
            h[k][k] = d;
            h[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            k_used = k + 1;
            if g[k + 1].abs() / scale <= tol || hk1 == 0.0 {
                break;
            }
            basis.push(w.iter().map(|v| v / hk1).collect());
        }
        // Back substitution for y, then x += P⁻¹ (V y).
        let mut y = vec![0.0; k_used];
        for i in (0..k_used).rev() {
            let mut s = g[i];
            for j in i + 1..k_used {
                s -= h[i][j] * y[j];
            }
            y[i] = s / h[i][i];
        }
        w.fill(0.0);
        for (j, yj) in y.iter().enumerate() {
            for i in 0..n {
                w[i] += yj * basis[j][i];
            }
        }
        precond.apply(&w, &mut z);
        for i in 0..n {
            x[i] += z[i];
        }
        if k_used == 0 {
            residual(a, b, x, &mut r);
            let rel = norm(&r) / scale;
            return IterInfo {
                iterations: total,
                relative_residual: rel,
                converged: rel <= tol,
            };
        }
    }
}
