//! The surface checks both meshers run first (the extrusion in this crate and the TetGen
//! driver of the `nape-volume` tool): a closed, manifold, consistently and outward oriented
//! surface without degenerate faces or self-intersections.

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
    closed_and_outward(&q, q.manifold)?;
    if q.degenerate_faces > 0 {
        return Err(VolumeError::Degenerate(q.degenerate_faces));
    }
    if q.self_intersections > 0 {
        let first = nape_mesh::clean::self_intersecting_faces(surface)
            .first()
            .copied()
            .unwrap_or((0, 0));
        return Err(VolumeError::SelfIntersecting {
            count: q.self_intersections,
            first,
        });
    }
    Ok(q)
}

/// The checks both meshers share, in order: closed, `manifold` (as the caller defines it),
/// consistently oriented, outward with a positive volume.
fn closed_and_outward(q: &MeshQuality, manifold: bool) -> Result<(), VolumeError> {
    if !q.closed {
        return Err(VolumeError::OpenSurface {
            edges: q.boundary_edges,
            loops: q.boundary_loops,
        });
    }
    if !manifold {
        return Err(VolumeError::NonManifold {
            edges: q.non_manifold_edges,
            vertices: q.non_manifold_vertices,
        });
    }
    if !q.consistently_oriented {
        return Err(VolumeError::InconsistentOrientation);
    }
    if !q.oriented_outward || q.volume_m3 <= 0.0 {
        return Err(VolumeError::Inverted {
            volume_m3: q.volume_m3,
        });
    }
    Ok(())
}

/// What [`check_extrudable_surface`] found: the assessment and the faces the extrusion must
/// leave out.
#[derive(Clone, Debug)]
pub struct ExtrudableSurface {
    /// The surface's assessment.
    pub quality: MeshQuality,
    /// Per face: it touches a self-intersection, a non-manifold vertex or is degenerate.
    pub excluded: Vec<bool>,
}

/// The checks for extrusion, which casts rays against the surface and so needs a closed,
/// edge-manifold surface oriented outward. Defects that only spoil the surface locally —
/// self-intersections, non-manifold (pinched) vertices, degenerate faces — are tolerated:
/// the faces involved are reported in [`ExtrudableSurface::excluded`] and not extruded.
pub fn check_extrudable_surface(surface: &SurfaceMesh) -> Result<ExtrudableSurface, VolumeError> {
    use nape_mesh::topology::{
        EdgeMap, bounds_diagonal, is_degenerate_face, non_manifold_vertices,
    };
    surface.check()?;
    let q = assess(surface);
    closed_and_outward(&q, q.non_manifold_edges == 0)?;
    let mut excluded = vec![false; surface.face_count()];
    if q.self_intersections > 0 {
        for (a, b) in nape_mesh::clean::self_intersecting_faces(surface) {
            excluded[a as usize] = true;
            excluded[b as usize] = true;
        }
    }
    if q.non_manifold_vertices > 0 {
        let edges = EdgeMap::new(surface);
        let mut pinched = vec![false; surface.vertex_count()];
        for v in non_manifold_vertices(surface, &edges) {
            pinched[v as usize] = true;
        }
        for (f, poly) in surface.faces.iter().enumerate() {
            if poly.iter().any(|&v| pinched[v as usize]) {
                excluded[f] = true;
            }
        }
    }
    if q.degenerate_faces > 0 {
        let min_area =
            nape_mesh::topology::DEFAULT_DEGENERATE_AREA_RATIO * bounds_diagonal(surface).powi(2);
        for (f, e) in excluded.iter_mut().enumerate() {
            if is_degenerate_face(surface, f, min_area) {
                *e = true;
            }
        }
    }
    Ok(ExtrudableSurface {
        quality: q,
        excluded,
    })
}
