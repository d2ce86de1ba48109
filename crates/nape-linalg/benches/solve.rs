//! Numeric refactorization and solve times of the sparse LDLT / LLT, and a GMRES solve
//! preconditioned by a stale factor, on 3-D 7-point grids with 3 unknowns per node (the
//! coupling of an FE mesh), n = 3 · side³.

use criterion::{Criterion, criterion_group, criterion_main};
use nape_linalg::{Assembly, Ldlt, Llt, gmres};
use std::hint::black_box;

fn grid(side: usize, scale: f64) -> Assembly {
    let id = |x: usize, y: usize, z: usize| (x * side + y) * side + z;
    let fill = |a: &mut Assembly| {
        for x in 0..side {
            for y in 0..side {
                for z in 0..side {
                    let i = id(x, y, z);
                    for c in 0..3 {
                        a.add(3 * i + c, 3 * i + c, 7.0 * scale);
                        for d in 0..c {
                            a.add(3 * i + c, 3 * i + d, 0.1);
                        }
                    }
                    let mut nb = Vec::new();
                    if x + 1 < side {
                        nb.push(id(x + 1, y, z));
                    }
                    if y + 1 < side {
                        nb.push(id(x, y + 1, z));
                    }
                    if z + 1 < side {
                        nb.push(id(x, y, z + 1));
                    }
                    for j in nb {
                        for c in 0..3 {
                            for d in 0..3 {
                                a.add(3 * j + c, 3 * i + d, if c == d { -1.0 } else { 0.05 });
                            }
                        }
                    }
                }
            }
        }
    };
    let mut a = Assembly::collect(3 * side * side * side);
    fill(&mut a);
    a.finish_pattern();
    a.begin();
    fill(&mut a);
    a.end().expect("replay");
    a
}

fn bench(c: &mut Criterion) {
    for side in [10usize, 14, 20] {
        let a = grid(side, 1.0);
        let n = a.matrix().dim();
        let mut ldlt = Ldlt::new(a.matrix(), None).expect("symbolic");
        let mut llt = Llt::new(a.matrix()).expect("symbolic");
        c.bench_function(&format!("ldlt_factorize_n{n}"), |b| {
            b.iter(|| ldlt.factorize(black_box(a.matrix())).expect("ldlt"))
        });
        c.bench_function(&format!("llt_factorize_n{n}"), |b| {
            b.iter(|| llt.factorize(black_box(a.matrix())).expect("llt"))
        });
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        c.bench_function(&format!("ldlt_solve_n{n}"), |b| {
            b.iter(|| {
                let mut x = rhs.clone();
                ldlt.solve_in_place(&mut x);
                black_box(x)
            })
        });
        // Stale factor of a matrix 5 % off as GMRES preconditioner, to 1e-8.
        let perturbed = grid(side, 1.05);
        c.bench_function(&format!("gmres_stale_ldlt_n{n}"), |b| {
            b.iter(|| {
                let mut x = vec![0.0; n];
                let info = gmres(perturbed.matrix(), &rhs, &mut x, &mut ldlt, 1e-8, 20, 100);
                assert!(info.converged);
                black_box(x)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
