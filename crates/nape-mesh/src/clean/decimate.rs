//! Decimation with meshoptimizer, keeping the surface closed.

use serde::{Deserialize, Serialize};

use crate::mesh::SurfaceMesh;
use crate::topology::{EdgeMap, non_manifold_vertices};

/// How far [`decimate`] simplifies. With both limits set, it stops at whichever it reaches
/// first: the face budget or the error bound.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecimateTarget {
    /// Target number of triangles.
    pub max_faces: Option<usize>,
    /// Largest allowed deviation from the input surface, in metres.
    pub max_error_m: Option<f64>,
}

impl DecimateTarget {
    /// Checks that at least one limit is set and that the limits are usable.
    pub fn validate(&self) -> Result<(), String> {
        match (self.max_faces, self.max_error_m) {
            (None, None) => Err("set max_faces, max_error_m or both".into()),
            (Some(0), _) => Err("max_faces must be at least 1".into()),
            (_, Some(e)) if !(e.is_finite() && e >= 0.0) => Err(format!(
                "max_error_m must be a finite length of at least 0, not {e}"
            )),
            _ => Ok(()),
        }
    }
}

/// What [`decimate`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DecimateReport {
    /// Faces before (polygons).
    pub faces_before: usize,
    /// Triangles before (after splitting polygons).
    pub triangles_before: usize,
    /// Triangles after.
    pub triangles_after: usize,
    /// Deviation meshoptimizer reports for the result, in metres.
    pub error_m: f64,
    /// Vertices after.
    pub vertices_after: usize,
    /// Whether the result is still closed (no boundary edges).
    pub closed: bool,
    /// Whether the result is still 2-manifold.
    pub manifold: bool,
    /// Decimations redone with a 15 % larger face budget because the result crossed itself
    /// (set by `clean`).
    pub crossing_retries: usize,
    /// Pairs of crossing triangles in the kept result, after its repairs (set by `clean`).
    pub crossings_after: usize,
}

/// Simplifies `mesh` to `target` with meshoptimizer's edge-collapse simplifier (border
/// vertices locked, absolute error in metres). The result is a triangle mesh whose vertices
/// are a subset of the input's (positions are never moved); each triangle takes the group of
/// a face of its first vertex. The report says whether the result is still closed and
/// manifold; `clean` repairs it otherwise.
pub fn decimate(mesh: &mut SurfaceMesh, target: &DecimateTarget) -> DecimateReport {
    let faces_before = mesh.face_count();
    let tris: Vec<[u32; 3]> = mesh.triangles().map(|(t, _)| t).collect();
    let mut report = DecimateReport {
        faces_before,
        triangles_before: tris.len(),
        ..Default::default()
    };
    // Positions relative to the bounds centre, so f32 keeps sub-micrometre precision.
    let centre = mesh
        .bounds()
        .map_or(nalgebra::Point3::origin(), |(lo, hi)| {
            nalgebra::center(&lo, &hi)
        });
    let verts: Vec<[f32; 3]> = mesh
        .positions
        .iter()
        .map(|p| {
            let d = p - centre;
            [d.x as f32, d.y as f32, d.z as f32]
        })
        .collect();
    let indices: Vec<u32> = tris.iter().flatten().copied().collect();
    let target_count = target
        .max_faces
        .map_or(0, |f| f.saturating_mul(3))
        .min(indices.len());
    let target_error = target.max_error_m.map_or(f32::MAX, |e| e as f32);
    let options = meshopt::SimplifyOptions::LockBorder | meshopt::SimplifyOptions::ErrorAbsolute;
    let mut error = 0.0f32;
    let out = if target_count >= indices.len() && target.max_error_m.is_none() {
        indices.clone()
    } else {
        meshopt::simplify_decoder(
            &indices,
            &verts,
            target_count,
            target_error,
            options,
            Some(&mut error),
        )
    };
    report.error_m = f64::from(error);
    // Group of each vertex: the group of some face using it.
    let mut vertex_group = vec![0u32; mesh.positions.len()];
    for (f, &g) in mesh.faces.iter().zip(&mesh.face_groups) {
        for &v in f {
            vertex_group[v as usize] = g;
        }
    }
    mesh.faces.clear();
    mesh.face_groups.clear();
    for t in out.chunks_exact(3) {
        if t.iter().all(|&v| (v as usize) < vertex_group.len()) {
            mesh.push_face(t, vertex_group[t[0] as usize]);
        }
    }
    mesh.remove_unused_vertices();
    report.triangles_after = mesh.face_count();
    report.vertices_after = mesh.vertex_count();
    let edges = EdgeMap::new(mesh);
    report.closed = edges.boundary_edges().is_empty();
    report.manifold =
        edges.non_manifold_edges().is_empty() && non_manifold_vertices(mesh, &edges).is_empty();
    report
}
