use super::*;
use nalgebra::{DMatrix, DVector};

/// A deterministic pseudo-random sequence in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A sparse SPD matrix: a 1-D chain of 3x3 blocks plus random long-range couplings, made
/// diagonally dominant; as (pairs, values) of its lower triangle.
fn spd(n: usize, seed: u64) -> Vec<(usize, usize, f64)> {
    let mut rng = Lcg(seed);
    let mut e = Vec::new();
    let mut diag = vec![1.0; n];
    let mut push = |i: usize, j: usize, v: f64, diag: &mut Vec<f64>| {
        e.push((i, j, v));
        diag[i] += v.abs();
        diag[j] += v.abs();
    };
    for i in 1..n {
        push(i, i - 1, rng.next(), &mut diag);
        if i >= 3 {
            push(i, i - 3, rng.next(), &mut diag);
        }
        if i % 7 == 0 {
            let j = ((rng.next() + 1.0) * 0.5 * i as f64) as usize % i;
            push(i, j, rng.next(), &mut diag);
        }
    }
    for (i, d) in diag.into_iter().enumerate() {
        e.push((i, i, d));
    }
    e
}

fn assemble(n: usize, entries: &[(usize, usize, f64)]) -> Assembly {
    let mut a = Assembly::collect(n);
    for &(i, j, v) in entries {
        a.add(i, j, v);
    }
    a.finish_pattern();
    a.begin();
    for &(i, j, v) in entries {
        a.add(i, j, v);
    }
    a.end().expect("replay");
    a
}

fn dense(m: &SymMatrix) -> DMatrix<f64> {
    let n = m.dim();
    DMatrix::from_row_slice(n, n, &m.to_dense())
}

fn rhs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Lcg(seed);
    (0..n).map(|_| rng.next()).collect()
}

fn max_diff(a: &[f64], b: &DVector<f64>) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn assembly_sums_duplicates_and_mirrors() {
    let entries = [
        (0, 0, 1.0),
        (1, 0, 2.0),
        (0, 1, 3.0),
        (2, 2, 4.0),
        (1, 0, 0.5),
    ];
    let a = assemble(3, &entries);
    let m = a.matrix();
    assert_eq!(m.get(1, 0), 5.5);
    assert_eq!(m.get(0, 1), 5.5);
    assert_eq!(m.get(1, 1), 0.0);
    assert_eq!(m.get(2, 0), 0.0);
    assert_eq!(m.slot(2, 0), None);
    let d = dense(m);
    let x = [1.0, 2.0, 3.0];
    let mut y = [0.0; 3];
    m.mul_vec(&x, &mut y);
    let yd = &d * DVector::from_row_slice(&x);
    assert!(max_diff(&y, &yd) < 1e-15);
}

#[test]
fn replay_with_a_different_sequence_is_an_error() {
    let mut a = assemble(2, &[(0, 0, 1.0), (1, 1, 1.0)]);
    a.begin();
    a.add(0, 0, 1.0);
    assert_eq!(
        a.end(),
        Err(LinalgError::Replay {
            expected: 2,
            got: 1
        })
    );
}

#[test]
fn ldlt_and_llt_match_dense_solutions_and_refactor_with_one_analysis() {
    for (n, seed) in [(5, 1), (60, 2), (400, 3)] {
        let mut a = assemble(n, &spd(n, seed));
        let mut ldlt = Ldlt::new(a.matrix(), None).expect("symbolic");
        let mut llt = Llt::new(a.matrix()).expect("symbolic");
        for round in 0..3 {
            if round > 0 {
                // New values, same pattern: scale the diagonal.
                let m = a.matrix_mut();
                for i in 0..n {
                    let s = m.slot(i, i).expect("diagonal");
                    m.values_mut()[s] *= 1.5;
                }
            }
            ldlt.factorize(a.matrix()).expect("ldlt");
            llt.factorize(a.matrix()).expect("llt");
            let b = rhs(n, seed + 10);
            let want = dense(a.matrix())
                .lu()
                .solve(&DVector::from_row_slice(&b))
                .expect("dense");
            let mut x = b.clone();
            ldlt.solve_in_place(&mut x);
            assert!(max_diff(&x, &want) < 1e-10, "ldlt n {n} round {round}");
            let mut x = b.clone();
            llt.solve_in_place(&mut x);
            assert!(max_diff(&x, &want) < 1e-10, "llt n {n} round {round}");
        }
    }
}

#[test]
fn llt_refuses_an_indefinite_matrix() {
    let a = assemble(2, &[(0, 0, 1.0), (1, 0, 2.0), (1, 1, 1.0)]);
    let mut llt = Llt::new(a.matrix()).expect("symbolic");
    assert!(matches!(
        llt.factorize(a.matrix()),
        Err(LinalgError::Pivot { .. })
    ));
}

