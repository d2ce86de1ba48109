//! The OBB tree: flat node array, top-down build, closest-point and ray queries.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use nape_mesh::SurfaceMesh;

use crate::triangle::{closest_point_on_triangle, ray_triangle};

/// A position in metres.
type P = Point3<f64>;
/// A displacement in metres.
type V = Vector3<f64>;

/// Leaves hold at most this many triangles.
const LEAF_SIZE: usize = 4;
/// From this depth on, nodes split at the median (halving), which bounds the depth by
/// `MEDIAN_DEPTH + 32` and keeps the fixed traversal stacks below [`STACK`] entries.
const MEDIAN_DEPTH: usize = 64;
/// Capacity of the per-query traversal stack (an array on the call stack, no allocation).
const STACK: usize = 128;

/// Why a tree could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but there are only {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// Triangle index in input order.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// How many vertices there are.
        vertex_count: usize,
    },
    /// A vertex used by a triangle has a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFinite {
        /// The vertex index.
        vertex: usize,
    },
    /// More triangles than a `u32` can count.
    #[error("{0} triangles: at most u32::MAX are supported")]
    TooManyTriangles(usize),
}

/// The closest point of the tree's surface to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestHit {
    /// Distance from the query point, metres.
    pub distance: f64,
    /// The closest surface point (in the tree's frame).
    pub point: P,
    /// The triangle, as an index in the tree's input order (for a mesh: the order of
    /// [`SurfaceMesh::triangles`]).
    pub triangle: usize,
    /// The source face of that triangle (for [`ObbTree::from_triangles`]: the triangle).
    pub face: usize,
    /// Barycentric coordinates `[u, v, w]` of `point` on the triangle's corners (sum 1).
    pub barycentric: [f64; 3],
}

/// The first intersection of a ray with the tree's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Ray parameter of the hit: the point is `origin + t dir`.
    pub t: f64,
    /// The hit point (in the tree's frame).
    pub point: P,
    /// The triangle, as an index in the tree's input order.
    pub triangle: usize,
    /// The source face of that triangle.
    pub face: usize,
    /// Barycentric coordinates `[u, v, w]` of `point` on the triangle's corners (sum 1).
    pub barycentric: [f64; 3],
}

/// One oriented box. `rot` maps world offsets into the box frame (its rows are the box
/// axes); `center` is the box centre already in that frame, so a point's box coordinates
/// are `rot * p - center`.
#[derive(Clone, Copy, Debug)]
struct Node {
    rot: Matrix3<f64>,
    center: V,
    half: V,
    /// Leaf: first triangle slot. Internal: index of the left child (the right is next).
    first: u32,
    /// Leaf: number of triangles (> 0). Internal: 0.
    count: u32,
}

impl Node {
    /// Squared distance from `p` to the box (0 inside).
    #[inline]
    fn dist2(&self, p: &P) -> f64 {
        let l = self.rot * p.coords - self.center;
        let dx = (l.x.abs() - self.half.x).max(0.0);
        let dy = (l.y.abs() - self.half.y).max(0.0);
        let dz = (l.z.abs() - self.half.z).max(0.0);
        dx * dx + dy * dy + dz * dz
    }

