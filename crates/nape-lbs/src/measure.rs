//! The skin measures of the LBS-versus-physics comparison.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use nape_format::{ElementKind, FeBody, Model, Pose};
use nape_spatial::ObbTree;

use crate::{LbsError, body_trees, isometry};

fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Why a skin region cannot be closed (at rest, once for every frame).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RegionError {
    /// The two planes are not finite or not in order.
    #[error("the region's planes z = {0} m and z = {1} m are not finite and increasing")]
    Planes(f64, f64),
    /// A triangle names a vertex the skin does not have.
    #[error("skin triangle {0} names a vertex beyond the skin's {1}")]
    Index(usize, usize),
    /// No triangle lies between the planes.
    #[error("no skin triangle lies between z = {0:.4} m and z = {1:.4} m")]
    Empty(f64, f64),
    /// An edge is shared by more than two triangles.
    #[error("skin edge {0}–{1} is shared by {2} triangles between the planes (not a manifold)")]
    NonManifold(u32, u32, usize),
    /// Two triangles run a shared edge the same way.
    #[error("skin triangles on edge {0}–{1} are not consistently oriented")]
    Orientation(u32, u32),
    /// A boundary vertex starts or ends more than one boundary edge.
    #[error("the region's boundary touches itself at skin vertex {0} (a pinched loop)")]
    Pinched(u32),
    /// The region is not a tube cut by the two planes.
    #[error(
        "the region between the planes has {0} boundary loops, not 2 (one per plane): it is not a tube the two caps can close"
    )]
    Loops(usize),
    /// A loop does not lie at its plane.
    #[error("boundary loop {0} (mean z {1:.4} m) does not lie at either plane")]
    LoopOffPlane(usize, f64),
    /// The closed region has no positive volume at rest, or its caps fold at rest.
    #[error("at rest: {0}")]
    Rest(String),
}

/// A flat-fan cap over one boundary loop, following a body.
#[derive(Clone, Debug)]
pub struct Cap {
    /// `"lower"` or `"upper"`.
    pub name: &'static str,
    /// The loop's boundary edges, directed as in their triangle.
    pub edges: Vec<[u32; 2]>,
    /// The bodies whose frames the cap follows, with weights summing to 1 (`None`: the
    /// world): the mean skinning weights of the loop's vertices, so the cap moves as the
    /// skin of its rim does on average.
    pub bodies: Vec<(Option<usize>, f64)>,
    /// The fan's apex at rest (the loop's rest centroid), world, m.
    pub apex: Vector3<f64>,
    /// The cap plane's outward normal at rest, world.
    pub normal: Vector3<f64>,
}

/// How a cap looks at one frame (the checks of [`NeckRegion::volume`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapCheck {
    /// Turns of the loop around the apex, seen along the cap's normal (1 when closed flat).
    pub winding: f64,
    /// Area of the fan's triangles that face backwards over the area facing forwards.
    pub backward: f64,
}

/// A frame at which the region's volume cannot be measured, and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Unmeasurable {
    /// A position is not finite.
    #[error("skin vertex {0} is not at a finite position")]
    NonFinite(u32),
    /// A cap folds over itself.
    #[error(
        "the {name} cap folds: its loop turns {winding:.2} times around the apex (not once) or {backward_pct:.0} % of its fan faces backwards"
    )]
    CapFolds {
        /// Which cap.
        name: &'static str,
        /// Turns.
        winding: f64,
        /// Backward area, %.
        backward_pct: f64,
    },
    /// The closed surface encloses no positive volume.
    #[error("the closed surface encloses {0:.3e} m³, not a positive volume (it turned inside out)")]
    NotPositive(f64),
}

/// The largest share of a cap's fan that may face backwards (the jagged loops of a
/// vertex-based cut zig-zag a little; a fold is far beyond this).
pub const CAP_BACKWARD_MAX: f64 = 0.1;

