//! nape's sparse linear algebra: concrete `f64` kernels over [faer], kept in one crate so that
//! faer's generic code is instantiated (and optimised) here only (DESIGN §5).
//!
//! - [`SymMatrix`] and [`Assembly`]: a symmetric matrix stored as its lower triangle in
//!   compressed sparse columns, whose pattern is found once from a first, collecting pass of
//!   the assembly code and whose values are refilled every step by replaying the same
//!   sequence of [`Assembly::add`] calls (no search, no allocation);
//! - [`Ldlt`]: sparse `L D Lᵀ` with the fill-reducing ordering and symbolic factorization
//!   computed once and reused for every numeric refactorization; with expected pivot signs it
//!   is the regularised (quasi-definite) `L D Lᵀ` that solves KKT systems `[A Gᵀ; G −εI]`;
//! - [`Llt`]: sparse Cholesky for SPD systems, same reuse;
//! - [`pcg`] and [`gmres`]: preconditioned conjugate gradients (SPD) and restarted, right-
//!   preconditioned GMRES (any nonsingular system), taking any [`Preconditioner`] — a stale
//!   factorization of a nearby matrix is the intended one.
//!
//! ```
//! use nape_linalg::{Assembly, Ldlt};
//! // 2x2 SPD matrix [[4, 1], [1, 3]] assembled twice: once to find the pattern, once to fill.
//! let fill = |a: &mut Assembly| {
//!     a.add(0, 0, 4.0);
//!     a.add(1, 0, 1.0);
//!     a.add(1, 1, 3.0);
//! };
//! let mut asm = Assembly::collect(2);
//! fill(&mut asm);
//! asm.finish_pattern();
//! asm.begin();
//! fill(&mut asm);
//! asm.end().expect("same sequence of adds");
//! let mut ldlt = Ldlt::new(asm.matrix(), None).expect("symbolic");
//! ldlt.factorize(asm.matrix()).expect("numeric");
//! let mut x = vec![1.0, 2.0];
//! ldlt.solve_in_place(&mut x);
//! assert!((4.0 * x[0] + x[1] - 1.0).abs() < 1e-12 && (x[0] + 3.0 * x[1] - 2.0).abs() < 1e-12);
//! ```

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

mod iterative;
mod modes;
pub use iterative::{IterInfo, Preconditioner, gmres, pcg};
pub use modes::{MAX_ITERATIONS, MECHANISM_FLOOR, Modes, SHIFT_FRACTION, lowest_modes};

/// Why a linear-algebra operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// faer could not allocate or analyse the matrix.
    #[error("sparse analysis failed: {0}")]
    Analysis(String),
    /// A numeric factorization met a zero (or, for LLT, non-positive) pivot.
    #[error(
        "numeric factorization failed at pivot {index} (matrix singular or not positive definite)"
    )]
    Pivot {
        /// The (permuted) pivot index.
        index: usize,
    },
    /// A value is NaN or infinite.
    #[error("matrix has a non-finite value at slot {slot}")]
    NonFinite {
        /// The value slot.
        slot: usize,
    },
    /// The replayed assembly did not make the same sequence of adds as the collecting pass.
    #[error("assembly replay made {got} adds, the pattern was collected from {expected}")]
    Replay {
        /// Adds in the collecting pass.
        expected: usize,
        /// Adds in this pass.
        got: usize,
    },
    /// Dimensions disagree.
    #[error("dimension mismatch: expected {expected}, got {got}")]
    Dimension {
        /// Expected size.
        expected: usize,
        /// Given size.
        got: usize,
    },
    /// More modes were requested than exist outside the deflated space.
    #[error("requested {count} modes, but only {available} (n minus the deflated vectors) exist")]
    ModeCount {
        /// Modes requested.
        count: usize,
        /// `n` minus the number of deflated vectors.
        available: usize,
    },
    /// A lumped mass is not finite and positive.
    #[error("mass {index} is {value}; lumped masses must be finite and positive")]
    Mass {
        /// The unknown whose mass it is.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// An input vector has a NaN or infinite entry.
    #[error("vector {index} has a non-finite entry")]
    NonFiniteVector {
        /// Which vector (e.g. of the deflation vectors).
        index: usize,
    },
    /// A convergence tolerance is not finite and positive.
    #[error("tolerance {tol} must be finite and positive")]
    Tolerance {
        /// The given tolerance.
        tol: f64,
    },
    /// An iterative eigensolver did not reach its tolerance.
    #[error(
        "eigensolver did not converge in {iterations} iterations: relative residual {residual:e} > tolerance {tol:e}"
    )]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// The largest relative residual of the wanted pairs at the end.
        residual: f64,
        /// The tolerance asked for.
        tol: f64,
    },
}

