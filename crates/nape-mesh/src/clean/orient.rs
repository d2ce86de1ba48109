//! Making face orientation consistent and outward.

use serde::Serialize;

use crate::mesh::SurfaceMesh;
use crate::topology::{EdgeMap, NONE};

/// What [`orient_faces`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct OrientReport {
    /// Patches of faces connected through manifold edges.
    pub patches: usize,
    /// Faces flipped to agree with their neighbours.
    pub faces_flipped: usize,
    /// Patches flipped as a whole because they enclosed a negative volume.
    pub patches_flipped_outward: usize,
    /// Manifold edges whose two faces still walk them the same way (non-orientable surface,
    /// e.g. a Möbius strip).
    pub conflicting_edges: usize,
}

/// Orients faces consistently and outward.
///
/// Faces are visited breadth-first across manifold edges (edges with two faces); a neighbour
/// that walks the shared edge in the same direction is flipped. Then every patch (faces
/// connected through manifold edges) whose signed volume is negative is flipped as a whole.
pub fn orient_faces(mesh: &mut SurfaceMesh) -> OrientReport {
    let mut report = OrientReport::default();
    let edges = EdgeMap::new(mesh);
    let mate = edges.manifold_mates();
    let n = mesh.faces.len();
    let mut flip = vec![false; n];
    let mut visited = vec![false; n];
    let mut patch = vec![NONE; n];
    let mut queue = std::collections::VecDeque::new();
    let mut patches = 0u32;
    for seed in 0..n {
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        patch[seed] = patches;
        queue.push_back(seed);
        while let Some(f) = queue.pop_front() {
            for c in 0..mesh.faces[f].len() {
                let h = edges.halfedge(f, c);
                let m = mate[h as usize];
                if m == NONE {
                    continue;
                }
                let g = edges.halfedge_face(m) as usize;
                if g == f {
                    continue;
                }
                // Same direction in the stored faces means opposite orientations.
                let same_dir = edges.halfedge_from(h) == edges.halfedge_from(m);
                let want = flip[f] ^ same_dir;
                if !visited[g] {
                    visited[g] = true;
                    flip[g] = want;
                    patch[g] = patches;
                    queue.push_back(g);
                }
            }
        }
        patches += 1;
    }
    report.patches = patches as usize;
    // Manifold edges still walked the same way by both faces once the flips are applied.
    report.conflicting_edges = (0..mate.len() as u32)
        .filter(|&h| {
            let m = mate[h as usize];
            m != NONE && h < m && {
                let (f, g) = (
                    edges.halfedge_face(h) as usize,
                    edges.halfedge_face(m) as usize,
                );
                let same_dir = edges.halfedge_from(h) == edges.halfedge_from(m);
                same_dir ^ flip[f] ^ flip[g]
            }
        })
        .count();
    for (f, face) in mesh.faces.iter_mut().enumerate() {
        if flip[f] {
            face.reverse();
            report.faces_flipped += 1;
        }
    }
    report.patches_flipped_outward = flip_inverted_patches(mesh, &patch, patches as usize);
    report
}

/// Flips every patch whose signed volume is negative; returns how many were flipped.
fn flip_inverted_patches(mesh: &mut SurfaceMesh, patch: &[u32], patches: usize) -> usize {
    let mut vol = vec![0.0f64; patches];
    let Some((lo, hi)) = mesh.bounds() else {
        return 0;
    };
    let o = nalgebra::center(&lo, &hi);
    for (t, fi) in mesh.triangles() {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize] - o);
        vol[patch[fi] as usize] += a.dot(&b.cross(&c));
    }
    let inverted: Vec<bool> = vol.iter().map(|&v| v < 0.0).collect();
    for (f, face) in mesh.faces.iter_mut().enumerate() {
        if inverted[patch[f] as usize] {
            face.reverse();
        }
    }
    inverted.iter().filter(|&&i| i).count()
}
