//! Turning a signed distance function into a closed, 2-manifold, outward-oriented triangle
//! mesh.
//!
//! 1. Marching tetrahedra on a body-centred cubic lattice of spacing `h` (every tetrahedron
//!    has two cube centres and two corners). A piecewise-linear zero set on a conforming
//!    tetrahedralization with no lattice value exactly zero is always a closed 2-manifold
//!    without self-intersections, and the orientation comes from a case table, never from
//!    geometry, so it is consistent even for tiny triangles.
//! 2. Blocks of the lattice whose centre is farther from the surface than their radius
//!    (with a Lipschitz safety factor) are skipped, so only a narrow band is evaluated.
//! 3. Remeshing: short edges are collapsed (only when the link condition holds and no
//!    triangle flips), edges are flipped to even out vertex valences, and vertices are
//!    relaxed tangentially and projected back onto the zero set.

use std::collections::HashMap;

use rayon::prelude::*;
use smallvec::SmallVec;

use crate::layout::SplitMix64;
use crate::sdf::{Aabb, P3, Sdf, V3};

/// A triangle mesh under construction.
#[derive(Clone, Debug, Default)]
pub(crate) struct TriMesh {
    pub positions: Vec<P3>,
    pub triangles: Vec<[u32; 3]>,
}

/// Knobs of [`polygonize`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct PolygonizeOptions {
    /// Lattice spacing in metres.
    pub h: f64,
    /// Target edge length of the output in metres (at least `h`).
    pub edge: f64,
}

const BLOCK: usize = 8;
/// Safety factor on the Lipschitz constant of the distance functions when skipping blocks.
const LIPSCHITZ: f64 = 2.0;

/// Polygonizes the zero set of `sdf` inside `bounds`.
pub(crate) fn polygonize(sdf: &Sdf, bounds: &Aabb, opts: &PolygonizeOptions) -> TriMesh {
    let mut mesh = marching_tetrahedra(sdf, bounds, opts.h);
    improve(&mut mesh, sdf, opts.h, opts.edge.max(opts.h));
    perturb(&mut mesh, PERTURBATION * opts.h);
    mesh
}

/// Size of the final normal perturbation relative to the lattice spacing.
const PERTURBATION: f64 = 1e-5;

/// Moves every vertex along its normal by a deterministic pseudo-random amount of at most
/// `delta`, with either sign.
///
/// Flat primitives (plates, the cut of a half-space) project their vertices onto one plane
/// up to rounding, and four vertices coplanar to within about 1e-12 make floating-point
/// triangle-intersection tests answer at random. A perturbation of a few nanometres puts
/// such vertices clearly (about 1e-5 of an edge) off each other's planes and changes nothing
/// else.
fn perturb(mesh: &mut TriMesh, delta: f64) {
    let normals = vertex_normals(&mesh.positions, &mesh.triangles);
    let mut rng = SplitMix64::new(0x5EED_F1A7);
    for (p, n) in mesh.positions.iter_mut().zip(&normals) {
        let x = 2.0 * rng.next_f64() - 1.0;
        // Magnitude between delta/2 and delta.
        let s = x.signum() * (0.5 + 0.5 * x.abs());
        *p += n * (s * delta);
    }
}

/// A lattice point id: corners are even, cube centres odd.
fn corner_id(i: usize, j: usize, k: usize, n: [usize; 3]) -> u64 {
    ((((i * (n[1] + 1)) + j) * (n[2] + 1) + k) as u64) << 1
}

fn centre_id(i: usize, j: usize, k: usize, n: [usize; 3]) -> u64 {
    (((((i * (n[1] + 1)) + j) * (n[2] + 1) + k) as u64) << 1) | 1
}

struct Lattice {
    origin: P3,
    h: f64,
    /// Number of cubes per axis.
    n: [usize; 3],
}

impl Lattice {
    fn corner(&self, i: usize, j: usize, k: usize) -> P3 {
        self.origin + V3::new(i as f64, j as f64, k as f64) * self.h
    }
    fn centre(&self, i: usize, j: usize, k: usize) -> P3 {
        self.origin + V3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * self.h
    }
}

/// One block's output: triangles as triples of lattice edges, and the edge points.
struct BlockOut {
    triangles: Vec<[(u64, u64); 3]>,
    points: Vec<((u64, u64), P3)>,
}