/// A symmetric `n × n` matrix: its lower triangle (row ≥ column) in compressed sparse
/// columns with sorted row indices.
#[derive(Debug, Clone, PartialEq)]
pub struct SymMatrix {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl SymMatrix {
    /// The matrix with the pattern of the given (row, column) pairs (either triangle; both
    /// orders name the same entry), all values zero. Diagonal entries are always included.
    pub fn from_pattern(n: usize, pairs: impl IntoIterator<Item = (usize, usize)>) -> SymMatrix {
        let mut cols: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for (i, j) in pairs {
            let (r, c) = if i >= j { (i, j) } else { (j, i) };
            assert!(
                r < n,
                "pattern entry ({i}, {j}) outside an {n} x {n} matrix"
            );
            cols[c].push(r);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for mut rows in cols {
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend(rows);
            col_ptr.push(row_idx.len());
        }
        let nnz = row_idx.len();
        SymMatrix {
            n,
            col_ptr,
            row_idx,
            values: vec![0.0; nnz],
        }
    }

    /// Dimension `n`.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Stored entries (lower triangle and diagonal).
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// The value slot of entry `(i, j)` (either order), if it is in the pattern.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if c >= self.n {
            return None;
        }
        let (lo, hi) = (self.col_ptr[c], self.col_ptr[c + 1]);
        self.row_idx[lo..hi].binary_search(&r).ok().map(|k| lo + k)
    }

    /// The stored values, one per slot.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The stored values, mutable.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// Entry `(i, j)` (0 outside the pattern).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.slot(i, j).map_or(0.0, |s| self.values[s])
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n);
        assert_eq!(y.len(), self.n);
        y.fill(0.0);
        for c in 0..self.n {
            let xc = x[c];
            let mut acc = 0.0;
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[k];
                let v = self.values[k];
                if r == c {
                    acc += v * xc;
                } else {
                    y[r] += v * xc;
                    acc += v * x[r];
                }
            }
            y[c] += acc;
        }
    }

    /// The full dense matrix, row major (for tests and small problems).
    pub fn to_dense(&self) -> Vec<f64> {
        let n = self.n;
        let mut d = vec![0.0; n * n];
        for c in 0..n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[k];
                d[r * n + c] = self.values[k];
                d[c * n + r] = self.values[k];
            }
        }
        d
    }

    /// The matrix keeping only the entries `(row, column)` (row ≥ column) that `keep`
    /// accepts, and for every slot of `self` its slot in the result (`usize::MAX` when
    /// dropped). Diagonal entries are always kept. For block preconditioners: factor the
    /// filtered matrix, iterate on the full one.
    pub fn filtered(&self, keep: impl Fn(usize, usize) -> bool) -> (SymMatrix, Vec<usize>) {
        let mut pairs = Vec::new();
        for c in 0..self.n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[k];
                if r == c || keep(r, c) {
                    pairs.push((r, c));
                }
            }
        }
        let m = SymMatrix::from_pattern(self.n, pairs);
        let mut map = vec![usize::MAX; self.nnz()];
        for c in 0..self.n {
            let (lo, hi) = (self.col_ptr[c], self.col_ptr[c + 1]);
            for (slot, &r) in map[lo..hi].iter_mut().zip(&self.row_idx[lo..hi]) {
                if r == c || keep(r, c) {
                    *slot = m.slot(r, c).unwrap_or(usize::MAX);
                }
            }
        }
        (m, map)
    }

    /// Copies the values of `self` into `target` through a slot map from
    /// [`SymMatrix::filtered`].
    pub fn copy_values_into(&self, target: &mut SymMatrix, map: &[usize]) {
        target.values.fill(0.0);
        for (k, &t) in map.iter().enumerate() {
            if t != usize::MAX {
                target.values[t] = self.values[k];
            }
        }
    }

    /// The first slot whose value is not finite, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.values.iter().position(|v| !v.is_finite())
    }

    fn faer(&self) -> SparseColMatRef<'_, usize, f64> {
        let symbolic = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        SparseColMatRef::new(symbolic, &self.values)
    }
}

