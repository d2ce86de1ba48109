//! Filling small holes (closed loops of boundary edges).

use std::collections::HashSet;

use serde::{Deserialize, Serialize};

use crate::mesh::{Point, SurfaceMesh, Vector};
use crate::topology::{EdgeMap, boundary_loops};

/// Which holes [`fill_holes`] fills.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoleFilling {
    /// Largest hole to fill, in boundary edges (0 disables hole filling).
    pub max_edges: usize,
    /// Largest hole to fill by perimeter in metres (no limit if absent).
    pub max_perimeter_m: Option<f64>,
}

impl Default for HoleFilling {
    fn default() -> Self {
        HoleFilling {
            max_edges: 64,
            max_perimeter_m: None,
        }
    }
}

/// What [`fill_holes`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HoleReport {
    /// Closed boundary loops found.
    pub holes_found: usize,
    /// Holes filled.
    pub holes_filled: usize,
    /// Holes left open because they exceed the size limits.
    pub holes_too_large: usize,
    /// Holes left open because their loop visits a vertex twice (or has under three edges).
    pub holes_not_simple: usize,
    /// Triangles added.
    pub triangles_added: usize,
    /// Vertices added (centre points of holes that could not be triangulated without one).
    pub vertices_added: usize,
}

/// Loops up to this many edges are triangulated by a minimum-area dynamic programme
/// (O(n³)); larger ones by ear clipping in their best-fit plane.
const MAX_DP_EDGES: usize = 128;

/// Fills the holes within the limits of `options` with triangles oriented like their
/// surroundings.
///
/// Small loops get the minimum-area triangulation that adds no edge the mesh already has;
/// large loops are ear-clipped in the plane of their Newell normal. A loop neither method
/// can close gets a fan around a new vertex at its centroid.
pub fn fill_holes(mesh: &mut SurfaceMesh, options: &HoleFilling) -> HoleReport {
    let mut report = HoleReport::default();
    if options.max_edges < 3 {
        return report;
    }
    let edges = EdgeMap::new(mesh);
    let loops = boundary_loops(&edges);
    report.holes_found = loops.len();
    let mut added: HashSet<(u32, u32)> = HashSet::new();
    for lp in loops {
        let n = lp.len();
        let perimeter: f64 = (0..n)
            .map(|i| {
                (mesh.positions[lp[i] as usize] - mesh.positions[lp[(i + 1) % n] as usize]).norm()
            })
            .sum();
        if n > options.max_edges || options.max_perimeter_m.is_some_and(|m| perimeter > m) {
            report.holes_too_large += 1;
            continue;
        }
        let mut sorted = lp.clone();
        sorted.sort_unstable();
        if n < 3 || sorted.windows(2).any(|w| w[0] == w[1]) {
            report.holes_not_simple += 1;
            continue;
        }
        let exists = |a: u32, b: u32| {
            edges.find_edge(a, b).is_some() || added.contains(&(a.min(b), a.max(b)))
        };
        let tris = if n <= MAX_DP_EDGES {
            min_area_triangulation(&mesh.positions, &lp, &exists)
        } else {
            ear_clip(&mesh.positions, &lp, &exists)
        };
        let tris = match tris {
            Some(t) => t,
            None => {
                let c = lp
                    .iter()
                    .map(|&v| mesh.positions[v as usize].coords)
                    .sum::<Vector>()
                    / n as f64;
                mesh.positions.push(Point::from(c));
                report.vertices_added += 1;
                let cv = (mesh.positions.len() - 1) as u32;
                (0..n).map(|i| [lp[i], lp[(i + 1) % n], cv]).collect()
            }
        };
        let group = loop_group(mesh, &edges, &lp);
        for t in &tris {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                added.insert((a.min(b), a.max(b)));
            }
            mesh.push_face(t, group);
        }
        report.triangles_added += tris.len();
        report.holes_filled += 1;
    }
    report
}

/// The group of the face bordering the first edge of hole loop `lp` (loops walk against
/// their faces, so that face walks `lp[1] -> lp[0]`).
pub(crate) fn loop_group(mesh: &SurfaceMesh, edges: &EdgeMap, lp: &[u32]) -> u32 {
    let (a, b) = (lp[0], lp[1 % lp.len()]);
    edges
        .find_edge(a, b)
        .and_then(|e| edges.edge_halfedges(e).first())
        .map(|&h| mesh.face_groups[edges.halfedge_face(h) as usize])
        .unwrap_or(0)
}