fn marching_tetrahedra(sdf: &Sdf, bounds: &Aabb, h: f64) -> TriMesh {
    let pad = 2.0 * h;
    let lo = P3::new(
        ((bounds.min.x - pad) / h).floor() * h,
        ((bounds.min.y - pad) / h).floor() * h,
        ((bounds.min.z - pad) / h).floor() * h,
    );
    let size = bounds.max - lo + V3::repeat(pad);
    let n = [
        ((size.x / h).ceil() as usize).max(2),
        ((size.y / h).ceil() as usize).max(2),
        ((size.z / h).ceil() as usize).max(2),
    ];
    let lat = Lattice { origin: lo, h, n };
    let nb = [
        n[0].div_ceil(BLOCK),
        n[1].div_ceil(BLOCK),
        n[2].div_ceil(BLOCK),
    ];
    let blocks: Vec<[usize; 3]> = (0..nb[0])
        .flat_map(|a| (0..nb[1]).flat_map(move |b| (0..nb[2]).map(move |c| [a, b, c])))
        .collect();
    let outs: Vec<BlockOut> = blocks
        .par_iter()
        .map(|b| march_block(sdf, &lat, *b))
        .collect();

    let mut map: HashMap<(u64, u64), u32> = HashMap::new();
    let mut points: HashMap<(u64, u64), P3> = HashMap::new();
    let mut mesh = TriMesh::default();
    for out in &outs {
        for (key, p) in &out.points {
            points.entry(*key).or_insert(*p);
        }
    }
    for out in &outs {
        for tri in &out.triangles {
            let mut t = [0u32; 3];
            for (c, key) in tri.iter().enumerate() {
                let next = mesh.positions.len() as u32;
                let id = *map.entry(*key).or_insert(next);
                if id == next {
                    mesh.positions.push(points[key]);
                }
                t[c] = id;
            }
            mesh.triangles.push(t);
        }
    }
    mesh
}

/// Lazily evaluated lattice values of one block.
struct BlockValues<'a> {
    sdf: &'a Sdf,
    lat: &'a Lattice,
    o: [usize; 3],
    dim: [usize; 3],
    fc: Vec<f64>,
    fm: Vec<f64>,
}

impl BlockValues<'_> {
    fn idx(&self, l: [usize; 3]) -> usize {
        (l[0] * self.dim[1] + l[1]) * self.dim[2] + l[2]
    }
    fn corner(&mut self, l: [usize; 3]) -> Vert {
        let (gi, gj, gk) = (self.o[0] + l[0], self.o[1] + l[1], self.o[2] + l[2]);
        let p = self.lat.corner(gi, gj, gk);
        let i = self.idx(l);
        if self.fc[i].is_nan() {
            self.fc[i] = self.sdf.eval(&p);
        }
        Vert {
            id: corner_id(gi, gj, gk, self.lat.n),
            p,
            f: self.fc[i],
        }
    }
    fn centre(&mut self, l: [usize; 3]) -> Vert {
        let (gi, gj, gk) = (self.o[0] + l[0], self.o[1] + l[1], self.o[2] + l[2]);
        let p = self.lat.centre(gi, gj, gk);
        let i = self.idx(l);
        if self.fm[i].is_nan() {
            self.fm[i] = self.sdf.eval(&p);
        }
        Vert {
            id: centre_id(gi, gj, gk, self.lat.n),
            p,
            f: self.fm[i],
        }
    }
}