    /// Entry parameter of ray `o + t d` (`t` in `[0, max_t]`) into the box, if it hits.
    #[inline]
    fn ray_entry(&self, o: &P, d: &V, max_t: f64) -> Option<f64> {
        let lo = self.rot * o.coords - self.center;
        let ld = self.rot * d;
        let mut t0 = 0.0_f64;
        let mut t1 = max_t;
        for k in 0..3 {
            let (oo, dd, h) = (lo[k], ld[k], self.half[k]);
            if dd == 0.0 {
                if oo.abs() > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dd;
            let (mut a, mut b) = ((-h - oo) * inv, (h - oo) * inv);
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

/// An OBB tree over a triangle soup, after Gottschalk, Lin & Manocha, "OBBTree: A
/// Hierarchical Structure for Rapid Interference Detection" (SIGGRAPH 1996).
///
/// Built once, then queried from any number of threads (`&self` queries, no interior
/// mutability). Positions are in metres in the frame the tree was built in: for a rigid
/// body, build it in the body frame and transform query points (and rays) into that frame
/// before querying; results come back in that frame too.
#[derive(Clone, Debug, Default)]
pub struct ObbTree {
    nodes: Vec<Node>,
    /// Triangle corners in leaf order.
    tris: Vec<[P; 3]>,
    /// For each leaf-order slot: unit normal and offset of the triangle's plane (zero for a
    /// degenerate triangle); `|n . p - d|` is a cheap lower bound on the distance.
    planes: Vec<(V, f64)>,
    /// For each leaf-order slot: the triangle's input index.
    tri_index: Vec<u32>,
    /// For each leaf-order slot: the triangle's source face.
    tri_face: Vec<u32>,
}

impl ObbTree {
    /// A tree over the triangles of `mesh` (quads and n-gons split as
    /// [`SurfaceMesh::triangles`] does). An empty mesh gives an empty tree.
    pub fn from_mesh(mesh: &SurfaceMesh) -> Result<ObbTree, BuildError> {
        let (tris, faces): (Vec<[u32; 3]>, Vec<usize>) = mesh.triangles().unzip();
        Self::build(&mesh.positions, &tris, Some(&faces))
    }

    /// A tree over `triangles` (indices into `positions`); each triangle is its own face.
    pub fn from_triangles(positions: &[P], triangles: &[[u32; 3]]) -> Result<ObbTree, BuildError> {
        Self::build(positions, triangles, None)
    }

    fn build(
        positions: &[P],
        triangles: &[[u32; 3]],
        faces: Option<&[usize]>,
    ) -> Result<ObbTree, BuildError> {
        let n = triangles.len();
        if u32::try_from(n).is_err() {
            return Err(BuildError::TooManyTriangles(n));
        }
        let mut corners = Vec::with_capacity(n);
        for (ti, t) in triangles.iter().enumerate() {
            let mut c = [P::origin(); 3];
            for (k, &i) in t.iter().enumerate() {
                let p = positions
                    .get(i as usize)
                    .ok_or(BuildError::IndexOutOfRange {
                        triangle: ti,
                        index: i,
                        vertex_count: positions.len(),
                    })?;
                if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                    return Err(BuildError::NonFinite { vertex: i as usize });
                }
                c[k] = *p;
            }
            corners.push(c);
        }
        if n == 0 {
            return Ok(ObbTree::default());
        }
        let mut builder = Builder::new(&corners);
        builder.run();
        let order = builder.order;
        let tris: Vec<[P; 3]> = order.iter().map(|&i| corners[i as usize]).collect();
        let planes = tris
            .iter()
            .map(|[a, b, c]| {
                let n = (b - a).cross(&(c - a));
                let len = n.norm();
                let n = if len > 0.0 && (n / len).iter().all(|x| x.is_finite()) {
                    n / len
                } else {
                    V::zeros()
                };
                (n, n.dot(&a.coords))
            })
            .collect();
        let tri_face = order
            .iter()
            .map(|&i| faces.map_or(i, |f| f[i as usize] as u32))
            .collect();
        Ok(ObbTree {
            nodes: builder.nodes,
            tris,
            planes,
            tri_index: order,
            tri_face,
        })
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether the tree has no triangles (every query then returns `None`).
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Number of boxes (nodes) in the tree.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The closest surface point to `p`; `None` only for an empty tree.
    pub fn closest_point(&self, p: &P) -> Option<ClosestHit> {
        self.closest(p, f64::INFINITY)
    }

    /// The closest surface point to `p` if it is at most `max_dist` away.
    pub fn closest_point_within(&self, p: &P, max_dist: f64) -> Option<ClosestHit> {
        if max_dist.is_nan() || max_dist < 0.0 {
            return None;
        }
        self.closest(p, max_dist * max_dist)
    }

    fn closest(&self, p: &P, limit2: f64) -> Option<ClosestHit> {
        let root = self.nodes.first()?;
        let mut best2 = limit2;
        let mut best: Option<(usize, P, [f64; 3])> = None;
        let mut stack = [(0_u32, 0.0_f64); STACK];
        stack[0] = (0, root.dist2(p));
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (ni, d2) = stack[sp];
            if d2 > best2 {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                let start = node.first as usize;
                for slot in start..start + node.count as usize {
                    let (n, off) = &self.planes[slot];
                    let s = n.dot(&p.coords) - off;
                    if s * s > best2 {
                        continue;
                    }
                    let [a, b, c] = &self.tris[slot];
                    let (q, bary) = closest_point_on_triangle(p, a, b, c);
                    let e2 = (p - q).norm_squared();
                    if e2 < best2 || (best.is_none() && e2 <= best2) {
                        best2 = e2;
                        best = Some((slot, q, bary));
                    }
                }
            } else {
                let l = node.first;
                let dl = self.nodes[l as usize].dist2(p);
                let dr = self.nodes[l as usize + 1].dist2(p);
                let (near, dn, far, df) = if dl <= dr {
                    (l, dl, l + 1, dr)
                } else {
                    (l + 1, dr, l, dl)
                };
                if df <= best2 {
                    stack[sp] = (far, df);
                    sp += 1;
                }
                if dn <= best2 {
                    stack[sp] = (near, dn);
                    sp += 1;
                }
            }
        }
        best.map(|(slot, point, barycentric)| ClosestHit {
            distance: best2.sqrt(),
            point,
            triangle: self.tri_index[slot] as usize,
            face: self.tri_face[slot] as usize,
            barycentric,
        })
    }

    /// The first hit of ray `origin + t dir` with `t` in `[0, max_t]` (both triangle
    /// windings count). `dir` need not be unit length; `t` is in units of `dir`.
    pub fn cast_ray(&self, origin: &P, dir: &V, max_t: f64) -> Option<RayHit> {
        let root = self.nodes.first()?;
        let mut best_t = max_t;
        let mut best: Option<(usize, [f64; 3])> = None;
        let mut stack = [(0_u32, 0.0_f64); STACK];
        stack[0] = (0, root.ray_entry(origin, dir, best_t)?);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (ni, t_in) = stack[sp];
            if t_in > best_t {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                let start = node.first as usize;
                for slot in start..start + node.count as usize {
                    let [a, b, c] = &self.tris[slot];
                    if let Some((t, bary)) = ray_triangle(origin, dir, best_t, a, b, c)
                        && (t < best_t || best.is_none())
                    {
                        best_t = t;
                        best = Some((slot, bary));
                    }
                }
            } else {
                let l = node.first;
                let tl = self.nodes[l as usize].ray_entry(origin, dir, best_t);
                let tr = self.nodes[l as usize + 1].ray_entry(origin, dir, best_t);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, tn, far, tf) = if a <= b {
                            (l, a, l + 1, b)
                        } else {
                            (l + 1, b, l, a)
                        };
                        stack[sp] = (far, tf);
                        stack[sp + 1] = (near, tn);
                        sp += 2;
                    }
                    (Some(a), None) => {
                        stack[sp] = (l, a);
                        sp += 1;
                    }
                    (None, Some(b)) => {
                        stack[sp] = (l + 1, b);
                        sp += 1;
                    }
                    (None, None) => {}
                }
            }
        }
        best.map(|(slot, barycentric)| RayHit {
            t: best_t,
            point: origin + dir * best_t,
            triangle: self.tri_index[slot] as usize,
            face: self.tri_face[slot] as usize,
            barycentric,
        })
    }
}

