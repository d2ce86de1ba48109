//! Repairing non-manifold edges (more than two faces) and non-manifold vertices (more than
//! one face fan).

use serde::Serialize;

use crate::mesh::SurfaceMesh;
use crate::topology::{EdgeMap, NONE, vertex_fans};

/// What [`repair_non_manifold`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ManifoldReport {
    /// Edges with more than two faces found.
    pub non_manifold_edges: usize,
    /// Face uses of those edges that could not be paired and were cut loose there.
    pub faces_detached: usize,
    /// Faces removed because their edge stayed non-manifold after splitting.
    pub faces_removed: usize,
    /// Vertices with more than one face fan, split into one vertex per fan.
    pub vertices_split: usize,
    /// Vertices added by the splits.
    pub vertices_added: usize,
}

/// Above this many faces on one edge, no pairing is attempted: every face is cut loose.
const MAX_PAIRED_USES: usize = 64;

/// Makes the mesh 2-manifold.
///
/// At every edge with more than two faces the faces are sorted by angle around the edge and
/// paired so that each pair bounds a solid wedge with consistent orientation (one face walks
/// the edge each way); faces with an open boundary elsewhere are paired last. Unpaired
/// faces are cut loose there. Then every vertex whose faces form several fans (joined through
/// paired edges) is split into one vertex per fan, which separates the pairs. Should an edge
/// still have more than two faces, the extra faces are removed and vertices split again.
pub fn repair_non_manifold(mesh: &mut SurfaceMesh) -> ManifoldReport {
    let mut report = ManifoldReport::default();
    let edges = EdgeMap::new(mesh);
    let nm = edges.non_manifold_edges();
    report.non_manifold_edges = nm.len();
    let mut mate = edges.manifold_mates();
    for &e in &nm {
        report.faces_detached += pair_edge_uses(mesh, &edges, e, &mut mate);
    }
    split_vertices(mesh, &edges, &mate, &mut report);

    let edges = EdgeMap::new(mesh);
    let nm = edges.non_manifold_edges();
    if !nm.is_empty() {
        let mut keep = vec![true; mesh.faces.len()];
        for &e in &nm {
            let mut kept = 0;
            for &h in edges.edge_halfedges(e) {
                let f = edges.halfedge_face(h) as usize;
                if keep[f] {
                    kept += 1;
                    if kept > 2 {
                        keep[f] = false;
                    }
                }
            }
        }
        report.faces_removed = mesh.retain_faces(|i| keep[i]);
        let edges = EdgeMap::new(mesh);
        let mate = edges.manifold_mates();
        split_vertices(mesh, &edges, &mate, &mut report);
        mesh.remove_unused_vertices();
    }
    report
}

/// Splits every vertex into one vertex per fan (see [`vertex_fans`]).
fn split_vertices(
    mesh: &mut SurfaceMesh,
    edges: &EdgeMap,
    mate: &[u32],
    report: &mut ManifoldReport,
) {
    let fans = vertex_fans(mesh, edges, mate);
    let mut first_fan_seen = vec![false; mesh.positions.len()];
    let mut fan_new_vertex = vec![NONE; fans.fan_vertex.len()];
    for (fan, &v) in fans.fan_vertex.iter().enumerate() {
        if !first_fan_seen[v as usize] {
            first_fan_seen[v as usize] = true;
            fan_new_vertex[fan] = v;
        } else {
            fan_new_vertex[fan] = mesh.positions.len() as u32;
            mesh.positions.push(mesh.positions[v as usize]);
            report.vertices_added += 1;
        }
    }
    report.vertices_split += fans.fans_per_vertex.iter().filter(|&&k| k > 1).count();
    if report.vertices_added == 0 {
        return;
    }
    for (fi, f) in mesh.faces.iter_mut().enumerate() {
        for (ci, v) in f.iter_mut().enumerate() {
            let fan = fans.corner_fan[edges.halfedge(fi, ci) as usize];
            *v = fan_new_vertex[fan as usize];
        }
    }
}

/// Pairs the faces around non-manifold edge `e` into `mate`; returns how many stay unpaired.
fn pair_edge_uses(mesh: &SurfaceMesh, edges: &EdgeMap, e: usize, mate: &mut [u32]) -> usize {
    let hs = edges.edge_halfedges(e);
    if hs.len() > MAX_PAIRED_USES {
        return hs.len();
    }
    let [a, b] = edges.edge_vertices(e);
    let (pa, pb) = (mesh.positions[a as usize], mesh.positions[b as usize]);
    let axis = pb - pa;
    let len = axis.norm();
    if len.is_nan() || len <= 0.0 {
        return hs.len();
    }
    let d = axis / len;
    // An orthonormal basis (e1, e2) perpendicular to the edge.
    let helper = if d.x.abs() < 0.9 {
        crate::Vector::x()
    } else {
        crate::Vector::y()
    };
    let e1 = d.cross(&helper).normalize();
    let e2 = d.cross(&e1);
    struct Use {
        h: u32,
        angle: f64,
        forward: bool,
        open: bool,
    }
    let mut uses: Vec<Use> = hs
        .iter()
        .map(|&h| {
            let f = &mesh.faces[edges.halfedge_face(h) as usize];
            let centroid = f
                .iter()
                .map(|&v| mesh.positions[v as usize].coords)
                .sum::<crate::Vector>()
                / f.len() as f64;
            let w = centroid - pa.coords;
            let angle = w.dot(&e2).atan2(w.dot(&e1));
            let fi = edges.halfedge_face(h) as usize;
            let open = (0..f.len()).any(|c| {
                let he = edges.halfedge_edge(edges.halfedge(fi, c));
                he != NONE && edges.edge_face_count(he as usize) == 1
            });
            Use {
                h,
                angle,
                forward: edges.halfedge_from(h) == a,
                open,
            }
        })
        .collect();
    uses.sort_by(|x, y| x.angle.total_cmp(&y.angle));
    let mut paired = vec![false; uses.len()];
    // Closed faces first, then all; first solid wedges (a face walking b->a followed, in
    // increasing angle, by one walking a->b), then any opposite pair.
    for only_closed in [true, false] {
        for solid in [true, false] {
            loop {
                let live: Vec<usize> = (0..uses.len())
                    .filter(|&i| !paired[i] && (!only_closed || !uses[i].open))
                    .collect();
                if live.len() < 2 {
                    break;
                }
                let mut found = None;
                for k in 0..live.len() {
                    let (i, j) = (live[k], live[(k + 1) % live.len()]);
                    let (first, second) = if solid { (i, j) } else { (j, i) };
                    if !uses[first].forward && uses[second].forward {
                        found = Some((i, j));
                        break;
                    }
                }
                let Some((i, j)) = found else { break };
                paired[i] = true;
                paired[j] = true;
                mate[uses[i].h as usize] = uses[j].h;
                mate[uses[j].h as usize] = uses[i].h;
            }
        }
    }
    paired.iter().filter(|&&p| !p).count()
}