/// Builds a [`SymMatrix`] from assembly code run twice: first collecting the entries it
/// touches ([`Assembly::collect`], then [`Assembly::finish_pattern`]), then every step
/// refilling the values by replaying the same sequence of [`Assembly::add`] calls between
/// [`Assembly::begin`] and [`Assembly::end`]. The replay costs one indexed add per call.
#[derive(Debug, Clone)]
pub struct Assembly {
    n: usize,
    pairs: Vec<(u32, u32)>,
    slots: Arc<[u32]>,
    cursor: usize,
    matrix: Option<SymMatrix>,
}

/// Something assembly code adds matrix entries to: an [`Assembly`], or an
/// [`AssemblyPart`] that another thread fills.
pub trait Adder {
    /// Adds `v` to entry `(i, j)` (and `(j, i)`), as [`Assembly::add`].
    fn add(&mut self, i: usize, j: usize, v: f64);
}

impl Adder for Assembly {
    #[inline]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        Assembly::add(self, i, j, v);
    }
}

/// A stretch of an assembly's replay filled on another thread: it replays the adds from a
/// given position into private values, which [`Assembly::absorb`] sums into the matrix.
#[derive(Debug, Clone)]
pub struct AssemblyPart {
    slots: Arc<[u32]>,
    cursor: usize,
    values: Vec<f64>,
}

impl AssemblyPart {
    /// Zeroes the values and starts replaying at add number `position`.
    pub fn reset(&mut self, position: usize) {
        self.values.fill(0.0);
        self.cursor = position;
    }

    /// The adds replayed so far, counted from the start of the whole sequence.
    pub fn position(&self) -> usize {
        self.cursor
    }
}

impl Adder for AssemblyPart {
    #[inline]
    fn add(&mut self, _i: usize, _j: usize, v: f64) {
        if let Some(&s) = self.slots.get(self.cursor) {
            self.values[s as usize] += v;
        }
        self.cursor += 1;
    }
}

impl Assembly {
    /// Starts the collecting pass of an `n × n` matrix.
    pub fn collect(n: usize) -> Assembly {
        Assembly {
            n,
            pairs: Vec::new(),
            slots: Arc::from(Vec::new()),
            cursor: 0,
            matrix: None,
        }
    }

    /// Whether the pattern has been built (replay mode).
    pub fn is_replaying(&self) -> bool {
        self.matrix.is_some()
    }