fn march_block(sdf: &Sdf, lat: &Lattice, b: [usize; 3]) -> BlockOut {
    let mut out = BlockOut {
        triangles: Vec::new(),
        points: Vec::new(),
    };
    let n = lat.n;
    let o = [b[0] * BLOCK, b[1] * BLOCK, b[2] * BLOCK];
    let nb = [
        BLOCK.min(n[0] - o[0]),
        BLOCK.min(n[1] - o[1]),
        BLOCK.min(n[2] - o[2]),
    ];
    // Skip blocks certainly free of the surface.
    let c = lat.origin
        + V3::new(
            o[0] as f64 + nb[0] as f64 * 0.5,
            o[1] as f64 + nb[1] as f64 * 0.5,
            o[2] as f64 + nb[2] as f64 * 0.5,
        ) * lat.h;
    let radius = 0.5
        * lat.h
        * (((nb[0] + 1).pow(2) + (nb[1] + 1).pow(2) + (nb[2] + 1).pow(2)) as f64).sqrt();
    if sdf.eval(&c).abs() > LIPSCHITZ * radius + lat.h {
        return out;
    }
    let dim = [nb[0] + 1, nb[1] + 1, nb[2] + 1];
    let total = dim[0] * dim[1] * dim[2];
    let mut vals = BlockValues {
        sdf,
        lat,
        o,
        dim,
        fc: vec![f64::NAN; total],
        fm: vec![f64::NAN; total],
    };
    for i in 0..nb[0] {
        for j in 0..nb[1] {
            for k in 0..nb[2] {
                let a = [i, j, k];
                let ca = vals.centre(a);
                // Every vertex of the three octahedra below lies within h of this centre.
                if ca.f.abs() > LIPSCHITZ * lat.h {
                    continue;
                }
                for d in 0..3 {
                    let mut bq = a;
                    bq[d] += 1;
                    if o[d] + bq[d] >= n[d] {
                        continue;
                    }
                    let cb = vals.centre(bq);
                    let (e1, e2) = ((d + 1) % 3, (d + 2) % 3);
                    let mut face = [[0usize; 3]; 4];
                    for (q, (s1, s2)) in [(0, 0), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                        let mut f = a;
                        f[d] = bq[d];
                        f[e1] += s1;
                        f[e2] += s2;
                        face[q] = f;
                    }
                    let fv = face.map(|f| vals.corner(f));
                    for q in 0..4 {
                        march_tet([ca, cb, fv[q], fv[(q + 1) % 4]], &mut out);
                    }
                }
            }
        }
    }
    out
}

#[derive(Clone, Copy)]
struct Vert {
    id: u64,
    p: P3,
    f: f64,
}

fn edge_point(a: &Vert, b: &Vert, out: &mut BlockOut) -> (u64, u64) {
    // `a` inside (f < 0), `b` outside (f >= 0).
    let key = if a.id < b.id {
        (a.id, b.id)
    } else {
        (b.id, a.id)
    };
    let t = (a.f / (a.f - b.f)).clamp(0.02, 0.98);
    out.points.push((key, a.p + (b.p - a.p) * t));
    key
}

fn march_tet(mut v: [Vert; 4], out: &mut BlockOut) {
    let inside = |x: &Vert| x.f < 0.0;
    let mask = (0..4).fold(0u8, |m, i| m | (u8::from(inside(&v[i])) << i));
    if mask == 0 || mask == 15 {
        return;
    }
    // Positive orientation: (v1 - v0) . ((v2 - v0) x (v3 - v0)) > 0.
    let det = (v[1].p - v[0].p).dot(&(v[2].p - v[0].p).cross(&(v[3].p - v[0].p)));
    if det < 0.0 {
        v.swap(2, 3);
    }
    let mask = (0..4).fold(0u8, |m, i| m | (u8::from(inside(&v[i])) << i));
    let count = mask.count_ones();
    match count {
        1 | 3 => {
            // The lone vertex first, by an even permutation.
            let lone = if count == 1 { mask } else { !mask & 15 };
            let perm = match lone {
                1 => [0, 1, 2, 3],
                2 => [1, 0, 3, 2],
                4 => [2, 3, 0, 1],
                _ => [3, 2, 1, 0],
            };
            let [a, b, c, d] = perm.map(|i| v[i]);
            if count == 1 {
                let t = [
                    edge_point(&a, &b, out),
                    edge_point(&a, &c, out),
                    edge_point(&a, &d, out),
                ];
                out.triangles.push(t);
            } else {
                let t = [
                    edge_point(&b, &a, out),
                    edge_point(&d, &a, out),
                    edge_point(&c, &a, out),
                ];
                out.triangles.push(t);
            }
        }
        _ => {
            // Inside pair first, by an even permutation.
            let perm = match mask {
                0b0011 => [0, 1, 2, 3],
                0b1100 => [2, 3, 0, 1],
                0b0101 => [0, 2, 3, 1],
                0b1010 => [1, 3, 2, 0],
                0b1001 => [0, 3, 1, 2],
                _ => [1, 2, 0, 3], // 0b0110
            };
            let [a, b, c, d] = perm.map(|i| v[i]);
            let pac = a.p + (c.p - a.p) * (a.f / (a.f - c.f)).clamp(0.02, 0.98);
            let pbd = b.p + (d.p - b.p) * (b.f / (b.f - d.f)).clamp(0.02, 0.98);
            let pad = a.p + (d.p - a.p) * (a.f / (a.f - d.f)).clamp(0.02, 0.98);
            let pbc = b.p + (c.p - b.p) * (b.f / (b.f - c.f)).clamp(0.02, 0.98);
            let ac = edge_point(&a, &c, out);
            let ad = edge_point(&a, &d, out);
            let bd = edge_point(&b, &d, out);
            let bc = edge_point(&b, &c, out);
            // Quad ac, ad, bd, bc: split along the shorter diagonal.
            if (pac - pbd).norm_squared() <= (pad - pbc).norm_squared() {
                out.triangles.push([ac, ad, bd]);
                out.triangles.push([ac, bd, bc]);
            } else {
                out.triangles.push([ac, ad, bc]);
                out.triangles.push([ad, bd, bc]);
            }
        }
    }
}

