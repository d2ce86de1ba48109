//! Clipping to a region and capping the cut.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use smallvec::SmallVec;

use crate::clean::holes::plane_basis;
use crate::mesh::{Point, Polygon, SurfaceMesh, Vector};
use crate::topology::{DEFAULT_DEGENERATE_AREA_RATIO, EdgeMap, boundary_loops, bounds_diagonal};

/// One half-space: the points `p` with `(p - point) · normal <= 0` are kept; the side the
/// normal points to is cut away.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfSpace {
    /// A point on the cutting plane, in metres.
    pub point_m: [f64; 3],
    /// The plane's normal, pointing out of the kept region (any length but zero).
    pub normal: [f64; 3],
}

/// The region a mesh is clipped to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClipRegion {
    /// An axis-aligned box, corners in metres.
    Box {
        /// Minimum corner in metres.
        min_m: [f64; 3],
        /// Maximum corner in metres.
        max_m: [f64; 3],
    },
    /// The intersection of half-spaces.
    HalfSpaces(Vec<HalfSpace>),
}

impl ClipRegion {
    /// The region as half-spaces (a box gives six).
    pub fn half_spaces(&self) -> Vec<HalfSpace> {
        match self {
            ClipRegion::HalfSpaces(h) => h.clone(),
            ClipRegion::Box { min_m, max_m } => {
                let mut out = Vec::with_capacity(6);
                for k in 0..3 {
                    let mut n = [0.0; 3];
                    n[k] = 1.0;
                    out.push(HalfSpace {
                        point_m: *max_m,
                        normal: n,
                    });
                    n[k] = -1.0;
                    out.push(HalfSpace {
                        point_m: *min_m,
                        normal: n,
                    });
                }
                out
            }
        }
    }

    /// Checks that every normal is finite and non-zero, every point finite, and that a box
    /// has `min < max` on every axis; returns what is wrong otherwise.
    pub fn validate(&self) -> Result<(), String> {
        if let ClipRegion::Box { min_m, max_m } = self
            && (0..3).any(|k| min_m[k].partial_cmp(&max_m[k]) != Some(std::cmp::Ordering::Less))
        {
            return Err(format!(
                "box minimum {min_m:?} is not below maximum {max_m:?}"
            ));
        }
        for h in self.half_spaces() {
            if h.point_m.iter().chain(&h.normal).any(|c| !c.is_finite()) {
                return Err(format!("half-space {h:?} has a non-finite value"));
            }
            if h.normal.iter().all(|&c| c == 0.0) {
                return Err(format!("half-space at {:?} has a zero normal", h.point_m));
            }
        }
        Ok(())
    }
}

/// What [`clip`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ClipReport {
    /// Half-spaces applied.
    pub planes: usize,
    /// Faces entirely outside the region, removed.
    pub faces_removed: usize,
    /// Faces crossing a plane, replaced by their inside part.
    pub faces_cut: usize,
    /// Vertices created where edges cross a plane.
    pub vertices_added: usize,
    /// Closed cut loops capped.
    pub cap_loops: usize,
    /// Triangles of the caps.
    pub cap_triangles: usize,
    /// Flat cap slivers (collinear cut points) repaired by an edge flip.
    pub cap_slivers_flipped: usize,
    /// Cut loops that could not be capped (an open input, or a loop ear clipping rejects).
    pub uncapped_loops: usize,
}

/// Relative distance (to the bounding-box diagonal) under which a vertex counts as on a
/// plane.
const ON_PLANE_EPS: f64 = 1e-9;

/// Clips `mesh` to `region` and closes every cut with a planar cap.
///
/// Each plane in turn: faces inside are kept unchanged (quads stay quads), faces outside are
/// removed, crossing faces are split into triangles and replaced by their inside parts
/// (sharing the new vertices along each cut edge). The cut's boundary loops in the plane
/// are then triangulated together, outer loops with the loops they contain as holes (ear
/// clipping with `earcutr`), and added as caps facing out of the region. A closed input
/// stays closed.
pub fn clip(mesh: &mut SurfaceMesh, region: &ClipRegion) -> ClipReport {
    let mut report = ClipReport::default();
    for h in region.half_spaces() {
        let n = Vector::from(h.normal);
        let len = n.norm();
        if len.is_nan() || len <= 0.0 || !len.is_finite() || mesh.faces.is_empty() {
            continue;
        }
        report.planes += 1;
        clip_plane(mesh, &Point::from(h.point_m), &(n / len), &mut report);
    }
    report
}

