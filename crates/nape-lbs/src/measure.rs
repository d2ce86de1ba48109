//! The skin measures of the LBS-versus-physics comparison.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use nape_format::{ElementKind, FeBody, Model, Pose};
use nape_spatial::ObbTree;

use crate::{LbsError, body_trees, isometry};

fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// The volume enclosed by a region of the skin: the triangles whose three vertices are in
/// the region, closed by one fan per boundary loop (boundary edges grouped into loops by
/// shared vertices) around the loop's current centroid. The signed volume of that closed
/// surface is `Σ (a × b) · c / 6` over its triangles; for a region whose triangles face
/// outwards it is positive.
#[derive(Clone, Debug)]
pub struct RegionVolume {
    triangles: Vec<[u32; 3]>,
    /// Directed boundary edges (as in their triangle) and the loop each belongs to.
    boundary: Vec<([u32; 2], usize)>,
    /// Vertices of each loop (for its centroid).
    loops: Vec<Vec<u32>>,
}

impl RegionVolume {
    /// The region of `triangles` whose vertices all satisfy `in_region`.
    pub fn new(triangles: &[[u32; 3]], in_region: impl Fn(u32) -> bool) -> Self {
        let region: Vec<[u32; 3]> = triangles
            .iter()
            .copied()
            .filter(|t| t.iter().all(|&v| in_region(v)))
            .collect();
        let mut count: HashMap<(u32, u32), (usize, [u32; 2])> = HashMap::new();
        for t in &region {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = count.entry((a.min(b), a.max(b))).or_insert((0, [a, b]));
                e.0 += 1;
            }
        }
        let mut edges: Vec<[u32; 2]> = count
            .values()
            .filter(|(n, _)| *n == 1)
            .map(|(_, e)| *e)
            .collect();
        edges.sort_unstable();
        // union-find over the boundary vertices
        let mut parent: HashMap<u32, u32> = HashMap::new();
        fn find(p: &mut HashMap<u32, u32>, x: u32) -> u32 {
            let mut r = x;
            while let Some(&q) = p.get(&r) {
                if q == r {
                    break;
                }
                r = q;
            }
            p.insert(x, r);
            r
        }
        for e in &edges {
            parent.entry(e[0]).or_insert(e[0]);
            parent.entry(e[1]).or_insert(e[1]);
            let (ra, rb) = (find(&mut parent, e[0]), find(&mut parent, e[1]));
            if ra != rb {
                parent.insert(ra.max(rb), ra.min(rb));
            }
        }
        let mut roots: Vec<u32> = Vec::new();
        let mut loop_of: HashMap<u32, usize> = HashMap::new();
        let mut verts: Vec<u32> = parent.keys().copied().collect();
        verts.sort_unstable();
        let mut loops: Vec<Vec<u32>> = Vec::new();
        for v in verts {
            let r = find(&mut parent, v);
            let l = *loop_of.entry(r).or_insert_with(|| {
                roots.push(r);
                loops.push(Vec::new());
                loops.len() - 1
            });
            loops[l].push(v);
        }
        let boundary = edges
            .iter()
            .map(|e| {
                let r = find(&mut parent, e[0]);
                (*e, loop_of[&r])
            })
            .collect();
        RegionVolume {
            triangles: region,
            boundary,
            loops,
        }
    }

    /// Triangles in the region.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Boundary loops closed by caps.
    pub fn loop_count(&self) -> usize {
        self.loops.len()
    }

    /// The enclosed volume for vertex positions `x`, m³.
    pub fn volume(&self, x: &[[f64; 3]]) -> f64 {
        let p = |i: u32| v3(&x[i as usize]);
        let mut six = 0.0;
        for t in &self.triangles {
            six += p(t[0]).cross(&p(t[1])).dot(&p(t[2]));
        }
        let centroids: Vec<Vector3<f64>> = self
            .loops
            .iter()
            .map(|l| l.iter().map(|&v| p(v)).sum::<Vector3<f64>>() / l.len().max(1) as f64)
            .collect();
        for (e, l) in &self.boundary {
            // the cap triangle runs the edge backwards
            six += p(e[1]).cross(&p(e[0])).dot(&centroids[*l]);
        }
        six / 6.0
    }
}

/// Point-in-bone tests: each rigid body's closed surface in its body frame, by the parity of
/// ray crossings along three fixed directions (majority vote).
pub struct BoneInside {
    trees: Vec<Option<(ObbTree, [Vector3<f64>; 2])>>,
}

const DIRS: [[f64; 3]; 3] = [
    [0.5773, 0.5774, 0.5773],
    [-0.6, 0.28, 0.749],
    [0.31, -0.83, -0.463],
];

impl BoneInside {
    /// The tests of every body of `model` with a surface; `include` chooses the bodies.
    pub fn new(model: &Model, include: impl Fn(usize) -> bool) -> Result<Self, LbsError> {
        let trees = body_trees(model)?;
        Ok(BoneInside {
            trees: trees
                .into_iter()
                .enumerate()
                .map(|(b, t)| {
                    let t = t.filter(|_| include(b))?;
                    let vs = &model.bodies[b].surface_vertices;
                    let mut lo = Vector3::repeat(f64::INFINITY);
                    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                    for v in vs {
                        lo = lo.inf(&v3(v));
                        hi = hi.sup(&v3(v));
                    }
                    Some((t, [lo, hi]))
                })
                .collect(),
        })
    }

    fn parity(tree: &ObbTree, q: &Point3<f64>, dir: &Vector3<f64>) -> bool {
        let mut inside = false;
        let mut origin = *q;
        for _ in 0..256 {
            match tree.cast_ray(&origin, dir, 10.0) {
                Some(hit) => {
                    inside = !inside;
                    origin = hit.point + dir * 1e-7;
                }
                None => break,
            }
        }
        inside
    }

