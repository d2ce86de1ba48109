//! Dropping degenerate and duplicate faces.

use std::collections::{HashMap, HashSet};

use serde::Serialize;
use smallvec::SmallVec;

use crate::mesh::{Polygon, SurfaceMesh};
use crate::topology::{EdgeMap, bounds_diagonal, polygon_area};

/// What [`drop_degenerate_faces`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DegenerateReport {
    /// Faces that repeat a vertex (not consecutively), removed.
    pub repeated_vertex_faces: usize,
    /// Faces with the same vertex set as an earlier face (either orientation), removed.
    pub duplicate_faces: usize,
    /// Zero-area triangles repaired by flipping their longest edge with the neighbouring
    /// triangle (a vertex lying on the opposite edge: the surface stays closed).
    pub zero_area_faces_flipped: usize,
    /// Faces with (near) zero area that could not be flipped, removed.
    pub zero_area_faces: usize,
    /// Vertices left unused, removed.
    pub unused_vertices_removed: usize,
}

impl DegenerateReport {
    /// Total faces removed.
    pub fn faces_removed(&self) -> usize {
        self.repeated_vertex_faces + self.zero_area_faces + self.duplicate_faces
    }
}

/// Flip passes before giving up on the remaining zero-area faces.
const FLIP_PASSES: usize = 4;

/// Removes faces that repeat a vertex and faces with the same vertex set as an earlier face
/// (whatever their orientation; the first is kept); then repairs faces whose area is at most
/// `area_ratio` times the squared bounding-box diagonal. A zero-area triangle whose vertex
/// lies on its longest edge is flipped with the triangle across that edge (both become
/// proper triangles, nothing opens); other zero-area faces are removed. Unused vertices are
/// dropped.
pub fn drop_degenerate_faces(mesh: &mut SurfaceMesh, area_ratio: f64) -> DegenerateReport {
    let min_area = area_ratio.max(0.0) * bounds_diagonal(mesh).powi(2);
    let mut report = DegenerateReport::default();
    let mut seen: HashMap<SmallVec<[u32; 4]>, u32> = HashMap::with_capacity(mesh.faces.len());
    let mut keep = vec![true; mesh.faces.len()];
    for (fi, f) in mesh.faces.iter().enumerate() {
        let mut key: SmallVec<[u32; 4]> = f.clone();
        key.sort_unstable();
        if key.windows(2).any(|w| w[0] == w[1]) {
            report.repeated_vertex_faces += 1;
            keep[fi] = false;
        } else if seen.insert(key, fi as u32).is_some() {
            report.duplicate_faces += 1;
            keep[fi] = false;
        }
    }
    if report.faces_removed() > 0 {
        mesh.retain_faces(|i| keep[i]);
    }
    let all: Vec<usize> = (0..mesh.faces.len()).collect();
    report.zero_area_faces_flipped = flip_flat_faces(mesh, &all, min_area);
    let is_flat =
        |mesh: &SurfaceMesh, f: usize| polygon_area(&mesh.positions, &mesh.faces[f]) <= min_area;
    let flat: Vec<bool> = (0..mesh.faces.len()).map(|f| is_flat(mesh, f)).collect();
    report.zero_area_faces = mesh.retain_faces(|i| !flat[i]);
    report.unused_vertices_removed = mesh.remove_unused_vertices();
    report
}

/// Repairs zero-area triangles among `candidates` (face indices) by flipping their longest
/// edge with the neighbouring triangle, in a few passes; returns how many flips were made.
/// Faces keep their indices.
pub(crate) fn flip_flat_faces(
    mesh: &mut SurfaceMesh,
    candidates: &[usize],
    min_area: f64,
) -> usize {
    let mut total = 0;
    for _ in 0..FLIP_PASSES {
        let flat: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&f| f < mesh.faces.len())
            .filter(|&f| polygon_area(&mesh.positions, &mesh.faces[f]) <= min_area)
            .collect();
        if flat.is_empty() {
            break;
        }
        let flips = flip_flat_triangles(mesh, &flat, min_area);
        total += flips;
        if flips == 0 {
            break;
        }
    }
    total
}

/// One pass of edge flips over the zero-area faces `flat`; returns how many were repaired.
fn flip_flat_triangles(mesh: &mut SurfaceMesh, flat: &[usize], min_area: f64) -> usize {
    let edges = EdgeMap::new(mesh);
    let mut touched = vec![false; mesh.faces.len()];
    let mut added: HashSet<(u32, u32)> = HashSet::new();
    let mut flips = 0;
    for &f in flat {
        if touched[f] || mesh.faces[f].len() != 3 {
            continue;
        }
        let t = [mesh.faces[f][0], mesh.faces[f][1], mesh.faces[f][2]];
        let p = |v: u32| mesh.positions[v as usize];
        // Longest edge (t[k], t[k+1]) and the vertex c opposite it.
        let k = (0..3)
            .max_by(|&i, &j| {
                let li = (p(t[i]) - p(t[(i + 1) % 3])).norm_squared();
                let lj = (p(t[j]) - p(t[(j + 1) % 3])).norm_squared();
                li.total_cmp(&lj)
            })
            .unwrap_or(0);
        let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
        let Some(e) = edges.find_edge(a, b) else {
            continue;
        };
        let uses = edges.edge_halfedges(e);
        if uses.len() != 2 {
            continue;
        }
        let Some(&h2) = uses.iter().find(|&&h| edges.halfedge_face(h) as usize != f) else {
            continue;
        };
        let g = edges.halfedge_face(h2) as usize;
        // The neighbour must be an untouched triangle walking the edge b -> a.
        if touched[g] || mesh.faces[g].len() != 3 || edges.halfedge_from(h2) != b {
            continue;
        }
        let Some(&x) = mesh.faces[g].iter().find(|&&v| v != a && v != b) else {
            continue;
        };
        if x == c || edges.find_edge(c, x).is_some() || added.contains(&(c.min(x), c.max(x))) {
            continue;
        }
        let new_f: Polygon = SmallVec::from_slice(&[a, x, c]);
        let new_g: Polygon = SmallVec::from_slice(&[x, b, c]);
        // Only flip if it helps: both new triangles must have area.
        if polygon_area(&mesh.positions, &new_f) <= min_area
            || polygon_area(&mesh.positions, &new_g) <= min_area
        {
            continue;
        }
        mesh.faces[f] = new_f;
        mesh.faces[g] = new_g;
        touched[f] = true;
        touched[g] = true;
        added.insert((c.min(x), c.max(x)));
        flips += 1;
    }
    flips
}
