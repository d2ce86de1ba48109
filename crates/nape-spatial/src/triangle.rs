//! Exact per-triangle primitives: closest point (Ericson's region test) and ray intersection
//! (Möller–Trumbore). The tree calls these on its leaves; brute-force checks call them on
//! every triangle.

use nalgebra::{Point3, Vector3};

/// A position in metres.
type P = Point3<f64>;

/// The point of triangle `(a, b, c)` closest to `p`, and its barycentric coordinates
/// `[u, v, w]` (the point is `u a + v b + w c`, `u + v + w = 1`, all in `[0, 1]`).
///
/// This is the region-based routine of Ericson, *Real-Time Collision Detection* (2005,
/// §5.1.5): the Voronoi regions of the three vertices, then of the three edges, are tested
/// with dot products, and only a point over the face is projected onto the plane. Degenerate
/// triangles (repeated or collinear corners) never produce NaN: when an edge has zero length
/// or the face case is ill-conditioned, the routine falls back to the closest of the three
/// edges.
pub fn closest_point_on_triangle(p: &P, a: &P, b: &P, c: &P) -> (P, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        if d1 - d3 <= 0.0 {
            return closest_on_edges(p, a, b, c);
        }
        let v = ratio(d1, d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        if d2 - d6 <= 0.0 {
            return closest_on_edges(p, a, b, c);
        }
        let w = ratio(d2, d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        if (d4 - d3) + (d5 - d6) <= 0.0 {
            return closest_on_edges(p, a, b, c);
        }
        let w = ratio(d4 - d3, (d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if denom > 0.0 && denom.is_finite() {
        let v = vb / denom;
        let w = vc / denom;
        if v >= 0.0 && w >= 0.0 && v + w <= 1.0 {
            return (a + ab * v + ac * w, [1.0 - v - w, v, w]);
        }
    }
    closest_on_edges(p, a, b, c)
}

/// `n / d` for `0 <= n <= d`, clamped to `[0, 1]`; `0` when `d` is not positive.
fn ratio(n: f64, d: f64) -> f64 {
    if d > 0.0 {
        (n / d).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The closest point of segment `a + t (b - a)`, `t` in `[0, 1]`, as `t`.
fn segment_param(p: &P, a: &P, b: &P) -> f64 {
    let ab = b - a;
    ratio(ab.dot(&(p - a)).max(0.0), ab.norm_squared())
}

/// Fallback for degenerate triangles: the closest point on the three edges.
fn closest_on_edges(p: &P, a: &P, b: &P, c: &P) -> (P, [f64; 3]) {
    let t = segment_param(p, a, b);
    let mut best = (a + (b - a) * t, [1.0 - t, t, 0.0]);
    let mut best_d2 = (p - best.0).norm_squared();
    let t = segment_param(p, b, c);
    let q = b + (c - b) * t;
    let d2 = (p - q).norm_squared();
    if d2 < best_d2 {
        best = (q, [0.0, 1.0 - t, t]);
        best_d2 = d2;
    }
    let t = segment_param(p, c, a);
    let q = c + (a - c) * t;
    if (p - q).norm_squared() < best_d2 {
        best = (q, [t, 0.0, 1.0 - t]);
    }
    best
}

/// The intersection of ray `origin + t dir` with triangle `(a, b, c)` for `t` in
/// `[0, max_t]`: `t` and the barycentric coordinates `[u, v, w]` of the hit point.
///
/// Möller–Trumbore (1997), two-sided (both windings hit). A ray parallel to the triangle's
/// plane, a degenerate triangle or a zero direction misses; NaN never passes the tests.
pub fn ray_triangle(
    origin: &P,
    dir: &Vector3<f64>,
    max_t: f64,
    a: &P,
    b: &P,
    c: &P,
) -> Option<(f64, [f64; 3])> {
    let e1 = b - a;
    let e2 = c - a;
    let pv = dir.cross(&e2);
    let det = e1.dot(&pv);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = origin - a;
    let u = tv.dot(&pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(&e1);
    let v = dir.dot(&qv) * inv;
    if v.is_nan() || v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(&qv) * inv;
    if !(0.0..=max_t).contains(&t) {
        return None;
    }
    Some((t, [1.0 - u - v, u, v]))
}
