//! Counting self-intersections: pairs of non-adjacent triangles that intersect.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use rayon::prelude::*;

use crate::mesh::{Point, SurfaceMesh};

/// Number of intersecting triangle pairs of `mesh` that are not adjacent.
///
/// Polygons are split as in [`SurfaceMesh::triangles`]; triangles of the same polygon and
/// triangles sharing an edge are never counted. Triangles sharing one vertex count when they
/// cross away from it; disjoint triangles count when they cross or touch. Coplanar overlaps
/// are not detected (they need an exactly coplanar configuration, rare in scanned data).
/// Degenerate triangles (repeated vertex or zero area) are skipped.
///
/// Broad phase: parry's AABB BVH; narrow phase: segment–triangle orientation tests with
/// exact predicates (`robust`), so that nearly coplanar neighbours, common on flat parts of
/// a surface, are never reported by rounding. Parallel over triangles with rayon.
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
    let corners: Vec<[Point; 3]> = tris
        .iter()
        .map(|(t, _)| t.map(|i| pos[i as usize]))
        .collect();
    let aabbs: Vec<Aabb> = corners
        .iter()
        .map(|[a, b, c]| {
            let lo = a.inf(b).inf(c);
            let hi = a.sup(b).sup(c);
            Aabb::new(
                PVector::new(lo.x, lo.y, lo.z),
                PVector::new(hi.x, hi.y, hi.z),
            )
        })
        .collect();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
    let chunk = 1024;
    let mut pairs: Vec<(u32, u32)> = (0..tris.len().div_ceil(chunk))
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut found = Vec::new();
            for i in c * chunk..((c + 1) * chunk).min(tris.len()) {
                let (ti, fi) = tris[i];
                for j in bvh.intersect_aabb(&aabbs[i]) {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let (tj, fj) = tris[j];
                    if fi != fj && triangles_intersect(ti, &corners[i], tj, &corners[j]) {
                        found.push((i as u32, j as u32));
                    }
                }
            }
            found
        })
        .collect();
    pairs.sort_unstable();
    pairs
}

/// Whether two triangles (vertex indices and positions) intersect, excluding shared
/// vertices and edges (see [`count_self_intersections`]).
fn triangles_intersect(t1: [u32; 3], p1: &[Point; 3], t2: [u32; 3], p2: &[Point; 3]) -> bool {
    let mut shared = 0;
    let (mut si, mut sj) = (0, 0);
    for (i, a) in t1.iter().enumerate() {
        for (j, b) in t2.iter().enumerate() {
            if a == b {
                shared += 1;
                (si, sj) = (i, j);
            }
        }
    }
    if shared > 1 {
        return false;
    }
    // Early out: one triangle strictly on one side of the other's plane.
    if strictly_one_side(p1, p2) || strictly_one_side(p2, p1) {
        return false;
    }
    if shared == 0 {
        (0..3).any(|k| segment_hits_triangle(p1[k], p1[(k + 1) % 3], p2))
            || (0..3).any(|k| segment_hits_triangle(p2[k], p2[(k + 1) % 3], p1))
    } else {
        // The edges opposite the shared vertex are the only ones that can cross the other
        // triangle away from that vertex (unless the triangles are coplanar).
        segment_hits_triangle(p1[(si + 1) % 3], p1[(si + 2) % 3], p2)
            || segment_hits_triangle(p2[(sj + 1) % 3], p2[(sj + 2) % 3], p1)
    }
}

/// Whether every corner of `q` is strictly on the same side of the plane of `t`. Shared
/// corners lie on the plane, so this never holds for them.
fn strictly_one_side(t: &[Point; 3], q: &[Point; 3]) -> bool {
    let s = q.map(|p| orient(t[0], t[1], t[2], p));
    s.iter().all(|&x| x > 0) || s.iter().all(|&x| x < 0)
}

/// The exact sign of the orientation of `d` relative to the plane through `a`, `b`, `c`
/// (Shewchuk's adaptive-precision predicate): 0 only when the four points are exactly
/// coplanar.
fn orient(a: Point, b: Point, c: Point, d: Point) -> i8 {
    let coord = |p: Point| robust::Coord3D {
        x: p.x,
        y: p.y,
        z: p.z,
    };
    let det = robust::orient3d(coord(a), coord(b), coord(c), coord(d));
    if det > 0.0 {
        1
    } else if det < 0.0 {
        -1
    } else {
        0
    }
}

/// Whether segment `p`–`q` meets triangle `t` (touching counts, coplanar does not).
fn segment_hits_triangle(p: Point, q: Point, t: &[Point; 3]) -> bool {
    let sp = orient(t[0], t[1], t[2], p);
    let sq = orient(t[0], t[1], t[2], q);
    // Same side, or both on the plane (coplanar: not handled).
    if sp == sq || sp * sq > 0 {
        return false;
    }
    let s = [
        orient(p, q, t[0], t[1]),
        orient(p, q, t[1], t[2]),
        orient(p, q, t[2], t[0]),
    ];
    (s.iter().all(|&x| x >= 0) || s.iter().all(|&x| x <= 0)) && s.iter().any(|&x| x != 0)
}