    /// Adds `v` to entry `(i, j)` and, for `i ≠ j`, to `(j, i)`: call it once per
    /// symmetric pair (for a symmetric block on the diagonal, only for `i ≥ j`).
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        match &mut self.matrix {
            None => {
                debug_assert!(i < self.n && j < self.n);
                self.pairs.push((i as u32, j as u32));
            }
            Some(m) => {
                if let Some(&s) = self.slots.get(self.cursor) {
                    m.values[s as usize] += v;
                }
                self.cursor += 1;
            }
        }
    }

    /// Ends the collecting pass: builds the pattern and the slot of every collected add.
    pub fn finish_pattern(&mut self) {
        let m = SymMatrix::from_pattern(
            self.n,
            self.pairs.iter().map(|&(i, j)| (i as usize, j as usize)),
        );
        self.slots = self
            .pairs
            .iter()
            .map(|&(i, j)| {
                m.slot(i as usize, j as usize)
                    .map_or(u32::MAX, |s| s as u32)
            })
            .collect::<Vec<u32>>()
            .into();
        self.pairs = Vec::new();
        self.matrix = Some(m);
        self.cursor = 0;
    }

    /// Starts a replay: zeroes the values.
    pub fn begin(&mut self) {
        if let Some(m) = &mut self.matrix {
            m.values.fill(0.0);
        }
        self.cursor = 0;
    }

    /// The number of adds made so far in this pass (collecting or replaying).
    pub fn position(&self) -> usize {
        match self.matrix {
            None => self.pairs.len(),
            Some(_) => self.cursor,
        }
    }

    /// In a replay, skips to add number `position` (the adds in between are made by
    /// [`AssemblyPart`]s).
    pub fn skip_to(&mut self, position: usize) {
        if self.matrix.is_some() {
            self.cursor = position;
        }
    }

    /// A part for another thread, replaying into its own values (empty before
    /// [`Assembly::finish_pattern`]).
    pub fn part(&self) -> AssemblyPart {
        AssemblyPart {
            slots: self.slots.clone(),
            cursor: 0,
            values: vec![0.0; self.matrix.as_ref().map_or(0, SymMatrix::nnz)],
        }
    }

    /// Adds a part's values into the matrix.
    pub fn absorb(&mut self, part: &AssemblyPart) {
        if let Some(m) = &mut self.matrix {
            for (v, p) in m.values.iter_mut().zip(&part.values) {
                *v += p;
            }
        }
    }

    /// Ends a replay; fails if it made a different number of adds than the collecting pass.
    pub fn end(&mut self) -> Result<(), LinalgError> {
        if self.cursor != self.slots.len() {
            return Err(LinalgError::Replay {
                expected: self.slots.len(),
                got: self.cursor,
            });
        }
        Ok(())
    }

    /// The matrix (empty before [`Assembly::finish_pattern`]).
    ///
    /// # Panics
    /// Before [`Assembly::finish_pattern`].
    pub fn matrix(&self) -> &SymMatrix {
        self.matrix
            .as_ref()
            .expect("Assembly::matrix called before finish_pattern")
    }

    /// The matrix, mutable (to add to its values directly by slot).
    ///
    /// # Panics
    /// Before [`Assembly::finish_pattern`].
    pub fn matrix_mut(&mut self) -> &mut SymMatrix {
        self.matrix
            .as_mut()
            .expect("Assembly::matrix_mut called before finish_pattern")
    }
}

/// Always supernodal: faer's automatic choice picked its simplicial factorization for small
/// FE systems (a 585-unknown slab), where it took a third of the step.
fn symbolic_params() -> CholeskySymbolicParams<'static> {
    CholeskySymbolicParams {
        supernodal_flop_ratio_threshold:
            faer::sparse::linalg::SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    }
}

fn symbolic_of(m: &SymMatrix) -> Result<SymbolicCholesky<usize>, LinalgError> {
    factorize_symbolic_cholesky(
        m.faer().symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        symbolic_params(),
    )
    .map_err(|e| LinalgError::Analysis(format!("{e:?}")))
}