fn clip_plane(mesh: &mut SurfaceMesh, point: &Point, n: &Vector, report: &mut ClipReport) {
    let eps = ON_PLANE_EPS * bounds_diagonal(mesh).max(f64::MIN_POSITIVE);
    let dist: Vec<f64> = mesh.positions.iter().map(|p| (p - point).dot(n)).collect();
    let side = |v: u32| -> i8 {
        let d = dist[v as usize];
        if d > eps {
            1
        } else if d < -eps {
            -1
        } else {
            0
        }
    };
    let old_faces = std::mem::take(&mut mesh.faces);
    let old_groups = std::mem::take(&mut mesh.face_groups);
    let mut cut_vertex: HashMap<(u32, u32), u32> = HashMap::new();
    for (f, g) in old_faces.into_iter().zip(old_groups) {
        let sides: SmallVec<[i8; 4]> = f.iter().map(|&v| side(v)).collect();
        let any_out = sides.contains(&1);
        let any_in = sides.contains(&-1);
        if !any_out {
            if any_in {
                mesh.faces.push(f);
                mesh.face_groups.push(g);
            } else {
                // Entirely on the plane: keep it if it faces out of the region (it is part
                // of the region's boundary there).
                let pts: Vec<Point> = f.iter().map(|&v| mesh.positions[v as usize]).collect();
                if crate::clean::holes::newell_normal(&pts).dot(n) > 0.0 {
                    mesh.faces.push(f);
                    mesh.face_groups.push(g);
                } else {
                    report.faces_removed += 1;
                }
            }
            continue;
        }
        if !any_in {
            report.faces_removed += 1;
            continue;
        }
        report.faces_cut += 1;
        // Split the polygon into triangles, then keep each triangle's inside part.
        let tmp = SurfaceMesh {
            positions: f.iter().map(|&v| mesh.positions[v as usize]).collect(),
            faces: vec![(0..f.len() as u32).collect()],
            face_groups: vec![0],
            groups: vec![String::new()],
        };
        let tris: Vec<[u32; 3]> = tmp
            .triangles()
            .map(|(t, _)| t.map(|i| f[i as usize]))
            .collect();
        for t in tris {
            let mut piece: Polygon = SmallVec::new();
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let (sa, sb) = (side(a), side(b));
                if sa <= 0 {
                    piece.push(a);
                }
                if (sa < 0 && sb > 0) || (sa > 0 && sb < 0) {
                    let key = (a.min(b), a.max(b));
                    let v = *cut_vertex.entry(key).or_insert_with(|| {
                        let (pa, pb) = (
                            mesh.positions[key.0 as usize],
                            mesh.positions[key.1 as usize],
                        );
                        let (da, db) = (dist[key.0 as usize], dist[key.1 as usize]);
                        let s = da / (da - db);
                        mesh.positions.push(pa + (pb - pa) * s);
                        report.vertices_added += 1;
                        (mesh.positions.len() - 1) as u32
                    });
                    piece.push(v);
                }
            }
            if piece.len() >= 3 {
                mesh.faces.push(piece);
                mesh.face_groups.push(g);
            }
        }
    }
    cap(mesh, point, n, eps, report);
    mesh.remove_unused_vertices();
}

