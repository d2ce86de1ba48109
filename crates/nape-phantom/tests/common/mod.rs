//! Shared fixtures and geometric helpers for the phantom tests.

#![allow(dead_code)]

use std::collections::HashMap;
use std::sync::OnceLock;

use nape_mesh::{Point, SurfaceMesh};
use nape_phantom::{Phantom, PhantomOptions, generate};
use parry3d_f64::math::Vector;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

fn make(resolution: u32, seed: u64, dirty: bool) -> Phantom {
    match generate(&PhantomOptions {
        resolution,
        seed,
        dirty,
    }) {
        Ok(p) => p,
        Err(e) => panic!("generation failed: {e}"),
    }
}

/// The canonical phantom at resolution 1.
pub fn canonical() -> &'static Phantom {
    static P: OnceLock<Phantom> = OnceLock::new();
    P.get_or_init(|| make(1, 0, false))
}

/// A varied phantom (seed 11) at resolution 1.
pub fn varied() -> &'static Phantom {
    static P: OnceLock<Phantom> = OnceLock::new();
    P.get_or_init(|| make(1, 11, false))
}

/// The default phantom (resolution 2, seed 0).
pub fn default_res() -> &'static Phantom {
    static P: OnceLock<Phantom> = OnceLock::new();
    P.get_or_init(|| make(2, 0, false))
}

/// The dirty canonical phantom at resolution 1.
pub fn dirty() -> &'static Phantom {
    static P: OnceLock<Phantom> = OnceLock::new();
    P.get_or_init(|| make(1, 0, true))
}

/// Every phantom the geometric invariants are checked on.
pub fn clean_phantoms() -> [(&'static str, &'static Phantom); 3] {
    [
        ("canonical r1", canonical()),
        ("seed 11 r1", varied()),
        ("default r2", default_res()),
    ]
}

/// A point-in-mesh and distance oracle over a closed, outward-oriented triangle mesh.
pub struct Solid {
    mesh: TriMesh,
    pub lo: Point,
    pub hi: Point,
}

impl Solid {
    pub fn new(m: &SurfaceMesh) -> Solid {
        let verts: Vec<Vector> = m
            .positions
            .iter()
            .map(|p| Vector::new(p.x, p.y, p.z))
            .collect();
        let idx: Vec<[u32; 3]> = m.triangles().map(|(t, _)| t).collect();
        let mesh = match TriMesh::with_flags(verts, idx, TriMeshFlags::ORIENTED) {
            Ok(t) => t,
            Err(e) => panic!("parry rejected the mesh: {e:?}"),
        };
        let (lo, hi) = m.bounds().unwrap_or((Point::origin(), Point::origin()));
        Solid { mesh, lo, hi }
    }

    /// Whether `p` is inside, and its distance to the surface.
    pub fn query(&self, p: &Point) -> (bool, f64) {
        let q = Vector::new(p.x, p.y, p.z);
        let proj = self.mesh.project_local_point(q, false);
        (proj.is_inside, (proj.point - q).length())
    }

    /// Whether `p` lies within the bounds grown by `margin`.
    pub fn near(&self, p: &Point, margin: f64) -> bool {
        (0..3).all(|i| p[i] >= self.lo[i] - margin && p[i] <= self.hi[i] + margin)
    }
}

/// Lengths of the closed loops where the plane `z = z0` cuts a closed triangle mesh.
pub fn plane_loops(m: &SurfaceMesh, z0: f64) -> Vec<f64> {
    let key = |a: u32, b: u32| (a.min(b), a.max(b));
    let point = |a: u32, b: u32| {
        let (p, q) = (m.positions[a as usize], m.positions[b as usize]);
        let t = (z0 - p.z) / (q.z - p.z);
        p + (q - p) * t
    };
    // Segments between the crossing edges of each triangle.
    let mut next: HashMap<(u32, u32), Vec<(u32, u32)>> = HashMap::new();
    for (t, _) in m.triangles() {
        let above = t.map(|i| m.positions[i as usize].z > z0);
        let mut crossing = Vec::new();
        for c in 0..3 {
            let (a, b) = (t[c], t[(c + 1) % 3]);
            if above[c] != above[(c + 1) % 3] {
                crossing.push(key(a, b));
            }
        }
        if crossing.len() == 2 {
            next.entry(crossing[0]).or_default().push(crossing[1]);
            next.entry(crossing[1]).or_default().push(crossing[0]);
        }
    }
    let mut seen: HashMap<(u32, u32), bool> = HashMap::new();
    let mut loops = Vec::new();
    let mut keys: Vec<(u32, u32)> = next.keys().copied().collect();
    keys.sort_unstable();
    for start in keys {
        if seen.contains_key(&start) {
            continue;
        }
        let mut len = 0.0;
        let mut prev = start;
        let mut cur = start;
        seen.insert(start, true);
        loop {
            let nbs = &next[&cur];
            let Some(&nxt) = nbs.iter().find(|&&n| n != prev || nbs.len() == 1) else {
                break;
            };
            len += (point(nxt.0, nxt.1) - point(cur.0, cur.1)).norm();
            if nxt == start {
                break;
            }
            if seen.insert(nxt, true).is_some() {
                break;
            }
            prev = cur;
            cur = nxt;
        }
        loops.push(len);
    }
    loops
}

/// Welds vertices with bit-identical positions.
pub fn weld_exact(m: &SurfaceMesh) -> SurfaceMesh {
    let mut map: HashMap<[u64; 3], u32> = HashMap::new();
    let mut out = SurfaceMesh {
        groups: m.groups.clone(),
        ..SurfaceMesh::default()
    };
    let mut remap = Vec::with_capacity(m.positions.len());
    for p in &m.positions {
        let k = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let id = *map.entry(k).or_insert_with(|| {
            out.positions.push(*p);
            (out.positions.len() - 1) as u32
        });
        remap.push(id);
    }
    for (f, &g) in m.faces.iter().zip(&m.face_groups) {
        let c: Vec<u32> = f.iter().map(|&i| remap[i as usize]).collect();
        out.push_face(&c, g);
    }
    out
}
