//! Shape functions of the linear cells and the inverse map from a point to a cell's natural
//! coordinates: how an anchor (a skin binding, a constraint end) is embedded in an element.
//!
//! Natural coordinates, with the nodes in VTK order ([`CellKind`]):
//! - tet: barycentric `(λ1, λ2, λ3)`, `λ0 = 1 − λ1 − λ2 − λ3`; the element is `λ ≥ 0`.
//! - wedge: triangle coordinates `(r, s)` with `r, s ≥ 0, r + s ≤ 1`, and `ζ ∈ [−1, 1]`
//!   from the triangle 0-1-2 (`ζ = −1`) to 3-4-5 (`ζ = 1`).
//! - hexahedron: `(ξ, η, ζ) ∈ [−1, 1]³`, node 0 at `(−1, −1, −1)`, 1 at `(1, −1, −1)`,
//!   2 at `(1, 1, −1)`, 3 at `(−1, 1, −1)`, nodes 4–7 the same at `ζ = 1`.
//!
//! The weights of an embedded point are the shape function values there: the point is
//! `Σ wᵢ xᵢ` over the cell's nodes, the form every consumer (the runtime, a frontend) needs.

use nalgebra::{Matrix3, Vector3};

use crate::mesh::{CellKind, Point};

/// Natural coordinates of a point in a cell, and its shape-function weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Embedding {
    /// Natural coordinates (see the module documentation for each cell type).
    pub natural: [f64; 3],
    /// Shape function values, one per node of the cell in VTK order.
    pub weights: Vec<f64>,
    /// Distance in metres between `Σ wᵢ xᵢ` and the point: how exactly the map was inverted.
    pub residual_m: f64,
    /// How far the natural coordinates lie outside the reference element (0 inside).
    pub outside: f64,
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
/// `n`, one entry per node (first `kind.node_count()` entries used).
pub fn shape_functions(kind: CellKind, n: [f64; 3]) -> ([f64; 8], [[f64; 3]; 8]) {
    let mut w = [0.0; 8];
    let mut d = [[0.0; 3]; 8];
    match kind {
        CellKind::Tet4 => {
            w[..4].copy_from_slice(&[1.0 - n[0] - n[1] - n[2], n[0], n[1], n[2]]);
            d[0] = [-1.0, -1.0, -1.0];
            d[1] = [1.0, 0.0, 0.0];
            d[2] = [0.0, 1.0, 0.0];
            d[3] = [0.0, 0.0, 1.0];
        }
        CellKind::Wedge6 => {
            let [r, s, z] = n;
            let l = [1.0 - r - s, r, s];
            let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
            for i in 0..3 {
                for (k, h) in [(i, 0.5 * (1.0 - z)), (i + 3, 0.5 * (1.0 + z))] {
                    w[k] = l[i] * h;
                    d[k] = [dl[i][0] * h, dl[i][1] * h, 0.0];
                }
                d[i][2] = -0.5 * l[i];
                d[i + 3][2] = 0.5 * l[i];
            }
        }
        CellKind::Hex8 => {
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

/// How far natural coordinates `n` lie outside the reference element of `kind` (0 inside).
pub fn outside(kind: CellKind, n: [f64; 3]) -> f64 {
    let over = |x: f64| x.max(0.0);
    match kind {
        CellKind::Tet4 => over(-n[0])
            .max(over(-n[1]))
            .max(over(-n[2]))
            .max(over(n[0] + n[1] + n[2] - 1.0)),
        CellKind::Wedge6 => over(-n[0])
            .max(over(-n[1]))
            .max(over(n[0] + n[1] - 1.0))
            .max(over(n[2].abs() - 1.0)),
        CellKind::Hex8 => n.iter().map(|x| over(x.abs() - 1.0)).fold(0.0, f64::max),
    }
}

/// The point of the reference element nearest to `n` (in natural coordinates): `n` itself
/// when inside, else its projection — onto the simplex for a tet, onto the triangle and the
/// `ζ` range for a wedge, onto the cube for a hexahedron. Embedding a point that lies on a
/// cell's triangulated boundary can land just outside a hexahedron or wedge whose quad faces
/// are not planar; clamping puts it on the cell's own face.
pub fn clamp(kind: CellKind, n: [f64; 3]) -> [f64; 3] {
    let triangle = |r: f64, s: f64| -> (f64, f64) {
        // Euclidean projection onto {r ≥ 0, s ≥ 0, r + s ≤ 1}.
        if r >= 0.0 && s >= 0.0 && r + s <= 1.0 {
            return (r, s);
        }
        let on_hyp = {
            let t = ((r - s + 1.0) / 2.0).clamp(0.0, 1.0);
            (t, 1.0 - t)
        };
        let candidates = [(r.clamp(0.0, 1.0), 0.0), (0.0, s.clamp(0.0, 1.0)), on_hyp];
        candidates
            .into_iter()
            .min_by(|a, b| {
                let da = (a.0 - r).powi(2) + (a.1 - s).powi(2);
                let db = (b.0 - r).powi(2) + (b.1 - s).powi(2);
                da.total_cmp(&db)
            })
            .unwrap_or((r, s))
    };
    match kind {
        CellKind::Hex8 => n.map(|x| x.clamp(-1.0, 1.0)),
        CellKind::Wedge6 => {
            let (r, s) = triangle(n[0], n[1]);
            [r, s, n[2].clamp(-1.0, 1.0)]
        }
        CellKind::Tet4 => {
            // Projection of (λ0, λ1, λ2, λ3) onto the probability simplex.
            let l = [1.0 - n[0] - n[1] - n[2], n[0], n[1], n[2]];
            if l.iter().all(|&x| x >= 0.0) {
                return n;
            }
            let mut sorted = l;
            sorted.sort_by(|a, b| b.total_cmp(a));
            let mut sum = 0.0;
            let mut theta = 0.0;
            for (k, &x) in sorted.iter().enumerate() {
                sum += x;
                let t = (sum - 1.0) / (k + 1) as f64;
                if x - t > 0.0 {
                    theta = t;
                }
            }
            let p = l.map(|x| (x - theta).max(0.0));
            [p[1], p[2], p[3]]
        }
    }
}

/// Maps natural coordinates to a position: `Σ Nᵢ(n) xᵢ`.
pub fn position(kind: CellKind, nodes: &[Point], n: [f64; 3]) -> Point {
    let (w, _) = shape_functions(kind, n);
    let mut p = Vector3::zeros();
    for (x, wi) in nodes.iter().zip(w) {
        p += x.coords * wi;
    }
    Point::from(p)
}

/// Natural coordinates of `p` in the cell with node positions `nodes` (VTK order): exact for
/// a tet, Newton's method on the trilinear (hex) or linear-times-linear (wedge) map
/// otherwise, from the cell centre, to 1e-12 of the cell size. `None` for a degenerate cell
/// or when Newton does not converge (a badly distorted cell, or a point far outside it).
pub fn embed(kind: CellKind, nodes: &[Point], p: &Point) -> Option<Embedding> {
    if nodes.len() != kind.node_count() {
        return None;
    }
    let size = nodes
        .iter()
        .map(|x| (x - nodes[0]).norm())
        .fold(0.0, f64::max);
    if size.is_nan() || size <= 0.0 {
        return None;
    }
    let mut n = match kind {
        CellKind::Tet4 => [0.25; 3],
        CellKind::Wedge6 => [1.0 / 3.0, 1.0 / 3.0, 0.0],
        CellKind::Hex8 => [0.0; 3],
    };
    let tol = 1e-13 * size;
    let mut converged = false;
    for _ in 0..60 {
        let (w, d) = shape_functions(kind, n);
        let mut x = Vector3::zeros();
        let mut j = Matrix3::zeros();
        for (i, node) in nodes.iter().enumerate() {
            x += node.coords * w[i];
            j += node.coords * Vector3::from(d[i]).transpose();
        }
        let r = x - p.coords;
        if r.norm() <= tol {
            converged = true;
            break;
        }
        let step = j.lu().solve(&r)?;
        n = [n[0] - step[0], n[1] - step[1], n[2] - step[2]];
        if !n.iter().all(|c| c.is_finite() && c.abs() < 1e3) {
            return None;
        }
    }
    if !converged {
        return None;
    }
    let (w, _) = shape_functions(kind, n);
    let weights = w[..kind.node_count()].to_vec();
    let residual_m = (position(kind, nodes, n) - p).norm();
    Some(Embedding {
        natural: n,
        weights,
        residual_m,
        outside: outside(kind, n),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn hex() -> Vec<Point> {
        // A distorted hexahedron: non-planar faces, still valid.
        vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.1, 0.0, 0.1),
            Point::new(1.0, 0.9, 0.0),
            Point::new(-0.1, 1.0, 0.05),
            Point::new(0.05, 0.0, 1.0),
            Point::new(1.0, 0.1, 1.2),
            Point::new(1.2, 1.1, 1.0),
            Point::new(0.0, 1.0, 0.9),
        ]
    }

    fn wedge() -> Vec<Point> {
        vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.1),
            Point::new(0.1, 0.0, 1.0),
            Point::new(1.2, 0.0, 1.1),
            Point::new(0.0, 1.1, 0.9),
        ]
    }

    #[test]
    fn clamping_projects_onto_the_reference_element_and_keeps_inside_points() {
        for (kind, inside) in [
            (CellKind::Hex8, [0.3, -0.9, 1.0]),
            (CellKind::Wedge6, [0.2, 0.3, -0.5]),
            (CellKind::Tet4, [0.1, 0.2, 0.3]),
        ] {
            assert_eq!(clamp(kind, inside), inside);
        }
        assert_eq!(clamp(CellKind::Hex8, [1.02, -1.5, 0.0]), [1.0, -1.0, 0.0]);
        let w = clamp(CellKind::Wedge6, [0.7, 0.5, 1.1]);
        assert!((w[0] - 0.6).abs() < 1e-12 && (w[1] - 0.4).abs() < 1e-12 && w[2] == 1.0);
        assert_eq!(clamp(CellKind::Wedge6, [-0.1, 0.5, 0.0]), [0.0, 0.5, 0.0]);
        // (λ0..λ3) = (−0.2, 0.5, 0.5, 0.2): the nearest point of the simplex subtracts the
        // same θ = 0.2 / 3 from the three positive coordinates and zeroes λ0.
        let t = clamp(CellKind::Tet4, [0.5, 0.5, 0.2]);
        assert!(outside(CellKind::Tet4, t) < 1e-15, "{t:?}");
        let theta = 0.2 / 3.0;
        assert!(
            (t[0] - (0.5 - theta)).abs() < 1e-12
                && (t[1] - (0.5 - theta)).abs() < 1e-12
                && (t[2] - (0.2 - theta)).abs() < 1e-12,
            "{t:?}"
        );
        let t = clamp(CellKind::Tet4, [-0.1, 0.3, 0.3]);
        assert!(outside(CellKind::Tet4, t) < 1e-15 && t[0] == 0.0, "{t:?}");
    }

    #[test]
    fn weights_are_a_partition_of_unity_and_interpolate_nodes() {
        for (kind, nodes, corners) in [
            (CellKind::Hex8, hex(), HEX_SIGNS.to_vec()),
            (
                CellKind::Wedge6,
                wedge(),
                vec![
                    [0.0, 0.0, -1.0],
                    [1.0, 0.0, -1.0],
                    [0.0, 1.0, -1.0],
                    [0.0, 0.0, 1.0],
                    [1.0, 0.0, 1.0],
                    [0.0, 1.0, 1.0],
                ],
            ),
        ] {
            for (i, c) in corners.iter().enumerate() {
                let (w, _) = shape_functions(kind, *c);
                for (k, wk) in w[..kind.node_count()].iter().enumerate() {
                    assert_eq!(*wk, if k == i { 1.0 } else { 0.0 }, "{kind:?} node {i}");
                }
                assert!((position(kind, &nodes, *c) - nodes[i]).norm() < 1e-15);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for kind in CellKind::ALL {
            let n = [0.2, 0.3, 0.1];
            let (_, d) = shape_functions(kind, n);
            for axis in 0..3 {
                let mut a = n;
                let mut b = n;
                a[axis] -= h;
                b[axis] += h;
                let (wa, _) = shape_functions(kind, a);
                let (wb, _) = shape_functions(kind, b);
                for i in 0..kind.node_count() {
                    let fd = (wb[i] - wa[i]) / (2.0 * h);
                    assert!(
                        (fd - d[i][axis]).abs() < 1e-8,
                        "{kind:?} node {i} axis {axis}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_degenerate_cell_is_refused() {
        let flat: Vec<Point> = hex().iter().map(|p| Point::new(p.x, p.y, 0.0)).collect();
        assert!(embed(CellKind::Hex8, &flat, &Point::new(0.5, 0.5, 0.0)).is_none());
        assert!(embed(CellKind::Tet4, &hex()[..3], &Point::origin()).is_none());
    }

    proptest! {
        #[test]
        fn embedding_inverts_the_map(a in 0.0f64..1.0, b in 0.0f64..1.0, c in -1.0f64..1.0) {
            // Hex: any point of the reference cube; wedge: fold (a, b) into the triangle.
            let hn = [2.0 * a - 1.0, 2.0 * b - 1.0, c];
            let p = position(CellKind::Hex8, &hex(), hn);
            let e = embed(CellKind::Hex8, &hex(), &p).unwrap();
            prop_assert!(e.residual_m < 1e-12);
            prop_assert!(e.outside < 1e-9);
            prop_assert!((position(CellKind::Hex8, &hex(), e.natural) - p).norm() < 1e-12);
            let (r, s) = if a + b > 1.0 { (1.0 - a, 1.0 - b) } else { (a, b) };
            let p = position(CellKind::Wedge6, &wedge(), [r, s, c]);
            let e = embed(CellKind::Wedge6, &wedge(), &p).unwrap();
            prop_assert!(e.residual_m < 1e-12);
            prop_assert!((e.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let tet = &wedge()[..3].iter().copied().chain([wedge()[4]]).collect::<Vec<_>>();
            let t = [r * 0.5, s * 0.5, 0.5 * (c + 1.0) * 0.4];
            let p = position(CellKind::Tet4, tet, t);
            let e = embed(CellKind::Tet4, tet, &p).unwrap();
            prop_assert!(e.residual_m < 1e-12);
            prop_assert!(e.weights.iter().all(|w| *w > -1e-12));
        }
    }
}
