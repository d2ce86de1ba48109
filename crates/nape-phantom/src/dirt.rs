//! The dirt of real data, injected deterministically (see the crate documentation for the
//! list of parts and kinds).

use nape_mesh::{Point, SurfaceMesh, Vector};

use crate::layout::{MM, SplitMix64};

/// What was injected into one part (for the documentation and the tests).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DirtReport {
    /// Vertices duplicated along a seam (the mesh is open there until welded by position).
    pub seam_vertices: usize,
    /// Small separate components added near the surface (closed or open).
    pub stray_fragments: usize,
    /// Small inward-facing closed shells added inside the part.
    pub inner_shells: usize,
    /// Extra "fin" triangles hung on existing edges (each makes one non-manifold edge).
    pub fins: usize,
    /// Exact copies of existing faces.
    pub duplicate_faces: usize,
    /// Faces with a repeated corner or three collinear corners.
    pub degenerate_faces: usize,
}

/// Which dirt goes into which part.
pub(crate) fn plan(stem: &str) -> Option<DirtPlan> {
    let p = match stem {
        "cranium" => DirtPlan {
            seam: true,
            closed_fragments: 1,
            open_fragments: 0,
            inner_shell: Some(5.0),
            fins: 0,
            duplicates: 0,
            degenerate: 0,
        },
        "c4" => DirtPlan {
            seam: false,
            closed_fragments: 0,
            open_fragments: 0,
            inner_shell: Some(2.5),
            fins: 0,
            duplicates: 0,
            degenerate: 0,
        },
        "mandible" => DirtPlan {
            seam: false,
            closed_fragments: 0,
            open_fragments: 0,
            inner_shell: None,
            fins: 0,
            duplicates: 3,
            degenerate: 4,
        },
        "sternocleidomastoid-right" => DirtPlan {
            seam: true,
            closed_fragments: 2,
            open_fragments: 2,
            inner_shell: None,
            fins: 0,
            duplicates: 0,
            degenerate: 0,
        },
        "thyrohyoid-right" => DirtPlan {
            seam: false,
            closed_fragments: 3,
            open_fragments: 0,
            inner_shell: None,
            fins: 0,
            duplicates: 0,
            degenerate: 0,
        },
        "trapezius-left" => DirtPlan {
            seam: true,
            closed_fragments: 0,
            open_fragments: 2,
            inner_shell: None,
            fins: 4,
            duplicates: 0,
            degenerate: 0,
        },
        _ => return None,
    };
    Some(p)
}

/// The dirt for one part.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DirtPlan {
    seam: bool,
    closed_fragments: usize,
    open_fragments: usize,
    /// Radius in millimetres of the inverted shell placed at the part's interior point.
    inner_shell: Option<f64>,
    fins: usize,
    duplicates: usize,
    degenerate: usize,
}

fn normals(m: &SurfaceMesh) -> Vec<Vector> {
    let mut n = vec![Vector::zeros(); m.positions.len()];
    for f in &m.faces {
        let (a, b, c) = (
            m.positions[f[0] as usize],
            m.positions[f[1] as usize],
            m.positions[f[2] as usize],
        );
        let fnrm = (b - a).cross(&(c - a));
        for &v in f.iter() {
            n[v as usize] += fnrm;
        }
    }
    for x in &mut n {
        let l = x.norm();
        if l > 0.0 {
            *x /= l;
        }
    }
    n
}

/// An icosphere (one subdivision, 80 triangles) at `c` with radius `r`, outward.
fn icosphere(c: Point, r: f64) -> (Vec<Point>, Vec<[u32; 3]>) {
    let s = SurfaceMesh::icosphere(c, r, 1, "shell");
    let tris = s.faces.iter().map(|f| [f[0], f[1], f[2]]).collect();
    (s.positions, tris)
}

fn add(m: &mut SurfaceMesh, pts: Vec<Point>, tris: &[[u32; 3]], flip: bool) {
    let off = m.positions.len() as u32;
    m.positions.extend(pts);
    for t in tris {
        let mut f = [t[0] + off, t[1] + off, t[2] + off];
        if flip {
            f.swap(1, 2);
        }
        m.push_face(&f, 0);
    }
}