/// Triangulates the boundary loops lying in the plane and adds them as caps facing `n`.
fn cap(mesh: &mut SurfaceMesh, point: &Point, n: &Vector, eps: f64, report: &mut ClipReport) {
    if mesh.faces.is_empty() {
        return;
    }
    let edges = EdgeMap::new(mesh);
    let on_plane = |v: u32| ((mesh.positions[v as usize] - point).dot(n)).abs() <= 4.0 * eps;
    let loops: Vec<Vec<u32>> = boundary_loops(&edges)
        .into_iter()
        .filter(|l| l.iter().all(|&v| on_plane(v)))
        .collect();
    if loops.is_empty() {
        return;
    }
    let Some((u, w)) = plane_basis(n) else { return };
    let to2 = |v: u32| {
        let d = mesh.positions[v as usize] - point;
        [d.dot(&u), d.dot(&w)]
    };
    let flat: Vec<Vec<[f64; 2]>> = loops
        .iter()
        .map(|l| l.iter().map(|&v| to2(v)).collect())
        .collect();
    let area: Vec<f64> = flat.iter().map(|p| signed_area(p)).collect();
    // Loops walk the hole's direction, so an outer loop of a cap facing +n is counter-
    // clockwise (positive) and a hole in the cap is clockwise.
    let outers: Vec<usize> = (0..loops.len()).filter(|&i| area[i] > 0.0).collect();
    let mut holes_of: Vec<Vec<usize>> = vec![Vec::new(); loops.len()];
    for i in (0..loops.len()).filter(|&i| area[i] < 0.0) {
        let probe = flat[i][0];
        let owner = outers
            .iter()
            .copied()
            .filter(|&o| point_in_polygon(probe, &flat[o]))
            .min_by(|&a, &b| area[a].total_cmp(&area[b]));
        match owner {
            Some(o) => holes_of[o].push(i),
            None => report.uncapped_loops += 1,
        }
    }
    let first_cap_face = mesh.faces.len();
    for &o in &outers {
        let mut coords: Vec<f64> = Vec::new();
        let mut verts: Vec<u32> = Vec::new();
        let mut hole_starts = Vec::new();
        for (k, &l) in std::iter::once(&o).chain(&holes_of[o]).enumerate() {
            if k > 0 {
                hole_starts.push(verts.len());
            }
            for (j, &v) in loops[l].iter().enumerate() {
                coords.extend_from_slice(&flat[l][j]);
                verts.push(v);
            }
        }
        let expected = verts.len() - 2 + 2 * holes_of[o].len();
        match earcutr::earcut(&coords, &hole_starts, 2) {
            Ok(tri) if tri.len() == 3 * expected => {
                let group = crate::clean::holes::loop_group(mesh, &edges, &loops[o]);
                // Earcut emits every triangle with the same winding; orient them all by
                // their total signed area (single triangles may be flat where cut points
                // are collinear, so their own sign is noise).
                let area2 = |a: usize, b: usize, c: usize| {
                    (coords[2 * b] - coords[2 * a]) * (coords[2 * c + 1] - coords[2 * a + 1])
                        - (coords[2 * c] - coords[2 * a]) * (coords[2 * b + 1] - coords[2 * a + 1])
                };
                let total: f64 = tri.chunks_exact(3).map(|t| area2(t[0], t[1], t[2])).sum();
                for t in tri.chunks_exact(3) {
                    let (a, b, c) = (verts[t[0]], verts[t[1]], verts[t[2]]);
                    let face = if total >= 0.0 { [a, b, c] } else { [a, c, b] };
                    mesh.push_face(&face, group);
                    report.cap_triangles += 1;
                }
                report.cap_loops += 1 + holes_of[o].len();
            }
            _ => report.uncapped_loops += 1 + holes_of[o].len(),
        }
    }
    // Cut points along a planar polygon are collinear, so ear clipping leaves flat slivers;
    // flip them away.
    let caps: Vec<usize> = (first_cap_face..mesh.faces.len()).collect();
    let min_area = DEFAULT_DEGENERATE_AREA_RATIO * bounds_diagonal(mesh).powi(2);
    report.cap_slivers_flipped += crate::clean::degenerate::flip_flat_faces(mesh, &caps, min_area);
}

fn signed_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    0.5 * (0..n)
        .map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1])
        .sum::<f64>()
}

fn point_in_polygon(q: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > q[1]) != (b[1] > q[1]) {
            let x = a[0] + (q[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if q[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}