/// Mutable triangle mesh with vertex-face incidences, for collapses and flips.
struct Editable {
    pos: Vec<P3>,
    tris: Vec<[u32; 3]>,
    alive: Vec<bool>,
    vf: Vec<Vec<u32>>,
}

impl Editable {
    fn new(m: &TriMesh) -> Self {
        let mut vf = vec![Vec::new(); m.positions.len()];
        for (f, t) in m.triangles.iter().enumerate() {
            for &v in t {
                vf[v as usize].push(f as u32);
            }
        }
        Editable {
            pos: m.positions.clone(),
            tris: m.triangles.clone(),
            alive: vec![true; m.triangles.len()],
            vf,
        }
    }

    fn faces_of(&self, v: u32) -> impl Iterator<Item = u32> + '_ {
        self.vf[v as usize]
            .iter()
            .copied()
            .filter(|&f| self.alive[f as usize])
    }

    fn neighbours(&self, v: u32) -> SmallVec<[u32; 24]> {
        let mut n: SmallVec<[u32; 24]> = SmallVec::new();
        for f in self.faces_of(v) {
            for w in self.tris[f as usize] {
                if w != v && !n.contains(&w) {
                    n.push(w);
                }
            }
        }
        n.sort_unstable();
        n
    }

    /// Drops dead faces from the incidence lists.
    fn compact(&mut self) {
        for l in &mut self.vf {
            l.retain(|&f| self.alive[f as usize]);
        }
    }

    fn has_edge(&self, a: u32, b: u32) -> bool {
        self.faces_of(a).any(|f| self.tris[f as usize].contains(&b))
    }

    fn normal(&self, t: [u32; 3]) -> V3 {
        let [a, b, c] = t.map(|i| self.pos[i as usize]);
        (b - a).cross(&(c - a))
    }

    /// Faces containing both `a` and `b`.
    fn edge_faces(&self, a: u32, b: u32) -> SmallVec<[u32; 4]> {
        self.faces_of(a)
            .filter(|&f| self.tris[f as usize].contains(&b))
            .collect()
    }

    /// Collapses `a` into `b` at position `p` if that keeps the mesh a valid manifold with no
    /// flipped triangle.
    fn try_collapse(&mut self, a: u32, b: u32, p: P3, max_edge: f64) -> bool {
        let shared = self.edge_faces(a, b);
        if shared.len() != 2 {
            return false;
        }
        let opposite: SmallVec<[u32; 2]> = shared
            .iter()
            .map(|&f| {
                self.tris[f as usize]
                    .into_iter()
                    .find(|&w| w != a && w != b)
                    .unwrap_or(a)
            })
            .collect();
        let na = self.neighbours(a);
        let nb = self.neighbours(b);
        let common: SmallVec<[u32; 4]> = na
            .iter()
            .copied()
            .filter(|w| nb.binary_search(w).is_ok())
            .collect();
        if common.len() != 2 || !opposite.iter().all(|o| common.contains(o)) {
            return false;
        }
        // Keep closed meshes from collapsing below a tetrahedron.
        if na.len() <= 3 || nb.len() <= 3 {
            return false;
        }
        for &o in &opposite {
            if self.neighbours(o).len() <= 3 {
                return false;
            }
        }
        // No flips, no long edges, no needles.
        for v in [a, b] {
            let fs: SmallVec<[u32; 24]> = self.faces_of(v).collect();
            for f in fs {
                if shared.contains(&f) {
                    continue;
                }
                let t = self.tris[f as usize];
                let before = self.normal(t);
                let old = [self.pos[a as usize], self.pos[b as usize]];
                self.pos[a as usize] = p;
                self.pos[b as usize] = p;
                let after = self.normal(t);
                let [x, y, z] = t.map(|i| self.pos[i as usize]);
                self.pos[a as usize] = old[0];
                self.pos[b as usize] = old[1];
                let la = (y - x).norm().max((z - y).norm()).max((x - z).norm());
                if la > max_edge {
                    return false;
                }
                let bn = before.norm();
                let an = after.norm();
                if an < 1e-30 || bn < 1e-30 {
                    continue;
                }
                if before.dot(&after) < 0.5 * bn * an {
                    return false;
                }
            }
        }
        for &f in &shared {
            self.alive[f as usize] = false;
        }
        let moved: SmallVec<[u32; 24]> = self.faces_of(a).collect();
        for f in moved {
            for c in self.tris[f as usize].iter_mut() {
                if *c == a {
                    *c = b;
                }
            }
            self.vf[b as usize].push(f);
        }
        self.vf[a as usize].clear();
        self.pos[b as usize] = p;
        true
    }

    /// Flips edge `a b` if that evens out valences, keeps the surface nearly unchanged and
    /// does not create a duplicate edge.
    fn try_flip(&mut self, a: u32, b: u32, valence: &mut [i32]) -> bool {
        let shared = self.edge_faces(a, b);
        if shared.len() != 2 {
            return false;
        }
        let (f0, f1) = (shared[0] as usize, shared[1] as usize);
        // Orient: f0 = (a, b, c), f1 = (b, a, d).
        let t0 = self.tris[f0];
        let rot = |t: [u32; 3], first: u32| {
            let i = t.iter().position(|&x| x == first).unwrap_or(0);
            [t[i], t[(i + 1) % 3], t[(i + 2) % 3]]
        };
        let r0 = rot(t0, a);
        let (f0, f1) = if r0[1] == b { (f0, f1) } else { (f1, f0) };
        let r0 = rot(self.tris[f0], a);
        let r1 = rot(self.tris[f1], b);
        if r0[1] != b || r1[1] != a {
            return false;
        }
        let c = r0[2];
        let d = r1[2];
        if c == d || self.has_edge(c, d) {
            return false;
        }
        let va = |v: u32| valence[v as usize];
        let dev = |x: i32| (x - 6).pow(2);
        let before = dev(va(a)) + dev(va(b)) + dev(va(c)) + dev(va(d));
        let after = dev(va(a) - 1) + dev(va(b) - 1) + dev(va(c) + 1) + dev(va(d) + 1);
        if after >= before || va(a) <= 3 || va(b) <= 3 {
            return false;
        }
        let n0 = self.normal([a, b, c]);
        let n1 = self.normal([b, a, d]);
        let m0 = self.normal([c, d, b]);
        let m1 = self.normal([d, c, a]);
        let ok = |x: V3, y: V3| {
            let (nx, ny) = (x.norm(), y.norm());
            nx > 1e-30 && ny > 1e-30 && x.dot(&y) > 0.9 * nx * ny
        };
        // Nearly flat, and the new triangles agree with the old ones.
        if !ok(n0, n1) || !ok(m0, n0) || !ok(m1, n0) || !ok(m0, n1) || !ok(m1, n1) {
            return false;
        }
        self.tris[f0] = [c, d, b];
        self.tris[f1] = [d, c, a];
        // f0 lost a, gained d; f1 lost b, gained c.
        self.vf[d as usize].push(f0 as u32);
        self.vf[c as usize].push(f1 as u32);
        self.vf[a as usize].retain(|&f| f as usize != f0);
        self.vf[b as usize].retain(|&f| f as usize != f1);
        valence[a as usize] -= 1;
        valence[b as usize] -= 1;
        valence[c as usize] += 1;
        valence[d as usize] += 1;
        true
    }

    fn edges(&self) -> Vec<(u32, u32)> {
        let mut e: Vec<(u32, u32)> = Vec::new();
        for (f, t) in self.tris.iter().enumerate() {
            if !self.alive[f] {
                continue;
            }
            for c in 0..3 {
                let (x, y) = (t[c], t[(c + 1) % 3]);
                if x < y {
                    e.push((x, y));
                }
            }
        }
        e.sort_unstable();
        e
    }

    /// Moves `v` to `p` unless that turns one of its faces over (normal rotating by more
    /// than 60 degrees); returns whether it moved.
    fn move_checked(&mut self, v: u32, p: P3) -> bool {
        let old = self.pos[v as usize];
        let fs: SmallVec<[u32; 24]> = self.faces_of(v).collect();
        let before: SmallVec<[V3; 24]> = fs
            .iter()
            .map(|&f| self.normal(self.tris[f as usize]))
            .collect();
        self.pos[v as usize] = p;
        for (&f, n0) in fs.iter().zip(&before) {
            let n1 = self.normal(self.tris[f as usize]);
            if n0.dot(&n1) <= 0.5 * n0.norm() * n1.norm() {
                self.pos[v as usize] = old;
                return false;
            }
        }
        true
    }

    /// One step of tangential Laplacian smoothing over the live faces (no projection).
    fn smooth(&mut self) {
        let n = self.pos.len();
        let mut nrm = vec![V3::zeros(); n];
        let mut sum = vec![V3::zeros(); n];
        let mut cnt = vec![0u32; n];
        for (f, t) in self.tris.iter().enumerate() {
            if !self.alive[f] {
                continue;
            }
            let fnrm = self.normal(*t);
            for c in 0..3 {
                let (a, b) = (t[c] as usize, t[(c + 1) % 3] as usize);
                nrm[a] += fnrm;
                // Each undirected edge is seen once from each of its two faces.
                sum[a] += self.pos[b].coords;
                sum[b] += self.pos[a].coords;
                cnt[a] += 1;
                cnt[b] += 1;
            }
        }
        for v in 0..n {
            if cnt[v] == 0 {
                continue;
            }
            let l = nrm[v].norm();
            if l <= 0.0 {
                continue;
            }
            let nv = nrm[v] / l;
            let d = sum[v] / f64::from(cnt[v]) - self.pos[v].coords;
            self.pos[v] += (d - nv * d.dot(&nv)) * 0.5;
        }
    }

    fn finish(self) -> TriMesh {
        let mut map = vec![u32::MAX; self.pos.len()];
        let mut out = TriMesh::default();
        for (f, t) in self.tris.iter().enumerate() {
            if !self.alive[f] {
                continue;
            }
            let mut nt = [0u32; 3];
            for (c, &v) in t.iter().enumerate() {
                if map[v as usize] == u32::MAX {
                    map[v as usize] = out.positions.len() as u32;
                    out.positions.push(self.pos[v as usize]);
                }
                nt[c] = map[v as usize];
            }
            out.triangles.push(nt);
        }
        out
    }
}

