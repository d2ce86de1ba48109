//! The surface checks both meshers run first: a closed, manifold, consistently and outward
//! oriented surface without degenerate faces or self-intersections.

use nape_mesh::SurfaceMesh;
use nape_mesh::topology::{MeshQuality, assess};

use crate::error::VolumeError;

/// Checks that `surface` bounds a solid and returns its assessment (see
/// [`nape_mesh::topology::assess`]), or the first problem found, in the order: invalid
/// mesh, open, non-manifold, inconsistent orientation, inverted, degenerate faces,
/// self-intersections.
pub fn check_solid_surface(surface: &SurfaceMesh) -> Result<MeshQuality, VolumeError> {
    surface.check()?;
    let q = assess(surface);
    if !q.closed {
        return Err(VolumeError::OpenSurface { edges: q.boundary_edges, loops: q.boundary_loops });
    }
    if !q.manifold {
        return Err(VolumeError::NonManifold {
            edges: q.non_manifold_edges,
            vertices: q.non_manifold_vertices,
        });
    }
    if !q.consistently_oriented {
        return Err(VolumeError::InconsistentOrientation);
    }
    if !q.oriented_outward || q.volume_m3 <= 0.0 {
        return Err(VolumeError::Inverted { volume_m3: q.volume_m3 });
    }
    if q.degenerate_faces > 0 {
        return Err(VolumeError::Degenerate(q.degenerate_faces));
    }
    if q.self_intersections > 0 {
        let first =
            nape_mesh::clean::self_intersecting_faces(surface).first().copied().unwrap_or((0, 0));
        return Err(VolumeError::SelfIntersecting { count: q.self_intersections, first });
    }
    Ok(q)
}