/// `[A Gᵀ; G 0]` with A SPD (n) and G (m × n) of full row rank.
fn kkt(n: usize, m: usize, seed: u64, eps: f64) -> (Vec<(usize, usize, f64)>, Vec<i8>) {
    let mut e = spd(n, seed);
    let mut rng = Lcg(seed + 100);
    for r in 0..m {
        let row = n + r;
        // Each constraint touches three unknowns, one of them its own (full rank).
        for c in [r * n / m, (r * 7 + 3) % n, (r * 13 + 5) % n] {
            e.push((row, c, rng.next() + 2.0));
        }
        e.push((row, row, -eps));
    }
    let signs = (0..n + m).map(|i| if i < n { 1 } else { -1 }).collect();
    (e, signs)
}

#[test]
fn regularised_ldlt_solves_kkt_systems_like_dense_lu() {
    for (n, m, seed) in [(6, 2, 4), (90, 12, 5), (600, 40, 6)] {
        let (e, signs) = kkt(n, m, seed, 0.0);
        let a = assemble(n + m, &e);
        let mut ldlt = Ldlt::new(a.matrix(), Some(signs)).expect("symbolic");
        ldlt.factorize(a.matrix()).expect("numeric");
        let b = rhs(n + m, seed);
        let want = dense(a.matrix())
            .lu()
            .solve(&DVector::from_row_slice(&b))
            .expect("dense");
        let mut x = b.clone();
        ldlt.solve_in_place(&mut x);
        let scale = want.amax();
        assert!(max_diff(&x, &want) < 1e-7 * scale, "n {n} m {m}");
    }
}

#[test]
fn kkt_ordering_survives_tiny_regularisation_that_breaks_plain_amd() {
    // Constraint rows with diagonal −1e-12 on a primal block with entries of order 1e3:
    // eliminating a row first turns the primal pivots into 1e15-sized numbers.
    let (n, m) = (300, 20);
    let (mut e, _) = kkt(n, m, 21, 1e-12);
    for x in e.iter_mut() {
        if x.0 < n && x.1 < n {
            x.2 *= 1e3;
        }
    }
    let a = assemble(n + m, &e);
    let mut ldlt = Ldlt::new_kkt(a.matrix(), n).expect("symbolic");
    ldlt.factorize(a.matrix()).expect("numeric");
    let b = rhs(n + m, 22);
    let want = dense(a.matrix())
        .lu()
        .solve(&DVector::from_row_slice(&b))
        .expect("dense");
    let mut x = b.clone();
    ldlt.solve_in_place(&mut x);
    assert!(max_diff(&x, &want) < 1e-8 * want.amax().max(1.0));
}

#[test]
fn redundant_constraints_are_regularised_not_fatal() {
    // Two identical constraint rows: the KKT matrix is singular; the regularised factor
    // still gives a solution satisfying the (consistent) constraints.
    let n = 4;
    let mut e = spd(n, 9);
    for row in [n, n + 1] {
        e.push((row, 0, 1.0));
        e.push((row, 1, 1.0));
        e.push((row, row, 0.0));
    }
    let a = assemble(n + 2, &e);
    let mut ldlt = Ldlt::new(a.matrix(), Some(vec![1, 1, 1, 1, -1, -1])).expect("symbolic");
    ldlt.factorize(a.matrix()).expect("regularised");
    let mut x = vec![1.0, 0.0, 0.0, 0.0, 0.5, 0.5];
    ldlt.solve_in_place(&mut x);
    assert!(x.iter().all(|v| v.is_finite()));
    assert!((x[0] + x[1] - 0.5).abs() < 1e-6, "{x:?}");
}

#[test]
fn pcg_converges_and_a_stale_factor_preconditions_it() {
    let n = 500;
    let mut a = assemble(n, &spd(n, 7));
    let mut llt = Llt::new(a.matrix()).expect("symbolic");
    llt.factorize(a.matrix()).expect("numeric");
    // Perturb the matrix: the old factor is now only a preconditioner.
    let m = a.matrix_mut();
    for k in 0..m.nnz() {
        m.values_mut()[k] *= 1.0 + 0.05 * ((k % 5) as f64 / 5.0);
    }
    let b = rhs(n, 8);
    let want = dense(a.matrix())
        .lu()
        .solve(&DVector::from_row_slice(&b))
        .expect("dense");
    let mut plain = vec![0.0; n];
    let info_plain = pcg(a.matrix(), &b, &mut plain, &mut (), 1e-12, 10 * n);
    let mut pre = vec![0.0; n];
    let info_pre = pcg(a.matrix(), &b, &mut pre, &mut llt, 1e-12, 10 * n);
    assert!(info_plain.converged && info_pre.converged);
    assert!(max_diff(&plain, &want) < 1e-9 && max_diff(&pre, &want) < 1e-9);
    assert!(
        info_pre.iterations < info_plain.iterations,
        "{info_pre:?} vs {info_plain:?}"
    );
}