/// Collapses short edges toward the target length, flips edges toward valence 6 and
/// smooths tangentially; finally relaxes every vertex onto the zero set.
fn improve(mesh: &mut TriMesh, sdf: &Sdf, h: f64, target: f64) {
    let mut ed = Editable::new(mesh);
    for _pass in 0..10 {
        let mut cand: Vec<(f64, u32, u32)> = ed
            .edges()
            .into_iter()
            .map(|(a, b)| ((ed.pos[a as usize] - ed.pos[b as usize]).norm(), a, b))
            .filter(|e| e.0 < 0.75 * target)
            .collect();
        cand.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut gone = vec![false; ed.pos.len()];
        let mut merged: Vec<u32> = Vec::new();
        let mut collapsed = 0usize;
        for (_, a, b) in cand {
            if gone[a as usize] || gone[b as usize] {
                continue;
            }
            let (pa, pb) = (ed.pos[a as usize], ed.pos[b as usize]);
            if (pa - pb).norm() >= 0.75 * target {
                continue;
            }
            if ed.try_collapse(a, b, nalgebra::center(&pa, &pb), 1.33 * target) {
                gone[a as usize] = true;
                merged.push(b);
                collapsed += 1;
            }
        }
        // Merged vertices sit on chords: put them back on the surface.
        merged.sort_unstable();
        merged.dedup();
        let moved: Vec<P3> = merged
            .par_iter()
            .map(|&v| newton(sdf, &ed.pos[v as usize], h))
            .collect();
        for (&v, p) in merged.iter().zip(moved) {
            ed.move_checked(v, p);
        }
        merged.clear();
        ed.compact();
        flip_pass(&mut ed);
        ed.smooth();
        if collapsed * 100 < ed.alive.iter().filter(|&&a| a).count() {
            break;
        }
    }
    flip_pass(&mut ed);
    *mesh = ed.finish();
    let adj = adjacency(mesh);
    for _ in 0..3 {
        let before = mesh.positions.clone();
        smooth(mesh, &adj, Some(sdf), h);
        // A vertex whose move turns one of its triangles over goes back.
        for t in &mesh.triangles {
            let old = t.map(|i| before[i as usize]);
            let new = t.map(|i| mesh.positions[i as usize]);
            let n0 = (old[1] - old[0]).cross(&(old[2] - old[0]));
            let n1 = (new[1] - new[0]).cross(&(new[2] - new[0]));
            if n0.dot(&n1) <= 0.2 * n0.norm() * n1.norm() {
                for &i in t {
                    mesh.positions[i as usize] = before[i as usize];
                }
            }
        }
    }
    untangle(mesh, sdf, h, &adj);
}

