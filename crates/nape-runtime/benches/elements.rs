//! Time per element of the corotated kernel: force only, force + warped tangent, force +
//! consistent tangent, for tet4, wedge6 and hex8 at a generic deformed state (rotated by
//! 1.3 rad, nodes moved by 10 % of the size); plus the line kernels (spring, Peck muscle).
//!
//! Criterion reports wall time, which on a shared machine includes the time other processes
//! held the core; before each benchmark the setup also prints the best thread CPU time per
//! call over 5 batches of at least 0.2 s each (from `/proc/thread-self/schedstat`, Linux,
//! which is only updated at scheduler events: short batches read stale values), the figure
//! to compare across loaded runs.
//!
//! `cargo bench -p nape-runtime --bench elements`
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use nape_runtime::fem::{
    Element, ElementEval, ElementKind, Material, Tangent, polar_decomposition, polar_rotation,
};
use nape_runtime::hill::PeckMuscle;
use nape_runtime::spring::Spring;

fn shape(kind: ElementKind) -> Vec<Point3<f64>> {
    let c: &[[f64; 3]] = match kind {
        ElementKind::Tet4 => &[
            [0.0, 0.0, 0.0],
            [1.0, 0.1, 0.0],
            [0.1, 1.0, 0.05],
            [0.0, 0.1, 1.0],
        ],
        ElementKind::Wedge6 => &[
            [0.0, 0.0, 0.0],
            [0.05, 1.0, 0.0],
            [1.0, 0.0, 0.1],
            [0.0, 0.1, 1.0],
            [0.0, 1.0, 1.1],
            [1.1, 0.0, 0.9],
        ],
        ElementKind::Hex8 => &[
            [0.0, 0.0, 0.0],
            [1.1, 0.0, 0.1],
            [1.0, 0.9, 0.0],
            [-0.1, 1.0, 0.05],
            [0.05, 0.0, 1.0],
            [1.0, 0.1, 1.2],
            [1.2, 1.1, 1.0],
            [0.0, 1.0, 0.9],
        ],
    };
    c.iter()
        .map(|p| Point3::from(Vector3::from(*p) * 0.005))
        .collect()
}

/// CPU time this thread has run, in seconds (first field of schedstat: nanoseconds on CPU).
fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace()
        .next()?
        .parse::<f64>()
        .ok()
        .map(|ns| ns * 1e-9)
}

/// Prints the best thread CPU time (and wall time) per call of `f`, then benches it.
fn bench(c: &mut Criterion, name: &str, mut f: impl FnMut()) {
    const CALLS: usize = 20_000;
    let (mut cpu, mut wall) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        let (c0, t0) = (thread_cpu(), Instant::now());
        for _ in 0..CALLS {
            f();
        }
        wall = wall.min(t0.elapsed().as_secs_f64() / CALLS as f64);
        cpu = cpu.min(
            thread_cpu()
                .zip(c0)
                .map_or(f64::NAN, |(b, a)| (b - a) / CALLS as f64),
        );
    }
    // schedstat can stay unchanged over a batch (no scheduler event read back): say so.
    let cpu = if cpu > 0.0 {
        format!("{:.1} ns/call", cpu * 1e9)
    } else {
        "n/a".to_string()
    };
    println!(
        "{name:<24} thread CPU {cpu:>14}   wall {:>9.1} ns/call",
        wall * 1e9
    );
    c.bench_function(name, |b| b.iter(&mut f));
}

fn elements(c: &mut Criterion) {
    let material = Material {
        youngs_modulus: 50e6,
        poisson_ratio: 0.4,
        density: 1060.0,
    };
    let f = nalgebra::Matrix3::new(0.9, 0.2, -0.1, -0.3, 1.1, 0.05, 0.1, 0.2, 0.8);
    bench(c, "polar decomposition", || {
        black_box(polar_decomposition(black_box(&f)));
    });
    bench(c, "polar rotation (Newton)", || {
        black_box(polar_rotation(black_box(&f)));
    });
    bench(c, "nalgebra svd", || {
        black_box(black_box(&f).svd(true, true));
    });
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)), 1.3);
    for kind in ElementKind::ALL {
        let rest = shape(kind);
        let e = Element::new(kind, &rest, &material).expect("valid element");
        let x: Vec<Point3<f64>> = rest
            .iter()
            .enumerate()
            .map(|(i, p)| r * p + Vector3::new(0.1, -0.2, 0.3) * (0.005 * ((i % 3) as f64 - 1.0)))
            .collect();
        let mut out = ElementEval::default();
        for (name, t) in [
            ("force", Tangent::None),
            ("warped", Tangent::Warped),
            ("consistent", Tangent::Consistent),
        ] {
            bench(c, &format!("{kind:?}/{name}"), || {
                e.corotated(black_box(&x), t, &mut out);
                black_box(&out.forces);
            });
        }
    }
    let spring = Spring::new(1.2e3, 0.1, 0.01);
    let x = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(0.011, 0.002, -0.001),
    ];
    let v = [Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.2, 0.0)];
    bench(c, "spring", || {
        black_box(spring.evaluate(black_box(x), v));
    });
    let muscle = PeckMuscle {
        max_force: 40.0,
        optimal_length: 0.0351,
        max_length: 0.0451,
        tendon_ratio: 0.5,
        passive_fraction: 0.015,
        damping: 0.0,
    };
    let x = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(0.036, 0.002, -0.001),
    ];
    bench(c, "peck muscle", || {
        black_box(muscle.evaluate(black_box(x), v, 0.7));
    });
}

criterion_group!(benches, elements);
criterion_main!(benches);