    /// The first body (in index order) whose surface contains world point `p`, the bodies
    /// posed at `poses`.
    pub fn inside(&self, p: &[f64; 3], poses: &[Isometry3<f64>]) -> Option<usize> {
        let pw = Point3::new(p[0], p[1], p[2]);
        for (b, t) in self.trees.iter().enumerate() {
            let Some((tree, [lo, hi])) = t else { continue };
            let q = poses[b].inverse_transform_point(&pw);
            if (0..3).any(|k| q[k] < lo[k] || q[k] > hi[k]) {
                continue;
            }
            let votes = DIRS
                .iter()
                .filter(|d| Self::parity(tree, &q, &Vector3::new(d[0], d[1], d[2])))
                .count();
            if votes >= 2 {
                return Some(b);
            }
        }
        None
    }
}

/// Body poses as isometries.
pub fn poses(p: &[Pose]) -> Vec<Isometry3<f64>> {
    p.iter().map(isometry).collect()
}

/// Point-in-element tests on the current FE node positions: elements split into tets (wedge
/// 3, hex 6 around the 0–6 diagonal), bucketed in a uniform grid of their bounding boxes.
pub struct ElementGrid {
    tets: Vec<([Vector3<f64>; 4], u32)>,
    cell: f64,
    grid: HashMap<(i64, i64, i64), Vec<u32>>,
    /// Tets whose box spans more than 512 cells.
    large: Vec<u32>,
}

const WEDGE_TETS: [[usize; 4]; 3] = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]];
const HEX_TETS: [[usize; 4]; 6] = [
    [0, 1, 2, 6],
    [0, 2, 3, 6],
    [0, 3, 7, 6],
    [0, 7, 4, 6],
    [0, 4, 5, 6],
    [0, 5, 1, 6],
];

impl ElementGrid {
    /// The grid of FE bodies `bodies` with node positions `nodes[f]` (m), cell size `cell`.
    pub fn new(bodies: &[FeBody], nodes: &[&[[f64; 3]]], cell: f64) -> Self {
        let mut tets = Vec::new();
        for (f, body) in bodies.iter().enumerate() {
            let x = nodes[f];
            let mut at = 0;
            for kind in &body.element_kinds {
                let n = kind.nodes();
                let c = &body.connectivity[at..at + n];
                at += n;
                let split: &[[usize; 4]] = match kind {
                    ElementKind::Tet4 => &[[0, 1, 2, 3]],
                    ElementKind::Wedge6 => &WEDGE_TETS,
                    ElementKind::Hex8 => &HEX_TETS,
                };
                for t in split {
                    let Some(p) = t
                        .iter()
                        .map(|&i| x.get(c[i] as usize).map(v3))
                        .collect::<Option<Vec<_>>>()
                    else {
                        continue;
                    };
                    tets.push(([p[0], p[1], p[2], p[3]], f as u32));
                }
            }
        }
        let mut grid: HashMap<(i64, i64, i64), Vec<u32>> = HashMap::new();
        let mut large = Vec::new();
        let key = |x: f64| (x / cell).floor() as i64;
        for (i, (p, _)) in tets.iter().enumerate() {
            let lo = p
                .iter()
                .fold(Vector3::repeat(f64::INFINITY), |a, b| a.inf(b));
            let hi = p
                .iter()
                .fold(Vector3::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
            let span = |a: f64, b: f64| (key(b) - key(a) + 1).max(1);
            if !(lo.iter().chain(hi.iter()).all(|x| x.is_finite())) {
                continue;
            }
            if span(lo.x, hi.x) * span(lo.y, hi.y) * span(lo.z, hi.z) > 512 {
                // a huge (distorted) element: checked for every query instead
                large.push(i as u32);
                continue;
            }
            for ix in key(lo.x)..=key(hi.x) {
                for iy in key(lo.y)..=key(hi.y) {
                    for iz in key(lo.z)..=key(hi.z) {
                        grid.entry((ix, iy, iz)).or_default().push(i as u32);
                    }
                }
            }
        }
        ElementGrid {
            tets,
            cell,
            grid,
            large,
        }
    }

    /// The FE body of an element containing `p` (barycentric coordinates ≥ −1e-9), if any.
    pub fn inside(&self, p: &[f64; 3]) -> Option<usize> {
        let q = v3(p);
        let k = |x: f64| (x / self.cell).floor() as i64;
        let list = self.grid.get(&(k(q.x), k(q.y), k(q.z)));
        for &i in list.into_iter().flatten().chain(&self.large) {
            let (t, f) = &self.tets[i as usize];
            let m = Matrix3::from_columns(&[t[1] - t[0], t[2] - t[0], t[3] - t[0]]);
            let Some(inv) = m.try_inverse() else { continue };
            let b = inv * (q - t[0]);
            if b.x >= -1e-9 && b.y >= -1e-9 && b.z >= -1e-9 && b.x + b.y + b.z <= 1.0 + 1e-9 {
                return Some(*f as usize);
            }
        }
        None
    }
}

/// Count, mean, min and max of a list of values.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl Stats {
    /// The statistics of `values` (zeros when empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Stats {
        let (mut n, mut sum, mut lo, mut hi) = (0usize, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        for v in values {
            n += 1;
            sum += v;
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if n == 0 {
            return Stats::default();
        }
        Stats {
            count: n,
            mean: sum / n as f64,
            min: lo,
            max: hi,
        }
    }
}