/// Top-down construction state.
struct Builder<'a> {
    corners: &'a [[P; 3]],
    centroids: Vec<V>,
    /// Triangle input indices, permuted so every node owns a contiguous range.
    order: Vec<u32>,
    nodes: Vec<Node>,
    /// Box inflation (metres) covering rounding in box projections.
    margin: f64,
}

impl<'a> Builder<'a> {
    fn new(corners: &'a [[P; 3]]) -> Self {
        let centroids = corners
            .iter()
            .map(|[a, b, c]| (a.coords + b.coords + c.coords) / 3.0)
            .collect();
        let scale = corners
            .iter()
            .flatten()
            .map(|p| p.coords.amax())
            .fold(0.0_f64, f64::max);
        Builder {
            corners,
            centroids,
            order: (0..corners.len() as u32).collect(),
            nodes: Vec::with_capacity(2 * corners.len().div_ceil(LEAF_SIZE)),
            margin: 1e-12 * scale.max(1e-3),
        }
    }

    fn run(&mut self) {
        let root = self.make_node(0, self.order.len());
        self.nodes.push(root);
        let mut work = vec![(0_usize, 0_usize, self.order.len(), 0_usize)];
        while let Some((ni, start, end, depth)) = work.pop() {
            if end - start <= LEAF_SIZE {
                continue;
            }
            let node = self.nodes[ni];
            let mid = self.split(&node, start, end, depth >= MEDIAN_DEPTH);
            let left = self.nodes.len();
            let ln = self.make_node(start, mid);
            let rn = self.make_node(mid, end);
            self.nodes.push(ln);
            self.nodes.push(rn);
            let node = &mut self.nodes[ni];
            node.first = left as u32;
            node.count = 0;
            work.push((left + 1, mid, end, depth + 1));
            work.push((left, start, mid, depth + 1));
        }
    }

