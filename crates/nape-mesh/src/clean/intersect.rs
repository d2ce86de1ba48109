//! Counting self-intersections: pairs of non-adjacent triangles that intersect.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use rayon::prelude::*;

use crate::mesh::{Point, SurfaceMesh, Vector};

/// Relative tolerance under which an orientation determinant counts as zero (coplanar).
const ORIENT_EPS: f64 = 1e-12;

/// Number of intersecting triangle pairs of `mesh` that are not adjacent.
///
/// Polygons are split as in [`SurfaceMesh::triangles`]; triangles of the same polygon and
/// triangles sharing an edge are never counted. Triangles sharing one vertex count when they
/// cross away from it; disjoint triangles count when they cross or touch. Coplanar overlaps
/// are not detected (they need an exactly coplanar configuration, rare in scanned data).
/// Degenerate triangles (repeated vertex or zero area) are skipped.
///
/// Broad phase: parry's AABB BVH; narrow phase: segment–triangle orientation tests in f64
/// with a relative coplanarity tolerance. Parallel over triangles with rayon.
pub fn count_self_intersections(mesh: &SurfaceMesh) -> usize {
    intersecting_pairs(mesh).len()
}

/// The intersecting triangle pairs counted by [`count_self_intersections`], each as the two
/// source face indices (lower first), sorted.
pub fn self_intersecting_faces(mesh: &SurfaceMesh) -> Vec<(u32, u32)> {
    let tris: Vec<([u32; 3], usize)> = mesh.triangles().collect();
    let mut pairs: Vec<(u32, u32)> = intersecting_pairs(mesh)
        .into_iter()
        .map(|(i, j)| {
            let (a, b) = (tris[i as usize].1 as u32, tris[j as usize].1 as u32);
            (a.min(b), a.max(b))
        })
        .collect();
    pairs.sort_unstable();
    pairs
}

fn intersecting_pairs(mesh: &SurfaceMesh) -> Vec<(u32, u32)> {
    let tris: Vec<([u32; 3], usize)> = mesh
        .triangles()
        .filter(|(t, _)| {
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2] && mesh.triangle_area(*t) > 0.0
        })
        .collect();
    if tris.len() < 2 {
        return Vec::new();
    }
    let pos = &mesh.positions;
    let aabbs: Vec<Aabb> = tris
        .iter()
        .map(|(t, _)| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            let lo = a.inf(&b).inf(&c);
            let hi = a.sup(&b).sup(&c);
            Aabb::new(
                PVector::new(lo.x, lo.y, lo.z),
                PVector::new(hi.x, hi.y, hi.z),
            )
        })
        .collect();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
    let mut pairs: Vec<(u32, u32)> = (0..tris.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let (ti, fi) = tris[i];
            let mut found = Vec::new();
            for j in bvh.intersect_aabb(&aabbs[i]) {
                let j = j as usize;
                if j <= i {
                    continue;
                }
                let (tj, fj) = tris[j];
                if fi == fj {
                    continue;
                }
                if triangles_intersect(pos, ti, tj) {
                    found.push((i as u32, j as u32));
                }
            }
            found
        })
        .collect();
    pairs.sort_unstable();
    pairs
}

/// Whether two triangles (vertex indices into `pos`) intersect, excluding shared vertices and
/// edges (see [`count_self_intersections`]).
fn triangles_intersect(pos: &[Point], t1: [u32; 3], t2: [u32; 3]) -> bool {
    let shared: Vec<(usize, usize)> = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .filter(|&(i, j)| t1[i] == t2[j])
        .collect();
    let o = pos[t1[0] as usize];
    let p1 = t1.map(|i| pos[i as usize] - o);
    let p2 = t2.map(|i| pos[i as usize] - o);
    match shared.as_slice() {
        [] => {
            (0..3).any(|k| segment_hits_triangle(p1[k], p1[(k + 1) % 3], p2))
                || (0..3).any(|k| segment_hits_triangle(p2[k], p2[(k + 1) % 3], p1))
        }
        [(i, j)] => {
            // The edges opposite the shared vertex are the only ones that can cross the other
            // triangle away from that vertex (unless the triangles are coplanar).
            segment_hits_triangle(p1[(i + 1) % 3], p1[(i + 2) % 3], p2)
                || segment_hits_triangle(p2[(j + 1) % 3], p2[(j + 2) % 3], p1)
        }
        _ => false,
    }
}

/// Sign of the orientation of `d` relative to the plane through `a`, `b`, `c`, with a
/// relative tolerance: 0 for (nearly) coplanar.
fn orient(a: Vector, b: Vector, c: Vector, d: Vector) -> i8 {
    let (u, v, w) = (b - a, c - a, d - a);
    let det = u.cross(&v).dot(&w);
    let scale = u.norm() * v.norm() * w.norm();
    if det.abs() <= ORIENT_EPS * scale {
        0
    } else if det > 0.0 {
        1
    } else {
        -1
    }
}

/// Whether segment `p`–`q` meets triangle `t` (touching counts, coplanar does not).
fn segment_hits_triangle(p: Vector, q: Vector, t: [Vector; 3]) -> bool {
    let sp = orient(t[0], t[1], t[2], p);
    let sq = orient(t[0], t[1], t[2], q);
    if sp == sq {
        // Same side, or both on the plane (coplanar: not handled).
        return false;
    }
    if sp * sq > 0 {
        return false;
    }
    let s = [
        orient(p, q, t[0], t[1]),
        orient(p, q, t[1], t[2]),
        orient(p, q, t[2], t[0]),
    ];
    (s.iter().all(|&x| x >= 0) || s.iter().all(|&x| x <= 0)) && s.iter().any(|&x| x != 0)
}