/// Injects the planned dirt into `m` (a clean triangle mesh in metres). `inside` is a point
/// well inside the part, used for the inner shell.
pub(crate) fn apply(
    m: &mut SurfaceMesh,
    plan: &DirtPlan,
    inside: Point,
    rng: &mut SplitMix64,
) -> DirtReport {
    let mut rep = DirtReport::default();
    let nrm = normals(m);
    let nv = m.positions.len();
    let nf = m.faces.len();
    if nv == 0 || nf == 0 {
        return rep;
    }
    // Fins, duplicates and degenerate faces first (they refer to the clean faces).
    for _ in 0..plan.fins {
        let f = m.faces[rng.below(nf)].clone();
        let c = rng.below(3);
        let (a, b) = (f[c], f[(c + 1) % 3]);
        let mid = nalgebra::center(&m.positions[a as usize], &m.positions[b as usize]);
        let n = (nrm[a as usize] + nrm[b as usize]).normalize();
        m.positions.push(mid + n * (1.5 * MM));
        let w = (m.positions.len() - 1) as u32;
        m.push_face(&[b, a, w], 0);
        rep.fins += 1;
    }
    for _ in 0..plan.duplicates {
        let f = m.faces[rng.below(nf)].clone();
        m.push_face(&f, 0);
        rep.duplicate_faces += 1;
    }
    for k in 0..plan.degenerate {
        let f = m.faces[rng.below(nf)].clone();
        if k % 2 == 0 {
            m.push_face(&[f[0], f[0], f[1]], 0);
        } else {
            let mid = nalgebra::center(&m.positions[f[0] as usize], &m.positions[f[1] as usize]);
            m.positions.push(mid);
            let w = (m.positions.len() - 1) as u32;
            m.push_face(&[f[0], w, f[1]], 0);
        }
        rep.degenerate_faces += 1;
    }
    // Seam: split the vertices shared by faces on both sides of a plane.
    if plan.seam
        && let Some((lo, hi)) = m.bounds()
    {
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let cut = lo[axis] + ext[axis] * (0.4 + 0.2 * rng.next_f64());
        let side: Vec<bool> = m.faces[..nf]
            .iter()
            .map(|f| {
                f.iter()
                    .map(|&i| m.positions[i as usize][axis])
                    .sum::<f64>()
                    / f.len() as f64
                    > cut
            })
            .collect();
        let mut on_a = vec![false; nv];
        let mut on_b = vec![false; nv];
        for (f, &s) in m.faces[..nf].iter().zip(&side) {
            for &i in f.iter() {
                if s {
                    on_b[i as usize] = true;
                } else {
                    on_a[i as usize] = true;
                }
            }
        }
        let mut copy = vec![u32::MAX; nv];
        for v in 0..nv {
            if on_a[v] && on_b[v] {
                copy[v] = m.positions.len() as u32;
                let p = m.positions[v];
                m.positions.push(p);
                rep.seam_vertices += 1;
            }
        }
        for (f, &s) in m.faces[..nf].iter_mut().zip(&side) {
            if s {
                for i in f.iter_mut() {
                    if copy[*i as usize] != u32::MAX {
                        *i = copy[*i as usize];
                    }
                }
            }
        }
    }
    // Stray fragments just outside the surface.
    let clean: Vec<Point> = m.positions[..nv].to_vec();
    let frag_at = |rng: &mut SplitMix64| -> (Point, Vector) {
        let v = rng.below(nv);
        (clean[v], nrm[v])
    };
    for _ in 0..plan.closed_fragments {
        let (p, n) = frag_at(rng);
        let r = (0.8 + 0.8 * rng.next_f64()) * MM;
        let c = p + n * (r + (3.0 + 4.0 * rng.next_f64()) * MM);
        let (pts, tris) = icosphere(c, r);
        add(m, pts, &tris, false);
        rep.stray_fragments += 1;
    }
    for _ in 0..plan.open_fragments {
        let (p, n) = frag_at(rng);
        let c = p + n * ((3.0 + 4.0 * rng.next_f64()) * MM);
        // A small open cap: the upper half of an icosphere.
        let (pts, tris) = icosphere(c, 1.5 * MM);
        let keep: Vec<[u32; 3]> = tris
            .into_iter()
            .filter(|t| {
                t.iter()
                    .map(|&i| (pts[i as usize] - c).dot(&n))
                    .sum::<f64>()
                    > 0.0
            })
            .collect();
        add(m, pts, &keep, false);
        rep.stray_fragments += 1;
    }
    if let Some(r) = plan.inner_shell {
        let (pts, tris) = icosphere(inside, r * MM);
        add(m, pts, &tris, true);
        rep.inner_shells += 1;
    }
    m.remove_unused_vertices();
    rep
}