    /// A leaf node with the box of triangles `order[start..end]`; `run` turns it into an
    /// internal node when it splits.
    fn make_node(&self, start: usize, end: usize) -> Node {
        let ids = &self.order[start..end];
        let rot = self.covariance_axes(ids);
        let (mut node_rot, mut lo, mut hi) = (rot, V::repeat(f64::MAX), V::repeat(f64::MIN));
        let (mut alo, mut ahi) = (V::repeat(f64::MAX), V::repeat(f64::MIN));
        for &i in ids {
            for p in &self.corners[i as usize] {
                let l = rot * p.coords;
                lo = lo.inf(&l);
                hi = hi.sup(&l);
                alo = alo.inf(&p.coords);
                ahi = ahi.sup(&p.coords);
            }
        }
        let area = |e: V| e.x * e.y + e.y * e.z + e.z * e.x;
        if area(ahi - alo) < area(hi - lo) {
            node_rot = Matrix3::identity();
            lo = alo;
            hi = ahi;
        }
        let half = (hi - lo) * 0.5;
        let center = (hi + lo) * 0.5;
        let pad = self.margin + 4.0 * f64::EPSILON * center.amax().max(half.amax());
        Node {
            rot: node_rot,
            center,
            half: half.add_scalar(pad),
            first: start as u32,
            count: (end - start) as u32,
        }
    }

    /// Box axes (as matrix rows) from the area-weighted covariance of the triangles
    /// (Gottschalk et al. §4.1); the covariance of the corners when all areas vanish, and
    /// the world axes if the eigen-solver fails.
    fn covariance_axes(&self, ids: &[u32]) -> Matrix3<f64> {
        let origin = self.corners[ids[0] as usize][0].coords;
        let mut total = 0.0;
        let mut mean = V::zeros();
        let mut second = Matrix3::zeros();
        for &i in ids {
            let [a, b, c] = self.corners[i as usize];
            let (a, b, c) = (a.coords - origin, b.coords - origin, c.coords - origin);
            let w = 0.5 * (b - a).cross(&(c - a)).norm();
            let m = (a + b + c) / 3.0;
            total += w;
            mean += m * w;
            second += (m * m.transpose() * 9.0
                + a * a.transpose()
                + b * b.transpose()
                + c * c.transpose())
                * (w / 12.0);
        }
        let cov = if total > 0.0 {
            let mean = mean / total;
            second / total - mean * mean.transpose()
        } else {
            let k = (3 * ids.len()) as f64;
            let mut mean = V::zeros();
            let mut second = Matrix3::zeros();
            for &i in ids {
                for p in &self.corners[i as usize] {
                    let d = p.coords - origin;
                    mean += d;
                    second += d * d.transpose();
                }
            }
            let mean = mean / k;
            second / k - mean * mean.transpose()
        };
        match SymmetricEigen::try_new(cov, f64::EPSILON, 200) {
            Some(e) if e.eigenvectors.iter().all(|x| x.is_finite()) => e.eigenvectors.transpose(),
            _ => Matrix3::identity(),
        }
    }

    /// Partitions `order[start..end]` and returns the split index (strictly inside):
    /// at the mean centroid along the longest box axis, else along the other axes, else
    /// (or when `median` is set) at the median along the longest axis.
    fn split(&mut self, node: &Node, start: usize, end: usize, median: bool) -> usize {
        let mut axes = [0_usize, 1, 2];
        axes.sort_by(|&a, &b| node.half[b].total_cmp(&node.half[a]));
        if !median {
            for &k in &axes {
                let axis: V = node.rot.row(k).transpose();
                let ids = &self.order[start..end];
                let mean = ids
                    .iter()
                    .map(|&i| axis.dot(&self.centroids[i as usize]))
                    .sum::<f64>()
                    / ids.len() as f64;
                let mid = self.partition(start, end, &axis, mean);
                if mid > start && mid < end {
                    return mid;
                }
            }
        }
        let axis: V = node.rot.row(axes[0]).transpose();
        let centroids = &self.centroids;
        let mid = (end - start) / 2;
        self.order[start..end].select_nth_unstable_by(mid, |&a, &b| {
            axis.dot(&centroids[a as usize])
                .total_cmp(&axis.dot(&centroids[b as usize]))
        });
        start + mid
    }

    /// Moves triangles with centroid projection below `value` to the front; returns the
    /// first index of the back part.
    fn partition(&mut self, start: usize, end: usize, axis: &V, value: f64) -> usize {
        let mut i = start;
        for j in start..end {
            let id = self.order[j];
            if axis.dot(&self.centroids[id as usize]) < value {
                self.order.swap(i, j);
                i += 1;
            }
        }
        i
    }
}
