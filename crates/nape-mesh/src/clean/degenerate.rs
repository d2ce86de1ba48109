//! Dropping degenerate and duplicate faces.

use std::collections::HashMap;

use serde::Serialize;
use smallvec::SmallVec;

use crate::mesh::SurfaceMesh;
use crate::topology::{bounds_diagonal, polygon_area};

/// What [`drop_degenerate_faces`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DegenerateReport {
    /// Faces that repeat a vertex (not consecutively), removed.
    pub repeated_vertex_faces: usize,
    /// Faces with (near) zero area, removed.
    pub zero_area_faces: usize,
    /// Faces with the same vertex set as an earlier face (either orientation), removed.
    pub duplicate_faces: usize,
    /// Vertices left unused, removed.
    pub unused_vertices_removed: usize,
}

impl DegenerateReport {
    /// Total faces removed.
    pub fn faces_removed(&self) -> usize {
        self.repeated_vertex_faces + self.zero_area_faces + self.duplicate_faces
    }
}

/// Removes faces that repeat a vertex, faces whose area is at most `area_ratio` times the
/// squared bounding-box diagonal, and faces with the same vertex set as an earlier face
/// (whatever their orientation; the first is kept). Unused vertices are dropped.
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
        } else if polygon_area(&mesh.positions, f) <= min_area {
            report.zero_area_faces += 1;
            keep[fi] = false;
        } else if seen.insert(key, fi as u32).is_some() {
            report.duplicate_faces += 1;
            keep[fi] = false;
        }
    }
    if report.faces_removed() > 0 {
        mesh.retain_faces(|i| keep[i]);
        report.unused_vertices_removed = mesh.remove_unused_vertices();
    }
    report
}