/// Triangulates polygon `lp` minimising total area, never adding an existing edge as a
/// chord. `None` when every triangulation would.
pub(crate) fn min_area_triangulation(
    pos: &[Point],
    lp: &[u32],
    exists: &dyn Fn(u32, u32) -> bool,
) -> Option<Vec<[u32; 3]>> {
    let n = lp.len();
    if n < 3 {
        return None;
    }
    if n == 3 {
        return Some(vec![[lp[0], lp[1], lp[2]]]);
    }
    let p = |i: usize| pos[lp[i] as usize];
    let allowed =
        |i: usize, k: usize| k == i + 1 || (i == 0 && k == n - 1) || !exists(lp[i], lp[k]);
    let idx = |i: usize, k: usize| i * n + k;
    let mut w = vec![f64::INFINITY; n * n];
    let mut split = vec![usize::MAX; n * n];
    for i in 0..n - 1 {
        w[idx(i, i + 1)] = 0.0;
    }
    for gap in 2..n {
        for i in 0..n - gap {
            let k = i + gap;
            if !allowed(i, k) {
                continue;
            }
            let mut best = f64::INFINITY;
            let mut arg = usize::MAX;
            for j in i + 1..k {
                let c = w[idx(i, j)] + w[idx(j, k)];
                if !c.is_finite() {
                    continue;
                }
                let area = 0.5 * (p(j) - p(i)).cross(&(p(k) - p(i))).norm();
                if c + area < best {
                    best = c + area;
                    arg = j;
                }
            }
            w[idx(i, k)] = best;
            split[idx(i, k)] = arg;
        }
    }
    if !w[idx(0, n - 1)].is_finite() {
        return None;
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, k)) = stack.pop() {
        if k < i + 2 {
            continue;
        }
        let j = split[idx(i, k)];
        if j == usize::MAX {
            return None;
        }
        out.push([lp[i], lp[j], lp[k]]);
        stack.push((i, j));
        stack.push((j, k));
    }
    Some(out)
}

/// Ear-clips polygon `lp` in the plane of its Newell normal (with `earcutr`); `None` if that
/// fails or adds an existing edge.
pub(crate) fn ear_clip(
    pos: &[Point],
    lp: &[u32],
    exists: &dyn Fn(u32, u32) -> bool,
) -> Option<Vec<[u32; 3]>> {
    let pts: Vec<Point> = lp.iter().map(|&v| pos[v as usize]).collect();
    let normal = newell_normal(&pts);
    let (u, v) = plane_basis(&normal)?;
    let o = pts[0];
    let flat: Vec<f64> = pts
        .iter()
        .flat_map(|p| [(p - o).dot(&u), (p - o).dot(&v)])
        .collect();
    let tri = earcutr::earcut(&flat, &[], 2).ok()?;
    if tri.len() != 3 * (lp.len() - 2) {
        return None;
    }
    // Earcut emits every triangle with the same winding: orient them all by the total.
    let area2 = |a: usize, b: usize, c: usize| {
        (flat[2 * b] - flat[2 * a]) * (flat[2 * c + 1] - flat[2 * a + 1])
            - (flat[2 * c] - flat[2 * a]) * (flat[2 * b + 1] - flat[2 * a + 1])
    };
    let total: f64 = tri.chunks_exact(3).map(|t| area2(t[0], t[1], t[2])).sum();
    let out: Vec<[u32; 3]> = tri
        .chunks_exact(3)
        .map(|t| {
            let (a, b, c) = (lp[t[0]], lp[t[1]], lp[t[2]]);
            if total >= 0.0 { [a, b, c] } else { [a, c, b] }
        })
        .collect();
    // Chords (edges between non-consecutive loop vertices) must be new.
    let n = lp.len();
    let consecutive = |a: usize, b: usize| (a + 1) % n == b || (b + 1) % n == a;
    for t in tri.chunks_exact(3) {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if !consecutive(a, b) && exists(lp[a], lp[b]) {
                return None;
            }
        }
    }
    Some(out)
}

/// Newell's normal of a closed polygon (not normalised; twice the vector area).
pub(crate) fn newell_normal(pts: &[Point]) -> Vector {
    let n = pts.len();
    let o = pts.first().map_or(Vector::zeros(), |p| p.coords);
    (0..n)
        .map(|i| (pts[i].coords - o).cross(&(pts[(i + 1) % n].coords - o)))
        .sum()
}

/// An orthonormal basis `(u, v)` of the plane perpendicular to `normal`, with
/// `u × v` along `normal`; `None` for a zero normal.
pub(crate) fn plane_basis(normal: &Vector) -> Option<(Vector, Vector)> {
    let len = normal.norm();
    if len.is_nan() || len <= 0.0 || !len.is_finite() {
        return None;
    }
    let n = normal / len;
    let helper = if n.x.abs() < 0.9 {
        Vector::x()
    } else {
        Vector::y()
    };
    let u = helper.cross(&n).normalize();
    let v = n.cross(&u);
    Some((u, v))
}