/// The symbolic factorization of a KKT matrix whose last `n - n_primal` unknowns are
/// multipliers: AMD on the primal block, the multipliers eliminated last. The primal block
/// (SPD) is then factored first and the multipliers see its Schur complement, which is
/// stable for any size of the regularisation; eliminating a multiplier row early (as AMD on
/// the whole matrix may) divides by its tiny diagonal and wrecks the primal pivots.
///
/// The matrix is stored permuted (the pattern once, the values scattered at each
/// factorization) and faer factors it in identity order: faer's own permutation of the whole
/// matrix at every numeric factorization took 7 % of a step on the BodyParts3D neck.
fn symbolic_kkt(
    m: &SymMatrix,
    n_primal: usize,
) -> Result<(SymbolicCholesky<usize>, Permuted), LinalgError> {
    let n = m.dim();
    check_dim(n, n.max(n_primal))?;
    let mut col_ptr = Vec::with_capacity(n_primal + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for c in 0..n_primal {
        for k in m.col_ptr[c]..m.col_ptr[c + 1] {
            if m.row_idx[k] < n_primal {
                row_idx.push(m.row_idx[k]);
            }
        }
        col_ptr.push(row_idx.len());
    }
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    if n_primal > 0 {
        let sub =
            SymbolicSparseColMatRef::new_checked(n_primal, n_primal, &col_ptr, None, &row_idx);
        let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n_primal, row_idx.len()))
            .map_err(|_| LinalgError::Analysis("out of memory".into()))?;
        amd::order(
            &mut fwd[..n_primal],
            &mut inv[..n_primal],
            sub,
            amd::Control::default(),
            MemStack::new(&mut mem),
        )
        .map_err(|e| LinalgError::Analysis(format!("{e:?}")))?;
    }
    for i in n_primal..n {
        fwd[i] = i;
        inv[i] = i;
    }
    // The permuted pattern: entry (r, c) of `m` is entry (inv[r], inv[c]).
    let mut pairs = Vec::with_capacity(m.nnz());
    for c in 0..n {
        for &r in &m.row_idx[m.col_ptr[c]..m.col_ptr[c + 1]] {
            pairs.push((inv[r], inv[c]));
        }
    }
    let matrix = SymMatrix::from_pattern(n, pairs.iter().copied());
    let map = pairs
        .iter()
        .map(|&(r, c)| matrix.slot(r, c).unwrap_or(usize::MAX))
        .collect();
    // faer's symbolic analysis in identity order reads the upper triangle: the transpose of
    // our lower one (the numeric factorization then takes the lower one without copying).
    let mut up_ptr = vec![0usize; n + 1];
    for &r in &matrix.row_idx {
        up_ptr[r + 1] += 1;
    }
    for c in 0..n {
        up_ptr[c + 1] += up_ptr[c];
    }
    let mut fill = up_ptr.clone();
    let mut up_rows = vec![0usize; matrix.nnz()];
    for c in 0..n {
        for &r in &matrix.row_idx[matrix.col_ptr[c]..matrix.col_ptr[c + 1]] {
            up_rows[fill[r]] = c;
            fill[r] += 1;
        }
    }
    let upper = SymbolicSparseColMatRef::new_checked(n, n, &up_ptr, None, &up_rows);
    let symbolic = factorize_symbolic_cholesky(
        upper,
        Side::Upper,
        SymmetricOrdering::Identity,
        symbolic_params(),
    )
    .map_err(|e| LinalgError::Analysis(format!("{e:?}")))?;
    Ok((
        symbolic,
        Permuted {
            fwd,
            matrix,
            map,
            work: vec![0.0; n],
        },
    ))
}

/// A matrix kept in a fixed permuted order: `matrix[i][j] = A[fwd[i]][fwd[j]]`; `map` sends
/// each slot of A to its slot in `matrix`.
struct Permuted {
    fwd: Vec<usize>,
    matrix: SymMatrix,
    map: Vec<usize>,
    work: Vec<f64>,
}

fn check_finite(m: &SymMatrix) -> Result<(), LinalgError> {
    match m.first_non_finite() {
        Some(slot) => Err(LinalgError::NonFinite { slot }),
        None => Ok(()),
    }
}

fn check_dim(expected: usize, got: usize) -> Result<(), LinalgError> {
    if expected != got {
        return Err(LinalgError::Dimension { expected, got });
    }
    Ok(())
}

/// What a numeric factorization reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FactorInfo {
    /// Pivots that the regularisation replaced (their sign was wrong or they were tiny).
    pub regularized_pivots: usize,
}

