//! Ericson's closest point on a triangle, region by region, and degenerate triangles.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use nalgebra::{Point3, Vector3};
use nape_spatial::{closest_point_on_triangle, ray_triangle};

fn p(x: f64, y: f64, z: f64) -> Point3<f64> {
    Point3::new(x, y, z)
}

const A: [f64; 3] = [0.0, 0.0, 0.0];
const B: [f64; 3] = [1.0, 0.0, 0.0];
const C: [f64; 3] = [0.0, 1.0, 0.0];

fn tri() -> (Point3<f64>, Point3<f64>, Point3<f64>) {
    (Point3::from(A), Point3::from(B), Point3::from(C))
}

fn close(q: (Point3<f64>, [f64; 3]), point: Point3<f64>, bary: [f64; 3]) {
    assert!((q.0 - point).norm() < 1e-15, "{} vs {point}", q.0);
    for k in 0..3 {
        assert!((q.1[k] - bary[k]).abs() < 1e-15, "{:?} vs {bary:?}", q.1);
    }
}

#[test]
fn vertex_regions() {
    let (a, b, c) = tri();
    close(
        closest_point_on_triangle(&p(-1.0, -1.0, 0.5), &a, &b, &c),
        a,
        [1.0, 0.0, 0.0],
    );
    close(
        closest_point_on_triangle(&p(2.0, -0.5, -1.0), &a, &b, &c),
        b,
        [0.0, 1.0, 0.0],
    );
    close(
        closest_point_on_triangle(&p(-0.5, 3.0, 0.0), &a, &b, &c),
        c,
        [0.0, 0.0, 1.0],
    );
}

#[test]
fn edge_regions() {
    let (a, b, c) = tri();
    close(
        closest_point_on_triangle(&p(0.25, -1.0, 1.0), &a, &b, &c),
        p(0.25, 0.0, 0.0),
        [0.75, 0.25, 0.0],
    );
    close(
        closest_point_on_triangle(&p(-2.0, 0.5, 0.0), &a, &b, &c),
        p(0.0, 0.5, 0.0),
        [0.5, 0.0, 0.5],
    );
    close(
        closest_point_on_triangle(&p(1.0, 1.0, 0.3), &a, &b, &c),
        p(0.5, 0.5, 0.0),
        [0.0, 0.5, 0.5],
    );
}

#[test]
fn face_region() {
    let (a, b, c) = tri();
    close(
        closest_point_on_triangle(&p(0.2, 0.3, -0.7), &a, &b, &c),
        p(0.2, 0.3, 0.0),
        [0.5, 0.2, 0.3],
    );
}

#[test]
fn degenerate_triangles_give_no_nan() {
    let queries = [
        p(0.3, 0.4, 0.5),
        p(-1.0, 2.0, 0.0),
        p(0.5, 0.0, 0.0),
        p(0.0, 0.0, 0.0),
    ];
    let cases = [
        (p(0.0, 0.0, 0.0), p(0.0, 0.0, 0.0), p(0.0, 0.0, 0.0)),
        (p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(1.0, 0.0, 0.0)),
        (p(0.0, 0.0, 0.0), p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0)),
        (p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(2.0, 0.0, 0.0)),
        (p(0.0, 0.0, 0.0), p(2.0, 0.0, 0.0), p(1.0, 0.0, 0.0)),
    ];
    for (a, b, c) in cases {
        for q in &queries {
            let (x, w) = closest_point_on_triangle(q, &a, &b, &c);
            assert!(x.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite()));
            assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-15);
            let y = a.coords * w[0] + b.coords * w[1] + c.coords * w[2];
            assert!((y - x.coords).norm() < 1e-15);
            // The closest point of a segment (or point) by sampling.
            let mut best = f64::INFINITY;
            for (s, e) in [(a, b), (b, c), (c, a)] {
                for i in 0..=1000 {
                    let t = i as f64 / 1000.0;
                    best = best.min((q - (s + (e - s) * t)).norm());
                }
            }
            assert!((q - x).norm() <= best + 1e-12);
        }
        assert!(
            ray_triangle(
                &p(0.5, 1.0, 1.0),
                &Vector3::new(0.0, -1.0, -1.0),
                10.0,
                &a,
                &b,
                &c
            )
            .is_none()
        );
    }
}

#[test]
fn ray_hits_and_misses() {
    let (a, b, c) = tri();
    let (t, w) = ray_triangle(
        &p(0.2, 0.3, 2.0),
        &Vector3::new(0.0, 0.0, -4.0),
        1.0,
        &a,
        &b,
        &c,
    )
    .unwrap();
    assert!((t - 0.5).abs() < 1e-15);
    assert!((w[0] - 0.5).abs() < 1e-15 && (w[1] - 0.2).abs() < 1e-15 && (w[2] - 0.3).abs() < 1e-15);
    // Back side hits too; beyond max_t, behind the origin, parallel and outside miss.
    assert!(ray_triangle(&p(0.2, 0.3, -2.0), &Vector3::z(), 3.0, &a, &b, &c).is_some());
    assert!(ray_triangle(&p(0.2, 0.3, 2.0), &-Vector3::z(), 1.0, &a, &b, &c).is_none());
    assert!(ray_triangle(&p(0.2, 0.3, 2.0), &Vector3::z(), 10.0, &a, &b, &c).is_none());
    assert!(ray_triangle(&p(0.2, 0.3, 0.0), &Vector3::x(), 10.0, &a, &b, &c).is_none());
    assert!(ray_triangle(&p(0.8, 0.8, 1.0), &-Vector3::z(), 10.0, &a, &b, &c).is_none());
    assert!(ray_triangle(&p(0.2, 0.3, 1.0), &Vector3::zeros(), 10.0, &a, &b, &c).is_none());
}