/// Finds triangles facing against the distance gradient (folds) and relaxes their
/// vertices to the centroid of their neighbours, then back onto the surface.
fn untangle(mesh: &mut TriMesh, sdf: &Sdf, h: f64, adj: &[Vec<u32>]) {
    let mut faces_of: Vec<Vec<u32>> = vec![Vec::new(); mesh.positions.len()];
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &v in t {
            faces_of[v as usize].push(f as u32);
        }
    }
    // Only triangles with a vertex moved by the previous round can have turned bad.
    let mut check: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
    for _ in 0..20 {
        let bad: Vec<u32> = check
            .par_iter()
            .copied()
            .filter(|&f| {
                let [a, b, c] = mesh.triangles[f as usize].map(|i| mesh.positions[i as usize]);
                let n = (b - a).cross(&(c - a));
                let m = P3::from((a.coords + b.coords + c.coords) / 3.0);
                let e = h * 0.05;
                let f = sdf.eval(&m);
                let g = V3::new(
                    sdf.eval(&(m + V3::x() * e)) - f,
                    sdf.eval(&(m + V3::y() * e)) - f,
                    sdf.eval(&(m + V3::z() * e)) - f,
                );
                n.dot(&g) <= 0.2 * n.norm() * g.norm()
            })
            .collect();
        let mut verts: Vec<u32> = bad
            .iter()
            .flat_map(|&f| mesh.triangles[f as usize])
            .collect();
        if verts.is_empty() {
            return;
        }
        verts.sort_unstable();
        verts.dedup();
        let pos = &mesh.positions;
        let moved: Vec<P3> = verts
            .par_iter()
            .map(|&v| {
                let nb = &adj[v as usize];
                if nb.is_empty() {
                    return pos[v as usize];
                }
                let c = nb
                    .iter()
                    .fold(V3::zeros(), |s, &w| s + pos[w as usize].coords)
                    / nb.len() as f64;
                newton(sdf, &P3::from(c), h)
            })
            .collect();
        check = verts
            .iter()
            .flat_map(|&v| faces_of[v as usize].iter().copied())
            .collect();
        check.sort_unstable();
        check.dedup();
        for (&v, p) in verts.iter().zip(moved) {
            mesh.positions[v as usize] = p;
        }
    }
}