/// Sparse `L D Lᵀ` of a symmetric matrix, with the ordering and symbolic factorization
/// computed once (from the pattern) and reused by every [`Ldlt::factorize`].
///
/// Given the expected sign of every pivot (`+1` for the primal unknowns of a KKT system, `−1`
/// for its multipliers), a pivot of the wrong sign or of magnitude below `epsilon` is
/// replaced by `sign · delta` (faer's dynamic regularisation): the factorization of a
/// quasi-definite matrix `[A Gᵀ; G −εI]` (A SPD, ε > 0) exists for every ordering
/// (Vanderbei 1995), and a rank-deficient `G` (redundant constraints) is regularised instead
/// of failing. Without signs it is the plain `L D Lᵀ`, which fails on zero pivots.
pub struct Ldlt {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    signs: Option<Vec<i8>>,
    epsilon: f64,
    delta: f64,
    mem: MemBuffer,
    factored: bool,
    par: Par,
    permuted: Option<Permuted>,
}

impl Ldlt {
    /// Analyses `pattern` (its values are not read): AMD ordering and symbolic factorization.
    /// `signs`, if given, are the expected pivot signs (see the type documentation).
    pub fn new(pattern: &SymMatrix, signs: Option<Vec<i8>>) -> Result<Ldlt, LinalgError> {
        if let Some(s) = &signs {
            check_dim(pattern.dim(), s.len())?;
        }
        Self::with_symbolic(symbolic_of(pattern)?, signs)
    }

    /// Analyses the pattern of a KKT matrix `[A Gᵀ; G −D]` whose first `n_primal` unknowns
    /// are primal (A SPD, expected pivots positive) and the rest multipliers (D ≥ 0,
    /// expected pivots negative), ordering the multipliers last (see [`Ldlt`]).
    pub fn new_kkt(pattern: &SymMatrix, n_primal: usize) -> Result<Ldlt, LinalgError> {
        let (symbolic, permuted) = symbolic_kkt(pattern, n_primal)?;
        // Signs in the permuted order.
        let signs = permuted
            .fwd
            .iter()
            .map(|&old| if old < n_primal { 1 } else { -1 })
            .collect();
        let mut l = Self::with_symbolic(symbolic, Some(signs))?;
        l.permuted = Some(permuted);
        Ok(l)
    }

    fn with_symbolic(
        symbolic: SymbolicCholesky<usize>,
        signs: Option<Vec<i8>>,
    ) -> Result<Ldlt, LinalgError> {
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem =
            MemBuffer::try_new(req).map_err(|_| LinalgError::Analysis("out of memory".into()))?;
        Ok(Ldlt {
            values: vec![0.0; symbolic.len_val()],
            symbolic,
            signs,
            epsilon: 1e-13,
            delta: 1e-8,
            mem,
            factored: false,
            par: Par::Seq,
            permuted: None,
        })
    }

    /// Threads for the numeric factorization and the solves (1: sequential; more uses
    /// faer's rayon parallelism on the supernodes).
    pub fn set_threads(&mut self, threads: usize) -> Result<(), LinalgError> {
        let par = if threads <= 1 {
            Par::Seq
        } else {
            Par::rayon(threads)
        };
        let req = StackReq::any_of(&[
            self.symbolic
                .factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
            self.symbolic.solve_in_place_scratch::<f64>(1, par),
        ]);
        self.mem =
            MemBuffer::try_new(req).map_err(|_| LinalgError::Analysis("out of memory".into()))?;
        self.par = par;
        Ok(())
    }

    /// Sets the regularisation thresholds (defaults `epsilon = 1e-13`, `delta = 1e-8`):
    /// pivots below `epsilon` in magnitude, or of the wrong sign, become `sign · delta`.
    pub fn set_regularization(&mut self, epsilon: f64, delta: f64) {
        self.epsilon = epsilon;
        self.delta = delta;
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.symbolic.nrows()
    }