/// The volume enclosed by a tube of skin between two planes: the triangles whose three rest
/// vertices lie in `z0 ≤ z ≤ z1` (world, at rest; the largest edge-connected piece), a fixed
/// set, closed by one flat fan per boundary loop. Each fan's apex is its loop's rest
/// centroid carried by the bodies its rim follows (the mean skinning weights of the loop's
/// vertices, blended), so a cap follows its bodies while its rim is the skin's own boundary: the surface
/// is closed and consistently oriented by construction, and its volume is `Σ (a × b) · c / 6`
/// over its triangles (the divergence theorem). [`NeckRegion::new`] refuses a region that is
/// not a tube with one loop at each plane; [`NeckRegion::volume`] refuses a frame whose caps
/// fold or whose surface turned inside out.
#[derive(Clone, Debug)]
pub struct NeckRegion {
    triangles: Vec<[u32; 3]>,
    caps: [Cap; 2],
    planes: [f64; 2],
    vertices: usize,
    dropped: usize,
}

impl NeckRegion {
    /// The region of skin (`rest` vertices, `triangles`) between `z = planes[0]` and
    /// `z = planes[1]`; `follow[v]` are vertex v's (body, weight) influences (empty: fixed in
    /// the world), which choose the body each cap follows.
    pub fn new(
        rest: &[[f64; 3]],
        triangles: &[[u32; 3]],
        planes: [f64; 2],
        follow: &[Vec<(u32, f64)>],
    ) -> Result<Self, RegionError> {
        let [z0, z1] = planes;
        if !(z0.is_finite() && z1.is_finite() && z0 < z1) {
            return Err(RegionError::Planes(z0, z1));
        }
        let n = rest.len();
        for (i, t) in triangles.iter().enumerate() {
            if t.iter().any(|&v| v as usize >= n) {
                return Err(RegionError::Index(i, n));
            }
        }
        let inside = |v: u32| {
            let z = rest[v as usize][2];
            z >= z0 && z <= z1
        };
        let band: Vec<[u32; 3]> = triangles
            .iter()
            .copied()
            .filter(|t| t.iter().all(|&v| inside(v)))
            .collect();
        if band.is_empty() {
            return Err(RegionError::Empty(z0, z1));
        }
        // edges: undirected → triangles using them
        let key = |a: u32, b: u32| (a.min(b), a.max(b));
        let mut users: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (i, t) in band.iter().enumerate() {
            for k in 0..3 {
                users.entry(key(t[k], t[(k + 1) % 3])).or_default().push(i);
            }
        }
        // the largest edge-connected piece (the tube; islands of a jagged cut go)
        let mut piece = vec![usize::MAX; band.len()];
        let mut sizes = Vec::new();
        for s in 0..band.len() {
            if piece[s] != usize::MAX {
                continue;
            }
            let id = sizes.len();
            let (mut stack, mut size) = (vec![s], 0);
            piece[s] = id;
            while let Some(i) = stack.pop() {
                size += 1;
                let t = band[i];
                for k in 0..3 {
                    for &j in &users[&key(t[k], t[(k + 1) % 3])] {
                        if piece[j] == usize::MAX {
                            piece[j] = id;
                            stack.push(j);
                        }
                    }
                }
            }
            sizes.push(size);
        }
        let big = (0..sizes.len())
            .max_by_key(|&i| (sizes[i], usize::MAX - i))
            .unwrap_or(0);
        let region: Vec<[u32; 3]> = band
            .iter()
            .zip(&piece)
            .filter(|(_, p)| **p == big)
            .map(|(t, _)| *t)
            .collect();
        let dropped = band.len() - region.len();
        let mut directed: HashMap<(u32, u32), Vec<[u32; 2]>> = HashMap::new();
        for t in &region {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                directed.entry(key(a, b)).or_default().push([a, b]);
            }
        }
        let mut sorted: Vec<_> = directed.iter().collect();
        sorted.sort_unstable_by_key(|(k, _)| **k);
        let mut next: HashMap<u32, u32> = HashMap::new();
        let mut has_in: HashMap<u32, u32> = HashMap::new();
        for &(&(a, b), uses) in &sorted {
            match uses.len() {
                1 => {
                    let [p, q] = uses[0];
                    if next.insert(p, q).is_some() {
                        return Err(RegionError::Pinched(p));
                    }
                    if has_in.insert(q, p).is_some() {
                        return Err(RegionError::Pinched(q));
                    }
                }
                2 if uses[0] == uses[1] => return Err(RegionError::Orientation(a, b)),
                2 => {}
                m => return Err(RegionError::NonManifold(a, b, m)),
            }
        }
        // walk the loops
        let mut starts: Vec<u32> = next.keys().copied().collect();
        starts.sort_unstable();
        let mut seen: std::collections::HashSet<u32> = std::collections::HashSet::new();
        let mut loops: Vec<Vec<[u32; 2]>> = Vec::new();
        for s in starts {
            if seen.contains(&s) {
                continue;
            }
            let mut l = Vec::new();
            let mut v = s;
            loop {
                seen.insert(v);
                let Some(&w) = next.get(&v) else {
                    return Err(RegionError::Pinched(v));
                };
                l.push([v, w]);
                v = w;
                if v == s {
                    break;
                }
                if seen.contains(&v) {
                    return Err(RegionError::Pinched(v));
                }
            }
            loops.push(l);
        }
        if loops.len() != 2 {
            return Err(RegionError::Loops(loops.len()));
        }
        let p = |v: u32| v3(&rest[v as usize]);
        let mean =
            |l: &[[u32; 2]]| l.iter().map(|e| p(e[0])).sum::<Vector3<f64>>() / l.len() as f64;
        let quarter = 0.25 * (z1 - z0);
        let mut caps = Vec::new();
        loops.sort_by(|a, b| mean(a).z.total_cmp(&mean(b).z));
        for (i, (l, name)) in loops.into_iter().zip(["lower", "upper"]).enumerate() {
            let c = mean(&l);
            let plane = if i == 0 { z0 } else { z1 };
            if (c.z - plane).abs() > quarter {
                return Err(RegionError::LoopOffPlane(i, c.z));
            }
            let mut by: HashMap<Option<u32>, f64> = HashMap::new();
            for e in &l {
                match follow.get(e[0] as usize).map(Vec::as_slice) {
                    Some([]) | None => *by.entry(None).or_default() += 1.0,
                    Some(inf) => {
                        for &(b, w) in inf {
                            *by.entry(Some(b)).or_default() += w;
                        }
                    }
                }
            }
            let mut by: Vec<(Option<usize>, f64)> = by
                .into_iter()
                .map(|(b, w)| (b.map(|b| b as usize), w))
                .collect();
            by.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let sum: f64 = by.iter().map(|x| x.1).sum();
            by.iter_mut().for_each(|x| x.1 /= sum);
            caps.push(Cap {
                name,
                edges: l,
                bodies: by,
                apex: c,
                normal: Vector3::new(0.0, 0.0, if i == 0 { -1.0 } else { 1.0 }),
            });
        }
        let [lower, upper]: [Cap; 2] = caps.try_into().map_err(|_| RegionError::Loops(0))?;
        let region = NeckRegion {
            triangles: region,
            caps: [lower, upper],
            planes,
            vertices: n,
            dropped,
        };
        let bodies = region
            .caps
            .iter()
            .flat_map(|c| c.bodies.iter().filter_map(|x| x.0))
            .max()
            .map_or(0, |b| b + 1);
        let still = vec![Isometry3::identity(); bodies];
        region
            .volume(rest, &still)
            .map_err(|e| RegionError::Rest(e.to_string()))?;
        Ok(region)
    }

    /// Triangles of skin in the region.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The region's triangles (skin indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Triangles between the planes left out because they are not edge-connected to the tube.
    pub fn dropped_triangles(&self) -> usize {
        self.dropped
    }

    /// The two caps (lower, upper).
    pub fn caps(&self) -> &[Cap; 2] {
        &self.caps
    }

    /// The planes, `[z0, z1]` at rest, m.
    pub fn planes(&self) -> [f64; 2] {
        self.planes
    }

    /// Each cap's apex and outward normal now: its rest apex and normal moved by its bodies'
    /// motions `moves[b]` (pose now × rest pose⁻¹; still for the world or a body `moves`
    /// lacks), blended by the cap's weights.
    fn cap_frame(&self, cap: &Cap, moves: &[Isometry3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
        let (mut c, mut n) = (Vector3::zeros(), Vector3::zeros());
        for &(b, w) in &cap.bodies {
            match b.and_then(|b| moves.get(b)) {
                Some(m) => {
                    c += w * (m * Point3::from(cap.apex)).coords;
                    n += w * (m.rotation * cap.normal);
                }
                None => {
                    c += w * cap.apex;
                    n += w * cap.normal;
                }
            }
        }
        (c, n.try_normalize(1e-12).unwrap_or(cap.normal))
    }

    /// How cap `i` (0 lower, 1 upper) looks for positions `x` and body motions `moves`.
    pub fn cap_check(&self, i: usize, x: &[[f64; 3]], moves: &[Isometry3<f64>]) -> CapCheck {
        let cap = &self.caps[i];
        let (c, n) = self.cap_frame(cap, moves);
        let (mut turn, mut fwd, mut back) = (0.0, 0.0, 0.0);
        for e in &cap.edges {
            // the fan triangle runs the edge backwards: (e1, e0, c)
            let a = v3(&x[e[1] as usize]) - c;
            let b = v3(&x[e[0] as usize]) - c;
            let a = a - n * n.dot(&a);
            let b = b - n * n.dot(&b);
            let s = n.dot(&a.cross(&b));
            turn += s.atan2(a.dot(&b));
            if s >= 0.0 {
                fwd += s;
            } else {
                back -= s;
            }
        }
        CapCheck {
            winding: turn / std::f64::consts::TAU,
            backward: if fwd > 0.0 { back / fwd } else { f64::INFINITY },
        }
    }

    /// The closed surface now: the region's triangles and the caps' fans, each as three
    /// corners, consistently oriented (outwards when the volume is positive).
    pub fn closed_surface(
        &self,
        x: &[[f64; 3]],
        moves: &[Isometry3<f64>],
    ) -> Vec<[Vector3<f64>; 3]> {
        let p = |i: u32| v3(&x[i as usize]);
        let mut out: Vec<[Vector3<f64>; 3]> = self
            .triangles
            .iter()
            .map(|t| [p(t[0]), p(t[1]), p(t[2])])
            .collect();
        for cap in &self.caps {
            let (c, _) = self.cap_frame(cap, moves);
            out.extend(cap.edges.iter().map(|e| [p(e[1]), p(e[0]), c]));
        }
        out
    }

    /// The enclosed volume for skin positions `x` (every skin vertex, m) and body motions
    /// `moves` (pose now × rest pose⁻¹, per body), m³, or why it cannot be measured.
    pub fn volume(&self, x: &[[f64; 3]], moves: &[Isometry3<f64>]) -> Result<f64, Unmeasurable> {
        if x.len() < self.vertices {
            return Err(Unmeasurable::NonFinite(x.len() as u32));
        }
        for t in &self.triangles {
            for &v in t {
                if !x[v as usize].iter().all(|c| c.is_finite()) {
                    return Err(Unmeasurable::NonFinite(v));
                }
            }
        }
        for i in 0..2 {
            let k = self.cap_check(i, x, moves);
            if (k.winding - 1.0).abs() > 0.01 || k.backward > CAP_BACKWARD_MAX {
                return Err(Unmeasurable::CapFolds {
                    name: self.caps[i].name,
                    winding: k.winding,
                    backward_pct: 100.0 * k.backward,
                });
            }
        }
        // about the first vertex, for precision far from the origin
        let o = self
            .triangles
            .first()
            .map_or(Vector3::zeros(), |t| v3(&x[t[0] as usize]));
        let six: f64 = self
            .closed_surface(x, moves)
            .iter()
            .map(|[a, b, c]| (a - o).cross(&(b - o)).dot(&(c - o)))
            .sum();
        let v = six / 6.0;
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(Unmeasurable::NotPositive(v))
        }
    }
}

/// The volume enclosed by a region of the skin: the triangles whose three vertices are in
/// the region, closed by one fan per boundary loop (boundary edges grouped into loops by
/// shared vertices) around the loop's current centroid. This was the comparison's measure
/// until it was found to break (kept to reproduce the failure in the tests): on a scene bake
/// the simulated vertices are not a tube (the jaw opening simulates only a patch under the
/// jaw), so the "region" is an open patch coned to its rim's centroid, and its "volume" is
/// neither the neck's nor bounded. Use [`NeckRegion`].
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