fn flip_pass(ed: &mut Editable) {
    let mut valence = vec![0i32; ed.pos.len()];
    for (a, b) in ed.edges() {
        valence[a as usize] += 1;
        valence[b as usize] += 1;
    }
    for (a, b) in ed.edges() {
        ed.try_flip(a, b, &mut valence);
    }
}

fn adjacency(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); mesh.positions.len()];
    for t in &mesh.triangles {
        for c in 0..3 {
            let (a, b) = (t[c], t[(c + 1) % 3]);
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    adj
}

/// One step of tangential Laplacian smoothing; with `sdf`, followed by Newton steps onto
/// its zero set.
fn smooth(mesh: &mut TriMesh, adj: &[Vec<u32>], sdf: Option<&Sdf>, h: f64) {
    let normals = vertex_normals(&mesh.positions, &mesh.triangles);
    let pos = &mesh.positions;
    let new: Vec<P3> = (0..pos.len())
        .into_par_iter()
        .map(|v| {
            let p = pos[v];
            if adj[v].is_empty() {
                return p;
            }
            let c = adj[v]
                .iter()
                .fold(V3::zeros(), |s, &w| s + pos[w as usize].coords)
                / adj[v].len() as f64;
            let d = c - p.coords;
            let nv = normals[v];
            let q = p + (d - nv * d.dot(&nv)) * 0.5;
            match sdf {
                Some(f) => newton(f, &q, h),
                None => q,
            }
        })
        .collect();
    mesh.positions = new;
}

/// Two Newton steps toward the zero set with forward differences (step h/20), each capped
/// at h.
fn newton(sdf: &Sdf, p: &P3, h: f64) -> P3 {
    let e = h * 0.05;
    let mut q = *p;
    for _ in 0..2 {
        let f = sdf.eval(&q);
        let g = V3::new(
            sdf.eval(&(q + V3::x() * e)) - f,
            sdf.eval(&(q + V3::y() * e)) - f,
            sdf.eval(&(q + V3::z() * e)) - f,
        ) / e;
        let gg = g.norm_squared();
        if gg < 1e-12 {
            break;
        }
        let mut step = g * (f / gg);
        let n = step.norm();
        if n > h {
            step *= h / n;
        }
        q -= step;
        if n < 1e-7 * h {
            break;
        }
    }
    q
}

/// Area-weighted unit vertex normals.
pub(crate) fn vertex_normals(pos: &[P3], tris: &[[u32; 3]]) -> Vec<V3> {
    let mut n = vec![V3::zeros(); pos.len()];
    for t in tris {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let fn_ = (b - a).cross(&(c - a));
        for &v in t {
            n[v as usize] += fn_;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn edge_counts(m: &TriMesh) -> HashMap<(u32, u32), (u32, u32)> {
        let mut e: HashMap<(u32, u32), (u32, u32)> = HashMap::new();
        for t in &m.triangles {
            for c in 0..3 {
                let (a, b) = (t[c], t[(c + 1) % 3]);
                let entry = e.entry((a.min(b), a.max(b))).or_default();
                if a < b {
                    entry.0 += 1;
                } else {
                    entry.1 += 1;
                }
            }
        }
        e
    }

    fn volume(m: &TriMesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize].coords);
                a.dot(&b.cross(&c))
            })
            .sum::<f64>()
            / 6.0
    }

    #[test]
    fn sphere_becomes_a_closed_oriented_surface_with_the_right_volume() {
        let s = Sdf::sphere(P3::origin(), 1.0);
        let m = polygonize(&s, &s.bounds(), &PolygonizeOptions { h: 0.1, edge: 0.15 });
        for (_, (f, b)) in edge_counts(&m) {
            assert_eq!((f, b), (1, 1), "every edge once in each direction");
        }
        let v = volume(&m);
        let exact = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((v - exact).abs() < 0.02 * exact, "volume {v} vs {exact}");
        for p in &m.positions {
            assert!((p.coords.norm() - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn torus_like_ring_keeps_its_hole() {
        let pts: Vec<P3> = (0..=16)
            .map(|i| {
                let a = i as f64 / 16.0 * std::f64::consts::TAU;
                P3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let ring = Sdf::chain(&pts, &[0.3; 17], 0.0);
        let m = polygonize(
            &ring,
            &ring.bounds(),
            &PolygonizeOptions {
                h: 0.08,
                edge: 0.12,
            },
        );
        let e = edge_counts(&m);
        assert!(e.values().all(|&c| c == (1, 1)));
        // Euler characteristic 0 for a torus.
        let chi = m.positions.len() as i64 - e.len() as i64 + m.triangles.len() as i64;
        assert_eq!(chi, 0);
        assert!(volume(&m) > 0.0);
    }
}