#[test]
fn gmres_solves_indefinite_kkt_with_a_stale_ldlt() {
    let (n, m) = (300, 20);
    let (e, signs) = kkt(n, m, 11, 0.0);
    let mut a = assemble(n + m, &e);
    let mut ldlt = Ldlt::new(a.matrix(), Some(signs)).expect("symbolic");
    ldlt.factorize(a.matrix()).expect("numeric");
    // Change the primal block by 10 %.
    let mm = a.matrix_mut();
    for i in 0..n {
        let s = mm.slot(i, i).expect("diagonal");
        mm.values_mut()[s] *= 1.1;
    }
    let b = rhs(n + m, 12);
    let want = dense(a.matrix())
        .lu()
        .solve(&DVector::from_row_slice(&b))
        .expect("dense");
    let mut x = vec![0.0; n + m];
    let info = gmres(a.matrix(), &b, &mut x, &mut ldlt, 1e-11, 30, 200);
    assert!(info.converged, "{info:?}");
    assert!(info.iterations < 15, "{info:?}");
    assert!(max_diff(&x, &want) < 1e-8 * want.amax().max(1.0));
    // Unpreconditioned GMRES on the same system needs far more iterations.
    let mut y = vec![0.0; n + m];
    let plain = gmres(a.matrix(), &b, &mut y, &mut (), 1e-11, 30, 200);
    assert!(plain.iterations > info.iterations);
}

#[test]
fn nan_values_are_refused() {
    let mut a = assemble(2, &[(0, 0, 1.0), (1, 1, 1.0)]);
    a.matrix_mut().values_mut()[1] = f64::NAN;
    let mut ldlt = Ldlt::new(a.matrix(), None).expect("symbolic");
    assert_eq!(
        ldlt.factorize(a.matrix()),
        Err(LinalgError::NonFinite { slot: 1 })
    );
}

#[test]
fn a_filtered_matrix_keeps_the_blocks_and_preconditions_the_full_one() {
    // Two SPD blocks (0..200, 200..260) coupled weakly; factor the blocks apart, iterate on
    // the coupled matrix.
    let (n, split) = (260, 200);
    let mut e = spd(n, 31);
    e.retain(|&(i, j, _)| (i < split) == (j < split));
    let mut rng = Lcg(32);
    for k in 0..40 {
        e.push((split + k % 60, (k * 5) % split, 0.1 * rng.next()));
    }
    let a = assemble(n, &e);
    let (mut blocks, map) = a.matrix().filtered(|r, c| (r < split) == (c < split));
    assert!(blocks.nnz() < a.matrix().nnz());
    a.matrix().copy_values_into(&mut blocks, &map);
    assert_eq!(blocks.get(split + 1, 5), 0.0);
    assert_eq!(blocks.get(3, 3), a.matrix().get(3, 3));
    let mut ldlt = Ldlt::new_kkt(&blocks, n).expect("symbolic");
    ldlt.factorize(&blocks).expect("numeric");
    let b = rhs(n, 33);
    let want = dense(a.matrix())
        .lu()
        .solve(&DVector::from_row_slice(&b))
        .expect("dense");
    let mut x = vec![0.0; n];
    let info = gmres(a.matrix(), &b, &mut x, &mut ldlt, 1e-12, 30, 50);
    assert!(info.converged && info.iterations < 10, "{info:?}");
    assert!(max_diff(&x, &want) < 1e-9);
}

#[test]
fn parts_replayed_on_threads_sum_to_the_sequential_assembly() {
    let n = 300;
    let entries = spd(n, 41);
    let want = assemble(n, &entries);
    let mut a = assemble(n, &entries);
    // Replay again: the first half here, the second half in a part on another thread.
    let half = entries.len() / 2;
    a.begin();
    for &(i, j, v) in &entries[..half] {
        a.add(i, j, v);
    }
    let mut part = a.part();
    part.reset(half);
    std::thread::scope(|s| {
        s.spawn(|| {
            for &(i, j, v) in &entries[half..] {
                Adder::add(&mut part, i, j, v);
            }
        });
    });
    assert_eq!(part.position(), entries.len());
    a.skip_to(entries.len());
    a.absorb(&part);
    a.end().expect("the whole sequence");
    for (x, y) in a.matrix().values().iter().zip(want.matrix().values()) {
        assert!((x - y).abs() <= 1e-15 * y.abs().max(1.0));
    }
}