    /// Entries of the factor `L` (a measure of its cost).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Whether a numeric factorization is available.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Numeric factorization of `m`, which must have the pattern given to [`Ldlt::new`].
    pub fn factorize(&mut self, m: &SymMatrix) -> Result<FactorInfo, LinalgError> {
        check_dim(self.dim(), m.dim())?;
        check_finite(m)?;
        self.factored = false;
        let reg = LdltRegularization {
            dynamic_regularization_signs: self.signs.as_deref(),
            dynamic_regularization_delta: if self.signs.is_some() {
                self.delta
            } else {
                0.0
            },
            dynamic_regularization_epsilon: if self.signs.is_some() {
                self.epsilon
            } else {
                0.0
            },
        };
        let stack = MemStack::new(&mut self.mem);
        let a = match self.permuted.as_mut() {
            Some(p) => {
                // The permuted pattern is exactly the image of `m`'s: every slot is written.
                for (&t, &v) in p.map.iter().zip(&m.values) {
                    p.matrix.values[t] = v;
                }
                p.matrix.faer()
            }
            None => m.faer(),
        };
        self.symbolic
            .factorize_numeric_ldlt(
                &mut self.values,
                a,
                Side::Lower,
                reg,
                self.par,
                stack,
                Default::default(),
            )
            .map_err(|e| match e {
                faer::linalg::cholesky::ldlt::factor::LdltError::ZeroPivot { index } => {
                    LinalgError::Pivot { index }
                }
            })?;
        // faer's sparse LDLT does not return its regularisation count; the solve's residual
        // tells the caller whether it matters.
        self.factored = true;
        Ok(FactorInfo::default())
    }

    /// Solves `A x = b` in place (`rhs` holds `b` and receives `x`) with the last numeric
    /// factorization. Does nothing useful before one; check [`Ldlt::is_factored`].
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        assert_eq!(rhs.len(), self.dim());
        let n = rhs.len();
        let lref = LdltRef::new(&self.symbolic, &self.values);
        let stack = MemStack::new(&mut self.mem);
        match self.permuted.as_mut() {
            Some(p) => {
                for (w, &old) in p.work.iter_mut().zip(&p.fwd) {
                    *w = rhs[old];
                }
                lref.solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(&mut p.work, n, 1),
                    self.par,
                    stack,
                );
                for (w, &old) in p.work.iter().zip(&p.fwd) {
                    rhs[old] = *w;
                }
            }
            None => lref.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(rhs, n, 1),
                self.par,
                stack,
            ),
        }
    }
}

impl std::fmt::Debug for Ldlt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ldlt")
            .field("dim", &self.dim())
            .field("factor_nnz", &self.factor_nnz())
            .field("factored", &self.factored)
            .finish()
    }
}

impl std::fmt::Debug for Llt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Llt")
            .field("dim", &self.dim())
            .field("factor_nnz", &self.factor_nnz())
            .field("factored", &self.factored)
            .finish()
    }
}

impl Preconditioner for Ldlt {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
        self.solve_in_place(z);
    }
}

/// Sparse Cholesky `L Lᵀ` of a symmetric positive definite matrix, symbolic part reused.
pub struct Llt {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    mem: MemBuffer,
    factored: bool,
}

impl Llt {
    /// Analyses `pattern` (values not read).
    pub fn new(pattern: &SymMatrix) -> Result<Llt, LinalgError> {
        let symbolic = symbolic_of(pattern)?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem =
            MemBuffer::try_new(req).map_err(|_| LinalgError::Analysis("out of memory".into()))?;
        Ok(Llt {
            values: vec![0.0; symbolic.len_val()],
            symbolic,
            mem,
            factored: false,
        })
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.symbolic.nrows()
    }

    /// Entries of the factor.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Numeric factorization; fails with [`LinalgError::Pivot`] if `m` is not positive
    /// definite.
    pub fn factorize(&mut self, m: &SymMatrix) -> Result<(), LinalgError> {
        check_dim(self.dim(), m.dim())?;
        check_finite(m)?;
        self.factored = false;
        let stack = MemStack::new(&mut self.mem);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.values,
                m.faer(),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                    LinalgError::Pivot { index }
                }
            })?;
        self.factored = true;
        Ok(())
    }

    /// Whether a numeric factorization is available.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Solves `A x = b` in place.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        assert_eq!(rhs.len(), self.dim());
        let n = rhs.len();
        let lref = LltRef::new(&self.symbolic, &self.values);
        let stack = MemStack::new(&mut self.mem);
        lref.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            stack,
        );
    }
}

impl Preconditioner for Llt {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
        self.solve_in_place(z);
    }
}

#[cfg(test)]
mod tests;
