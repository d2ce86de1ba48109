//! Edge and component topology of polygon surface meshes, and the [`assess`] quality report.
//!
//! Every polygon contributes one *half-edge* per corner: the edge from corner `i` to corner
//! `i + 1` (cyclically). Half-edges are numbered by flattening the faces corner by corner
//! (see [`EdgeMap::halfedge`]). The [`EdgeMap`] groups half-edges into undirected edges,
//! which gives boundary edges (one face), manifold edges (two faces) and non-manifold edges
//! (three or more faces). A half-edge whose two ends are the same vertex (a repeated
//! consecutive corner) belongs to no edge.

use std::collections::HashMap;

use serde::Serialize;

use crate::mesh::{Point, SurfaceMesh};

/// Marker for "no such index" in the index tables of this module.
pub const NONE: u32 = u32::MAX;

/// One face's use of an undirected edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeUse {
    /// The face using the edge.
    pub face: u32,
    /// The corner of `face` the half-edge starts at.
    pub corner: u32,
    /// The global half-edge id (see [`EdgeMap::halfedge`]).
    pub halfedge: u32,
    /// Whether the face walks the edge from its lower to its higher vertex index.
    pub forward: bool,
}

/// Undirected edges of a polygon mesh with their incident faces and directions.
#[derive(Clone, Debug, Default)]
pub struct EdgeMap {
    corner_start: Vec<u32>,
    corner_vertex: Vec<u32>,
    corner_face: Vec<u32>,
    keys: Vec<[u32; 2]>,
    use_start: Vec<u32>,
    uses: Vec<u32>,
    halfedge_edge: Vec<u32>,
}

impl EdgeMap {
    /// Builds the edge map of `mesh` (O(n log n) in the number of corners).
    pub fn new(mesh: &SurfaceMesh) -> Self {
        let corners: usize = mesh.faces.iter().map(|f| f.len()).sum();
        let mut corner_start = Vec::with_capacity(mesh.faces.len() + 1);
        let mut corner_vertex = Vec::with_capacity(corners);
        let mut corner_face = Vec::with_capacity(corners);
        for (fi, f) in mesh.faces.iter().enumerate() {
            corner_start.push(corner_vertex.len() as u32);
            corner_vertex.extend_from_slice(f);
            corner_face.extend(std::iter::repeat_n(fi as u32, f.len()));
        }
        corner_start.push(corner_vertex.len() as u32);

        let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(corners);
        for (fi, f) in mesh.faces.iter().enumerate() {
            let start = corner_start[fi];
            for i in 0..f.len() {
                let a = f[i];
                let b = f[(i + 1) % f.len()];
                if a != b {
                    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                    keyed.push(((u64::from(lo) << 32) | u64::from(hi), start + i as u32));
                }
            }
        }
        keyed.sort_unstable();

        let mut keys = Vec::new();
        let mut use_start = Vec::new();
        let mut uses = Vec::with_capacity(keyed.len());
        let mut halfedge_edge = vec![NONE; corners];
        let mut last = u64::MAX;
        for &(key, h) in &keyed {
            if key != last {
                use_start.push(uses.len() as u32);
                keys.push([(key >> 32) as u32, key as u32]);
                last = key;
            }
            halfedge_edge[h as usize] = (keys.len() - 1) as u32;
            uses.push(h);
        }
        use_start.push(uses.len() as u32);
        EdgeMap {
            corner_start,
            corner_vertex,
            corner_face,
            keys,
            use_start,
            uses,
            halfedge_edge,
        }
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.keys.len()
    }

    /// Number of half-edges (= corners of all faces).
    pub fn halfedge_count(&self) -> usize {
        self.corner_vertex.len()
    }

    /// The two vertices of edge `e`, lower index first.
    pub fn edge_vertices(&self, e: usize) -> [u32; 2] {
        self.keys[e]
    }

    /// How many faces use edge `e` (counting a face twice if it walks the edge twice).
    pub fn edge_face_count(&self, e: usize) -> usize {
        (self.use_start[e + 1] - self.use_start[e]) as usize
    }

    /// The half-edges using edge `e`.
    pub fn edge_halfedges(&self, e: usize) -> &[u32] {
        &self.uses[self.use_start[e] as usize..self.use_start[e + 1] as usize]
    }

    /// The face uses of edge `e`.
    pub fn edge_uses(&self, e: usize) -> impl Iterator<Item = EdgeUse> + '_ {
        let lo = self.keys[e][0];
        self.edge_halfedges(e).iter().map(move |&h| EdgeUse {
            face: self.halfedge_face(h),
            corner: h - self.corner_start[self.halfedge_face(h) as usize],
            halfedge: h,
            forward: self.halfedge_from(h) == lo,
        })
    }

    /// The edge between vertices `a` and `b`, if any face uses it.
    pub fn find_edge(&self, a: u32, b: u32) -> Option<usize> {
        let key = if a < b { [a, b] } else { [b, a] };
        self.keys.binary_search(&key).ok()
    }

    /// The global id of the half-edge leaving corner `corner` of face `face`.
    pub fn halfedge(&self, face: usize, corner: usize) -> u32 {
        self.corner_start[face] + corner as u32
    }

    /// The face a half-edge belongs to.
    pub fn halfedge_face(&self, h: u32) -> u32 {
        self.corner_face[h as usize]
    }

    /// The vertex a half-edge starts at.
    pub fn halfedge_from(&self, h: u32) -> u32 {
        self.corner_vertex[h as usize]
    }

    /// The half-edge following `h` in its face (starting where `h` ends).
    pub fn halfedge_next(&self, h: u32) -> u32 {
        let f = self.corner_face[h as usize] as usize;
        if h + 1 == self.corner_start[f + 1] {
            self.corner_start[f]
        } else {
            h + 1
        }
    }

    /// The half-edge preceding `h` in its face (ending where `h` starts).
    pub fn halfedge_prev(&self, h: u32) -> u32 {
        let f = self.corner_face[h as usize] as usize;
        if h == self.corner_start[f] {
            self.corner_start[f + 1] - 1
        } else {
            h - 1
        }
    }

    /// The vertex a half-edge ends at.
    pub fn halfedge_to(&self, h: u32) -> u32 {
        self.corner_vertex[self.halfedge_next(h) as usize]
    }

    /// The undirected edge of a half-edge, or [`NONE`] for a repeated consecutive corner.
    pub fn halfedge_edge(&self, h: u32) -> u32 {
        self.halfedge_edge[h as usize]
    }

    /// Edges used by exactly one face.
    pub fn boundary_edges(&self) -> Vec<usize> {
        (0..self.edge_count())
            .filter(|&e| self.edge_face_count(e) == 1)
            .collect()
    }

    /// Edges used by more than two faces.
    pub fn non_manifold_edges(&self) -> Vec<usize> {
        (0..self.edge_count())
            .filter(|&e| self.edge_face_count(e) > 2)
            .collect()
    }

    /// Number of two-face edges whose faces walk them in the same direction.
    pub fn inconsistent_edges(&self) -> usize {
        (0..self.edge_count())
            .filter(|&e| {
                let h = self.edge_halfedges(e);
                h.len() == 2 && self.halfedge_from(h[0]) == self.halfedge_from(h[1])
            })
            .count()
    }

    /// Whether every edge is used at most once in each direction, which for a manifold mesh
    /// means the faces are consistently oriented.
    pub fn is_consistently_oriented(&self) -> bool {
        (0..self.edge_count()).all(|e| {
            let (mut fwd, mut back) = (0, 0);
            for u in self.edge_uses(e) {
                if u.forward {
                    fwd += 1;
                } else {
                    back += 1;
                }
            }
            fwd <= 1 && back <= 1
        })
    }

    /// For each half-edge, its partner across a manifold edge (the other half-edge of an edge
    /// with exactly two uses), or [`NONE`].
    pub fn manifold_mates(&self) -> Vec<u32> {
        let mut mate = vec![NONE; self.halfedge_count()];
        for e in 0..self.edge_count() {
            if let &[a, b] = self.edge_halfedges(e) {
                mate[a as usize] = b;
                mate[b as usize] = a;
            }
        }
        mate
    }
}

/// A disjoint-set forest with path halving and union by size.
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singleton sets.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// The representative of `x`'s set.
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = self.parent[x as usize];
        }
        x
    }

    /// Joins the sets of `a` and `b`; returns whether they were separate.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        true
    }

    /// Dense labels `0..count` per element (numbered in order of first appearance) and the
    /// number of sets.
    pub fn labels(&mut self) -> (Vec<u32>, usize) {
        let n = self.parent.len();
        let mut label_of_root = vec![NONE; n];
        let mut labels = vec![0; n];
        let mut count = 0u32;
        for i in 0..n as u32 {
            let r = self.find(i);
            if label_of_root[r as usize] == NONE {
                label_of_root[r as usize] = count;
                count += 1;
            }
            labels[i as usize] = label_of_root[r as usize];
        }
        (labels, count as usize)
    }
}

/// Face-connected components: faces sharing an edge are in the same component.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Components {
    /// For each face, its component (numbered in order of the first face of each).
    pub face_component: Vec<u32>,
    /// Number of components.
    pub count: usize,
}

impl Components {
    /// The faces of each component.
    pub fn faces(&self) -> Vec<Vec<u32>> {
        let mut out = vec![Vec::new(); self.count];
        for (f, &c) in self.face_component.iter().enumerate() {
            out[c as usize].push(f as u32);
        }
        out
    }
}

/// Face-connected components of `mesh` (union-find over every edge, manifold or not).
pub fn face_components(mesh: &SurfaceMesh, edges: &EdgeMap) -> Components {
    let mut uf = UnionFind::new(mesh.faces.len());
    for e in 0..edges.edge_count() {
        let hs = edges.edge_halfedges(e);
        let f0 = edges.halfedge_face(hs[0]);
        for &h in &hs[1..] {
            uf.union(f0, edges.halfedge_face(h));
        }
    }
    let (face_component, count) = uf.labels();
    Components {
        face_component,
        count,
    }
}

/// Face fans around vertices: the corners at a vertex that are connected through glued
/// edges incident to that vertex.
#[derive(Clone, Debug)]
pub struct VertexFans {
    /// For each corner (= half-edge id), its fan, numbered globally.
    pub corner_fan: Vec<u32>,
    /// For each fan, the vertex it is around.
    pub fan_vertex: Vec<u32>,
    /// For each vertex, how many fans it has (0 for an unused vertex).
    pub fans_per_vertex: Vec<u32>,
}

/// Groups the corners around each vertex into fans, where two faces are in the same fan at a
/// vertex when they are glued along an edge incident to it. `mate[h]` names the half-edge
/// glued to half-edge `h` (or [`NONE`]); [`EdgeMap::manifold_mates`] glues every manifold
/// edge.
pub fn vertex_fans(mesh: &SurfaceMesh, edges: &EdgeMap, mate: &[u32]) -> VertexFans {
    let n = edges.halfedge_count();
    let mut uf = UnionFind::new(n);
    for h in 0..n as u32 {
        let m = mate[h as usize];
        if m == NONE || m < h {
            continue;
        }
        // Corners of h: its start (vertex from) and the next corner (vertex to).
        let (hf, ht) = (h, edges.halfedge_next(h));
        let (mf, mt) = (m, edges.halfedge_next(m));
        let (va, vb) = (edges.halfedge_from(hf), edges.halfedge_from(ht));
        for (corner, v) in [(hf, va), (ht, vb)] {
            let other = if edges.halfedge_from(mf) == v {
                mf
            } else if edges.halfedge_from(mt) == v {
                mt
            } else {
                continue;
            };
            uf.union(corner, other);
        }
    }
    let mut fan_of_root = vec![NONE; n];
    let mut corner_fan = vec![0u32; n];
    let mut fan_vertex = Vec::new();
    let mut fans_per_vertex = vec![0u32; mesh.positions.len()];
    for c in 0..n as u32 {
        let r = uf.find(c);
        if fan_of_root[r as usize] == NONE {
            fan_of_root[r as usize] = fan_vertex.len() as u32;
            let v = edges.halfedge_from(c);
            fan_vertex.push(v);
            fans_per_vertex[v as usize] += 1;
        }
        corner_fan[c as usize] = fan_of_root[r as usize];
    }
    VertexFans {
        corner_fan,
        fan_vertex,
        fans_per_vertex,
    }
}

/// Vertices around which the faces form more than one fan (joined through manifold edges),
/// e.g. the tip shared by two cones (a bow-tie) or a vertex on a non-manifold edge.
pub fn non_manifold_vertices(mesh: &SurfaceMesh, edges: &EdgeMap) -> Vec<u32> {
    let fans = vertex_fans(mesh, edges, &edges.manifold_mates());
    fans.fans_per_vertex
        .iter()
        .enumerate()
        .filter(|&(_, &k)| k > 1)
        .map(|(v, _)| v as u32)
        .collect()
}

/// Closed loops of boundary edges, each as the vertex sequence of the *hole*: walked against
/// the direction of the faces bordering it, so that a polygon with these corners closes the
/// hole with the orientation of its surroundings.
///
/// Only edges used by exactly one face count. Where a vertex has several outgoing boundary
/// edges the loops are split there; a chain that does not close is not returned.
pub fn boundary_loops(edges: &EdgeMap) -> Vec<Vec<u32>> {
    // Hole edges go opposite to the face: for a boundary half-edge u->v the hole walks v->u.
    let mut out_edges: HashMap<u32, Vec<u32>> = HashMap::new();
    for e in edges.boundary_edges() {
        let h = edges.edge_halfedges(e)[0];
        let (u, v) = (edges.halfedge_from(h), edges.halfedge_to(h));
        out_edges.entry(v).or_default().push(u);
    }
    let mut starts: Vec<u32> = out_edges.keys().copied().collect();
    starts.sort_unstable();
    let mut loops = Vec::new();
    for s in starts {
        while let Some(first) = out_edges.get_mut(&s).and_then(Vec::pop) {
            let mut lp = vec![s];
            let mut cur = first;
            let mut closed = false;
            // Bounded by the number of boundary edges.
            for _ in 0..=edges.halfedge_count() {
                if cur == s {
                    closed = true;
                    break;
                }
                lp.push(cur);
                match out_edges.get_mut(&cur).and_then(Vec::pop) {
                    Some(next) => cur = next,
                    None => break,
                }
            }
            if closed && lp.len() >= 2 {
                loops.push(lp);
            }
        }
    }
    loops
}

/// Signed volume (m³) of each component, by the divergence theorem about a common origin.
pub fn component_volumes(mesh: &SurfaceMesh, components: &Components) -> Vec<f64> {
    let mut vol = vec![0.0; components.count];
    let Some((lo, hi)) = mesh.bounds() else {
        return vol;
    };
    let o = nalgebra::center(&lo, &hi);
    for (t, fi) in mesh.triangles() {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize] - o);
        vol[components.face_component[fi] as usize] += a.dot(&b.cross(&c)) / 6.0;
    }
    vol
}

/// Area (m²) of each component.
pub fn component_areas(mesh: &SurfaceMesh, components: &Components) -> Vec<f64> {
    let mut area = vec![0.0; components.count];
    for (t, fi) in mesh.triangles() {
        area[components.face_component[fi] as usize] += mesh.triangle_area(t);
    }
    area
}

/// The length of the diagonal of the mesh's bounding box in metres (0 for an empty mesh).
pub fn bounds_diagonal(mesh: &SurfaceMesh) -> f64 {
    mesh.bounds().map_or(0.0, |(lo, hi)| (hi - lo).norm())
}

/// Default threshold for [`is_degenerate_face`]: a face whose area is below this fraction of
/// the squared bounding-box diagonal counts as degenerate.
pub const DEFAULT_DEGENERATE_AREA_RATIO: f64 = 1e-14;

/// Whether a face repeats a vertex or has (near) zero area: below `min_area` m².
pub fn is_degenerate_face(mesh: &SurfaceMesh, face: usize, min_area: f64) -> bool {
    let f = &mesh.faces[face];
    for i in 0..f.len() {
        if f[i + 1..].contains(&f[i]) {
            return true;
        }
    }
    polygon_area(&mesh.positions, f) <= min_area
}

/// Area of a (possibly non-planar) polygon: the norm of its vector area, in m².
pub fn polygon_area(positions: &[Point], corners: &[u32]) -> f64 {
    polygon_vector_area(positions, corners).norm()
}

/// Vector area of a polygon (half the sum of cross products about its first corner): its
/// direction is the polygon's normal, its norm the area of a planar polygon.
pub fn polygon_vector_area(positions: &[Point], corners: &[u32]) -> crate::Vector {
    let mut s = crate::Vector::zeros();
    if corners.len() < 3 {
        return s;
    }
    let p0 = positions[corners[0] as usize];
    for w in corners[1..].windows(2) {
        let a = positions[w[0] as usize] - p0;
        let b = positions[w[1] as usize] - p0;
        s += a.cross(&b);
    }
    s * 0.5
}

/// Quality summary of a surface mesh, as reported by `nape-clean` and checked by tests.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshQuality {
    /// Number of vertices.
    pub vertices: usize,
    /// Number of faces (polygons).
    pub faces: usize,
    /// Number of triangles after splitting polygons.
    pub triangles: usize,
    /// No boundary edges.
    pub closed: bool,
    /// No non-manifold edges or vertices.
    pub manifold: bool,
    /// Every edge used at most once in each direction.
    pub consistently_oriented: bool,
    /// Consistently oriented, and every component encloses a positive signed volume.
    pub oriented_outward: bool,
    /// Number of face-connected components.
    pub components: usize,
    /// Signed enclosed volume in m³ (meaningful for closed meshes).
    pub volume_m3: f64,
    /// Surface area in m².
    pub area_m2: f64,
    /// Edges with one face.
    pub boundary_edges: usize,
    /// Closed boundary loops (holes).
    pub boundary_loops: usize,
    /// Edges with more than two faces.
    pub non_manifold_edges: usize,
    /// Vertices with more than one face fan.
    pub non_manifold_vertices: usize,
    /// Faces with a repeated vertex or near-zero area (see [`DEFAULT_DEGENERATE_AREA_RATIO`]).
    pub degenerate_faces: usize,
    /// Pairs of triangles without a shared vertex that intersect (plus pairs sharing one
    /// vertex that cross elsewhere); triangles of the same polygon are never counted.
    pub self_intersections: usize,
    /// Bounding box minimum corner in metres.
    pub bounds_min_m: [f64; 3],
    /// Bounding box maximum corner in metres.
    pub bounds_max_m: [f64; 3],
}

impl MeshQuality {
    /// Whether the mesh is a closed, manifold, outward-oriented surface of positive volume:
    /// what the volume mesher needs.
    pub fn is_watertight_solid(&self) -> bool {
        self.closed && self.manifold && self.oriented_outward && self.volume_m3 > 0.0
    }
}

/// Measures the topology and geometry of `mesh` (see [`MeshQuality`]). Runs in
/// O(n log n); the self-intersection count uses a bounding-volume hierarchy.
pub fn assess(mesh: &SurfaceMesh) -> MeshQuality {
    let edges = EdgeMap::new(mesh);
    let boundary = edges.boundary_edges().len();
    let non_manifold_edges = edges.non_manifold_edges().len();
    let non_manifold_vertices = non_manifold_vertices(mesh, &edges).len();
    let consistently_oriented = edges.is_consistently_oriented();
    let components = face_components(mesh, &edges);
    let volumes = component_volumes(mesh, &components);
    let min_area = DEFAULT_DEGENERATE_AREA_RATIO * bounds_diagonal(mesh).powi(2);
    let degenerate_faces = (0..mesh.faces.len())
        .filter(|&f| is_degenerate_face(mesh, f, min_area))
        .count();
    let (lo, hi) = mesh.bounds().unwrap_or((Point::origin(), Point::origin()));
    MeshQuality {
        vertices: mesh.vertex_count(),
        faces: mesh.face_count(),
        triangles: mesh.faces.iter().map(|f| f.len().saturating_sub(2)).sum(),
        closed: boundary == 0,
        manifold: non_manifold_edges == 0 && non_manifold_vertices == 0,
        consistently_oriented,
        oriented_outward: consistently_oriented
            && !volumes.is_empty()
            && volumes.iter().all(|&v| v > 0.0),
        components: components.count,
        volume_m3: volumes.iter().sum(),
        area_m2: mesh.area(),
        boundary_edges: boundary,
        boundary_loops: boundary_loops(&edges).len(),
        non_manifold_edges,
        non_manifold_vertices,
        degenerate_faces,
        self_intersections: crate::clean::count_self_intersections(mesh),
        bounds_min_m: [lo.x, lo.y, lo.z],
        bounds_max_m: [hi.x, hi.y, hi.z],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Point;

    fn cube() -> SurfaceMesh {
        SurfaceMesh::cuboid(Point::origin(), Point::new(1.0, 1.0, 1.0), "cube")
    }

    #[test]
    fn closed_cube_is_watertight() {
        let q = assess(&cube());
        assert!(q.is_watertight_solid(), "{q:?}");
        assert_eq!(q.components, 1);
        assert_eq!(q.boundary_edges, 0);
        assert_eq!(q.self_intersections, 0);
        assert!((q.volume_m3 - 1.0).abs() < 1e-12);
        let e = EdgeMap::new(&cube());
        assert_eq!(e.edge_count(), 12);
        assert!(e.find_edge(3, 1).is_some());
        assert!(e.find_edge(0, 7).is_none());
    }

    #[test]
    fn open_cube_has_one_boundary_loop_walked_against_the_faces() {
        let mut m = cube();
        m.faces.remove(0); // [0, 2, 3, 1]
        m.face_groups.remove(0);
        let e = EdgeMap::new(&m);
        assert_eq!(e.boundary_edges().len(), 4);
        let loops = boundary_loops(&e);
        assert_eq!(loops.len(), 1);
        let mut l = loops[0].clone();
        let start = l.iter().position(|&v| v == 0).unwrap();
        l.rotate_left(start);
        assert_eq!(l, vec![0, 2, 3, 1]);
        let q = assess(&m);
        assert!(!q.closed);
        assert_eq!(q.boundary_loops, 1);
    }

    #[test]
    fn flipped_face_breaks_orientation() {
        let mut m = cube();
        m.faces[2].reverse();
        let e = EdgeMap::new(&m);
        assert!(!e.is_consistently_oriented());
        assert_eq!(e.inconsistent_edges(), 4);
        assert!(!assess(&m).oriented_outward);
    }

    #[test]
    fn bow_tie_vertex_and_fin_edge_are_found() {
        // Two cubes sharing only vertex 7 of the first (corner (1,1,1)).
        let mut m = cube();
        let mut other = cube();
        for p in &mut other.positions {
            p.coords += crate::Vector::new(1.0, 1.0, 1.0);
        }
        m.append(&other);
        // Vertex 8 of the second cube is at (1,1,1): point it to vertex 7.
        for f in &mut m.faces {
            for i in f.iter_mut() {
                if *i == 8 {
                    *i = 7;
                }
            }
        }
        let e = EdgeMap::new(&m);
        assert_eq!(non_manifold_vertices(&m, &e), vec![7]);
        assert_eq!(face_components(&m, &e).count, 2);
        // A fin: a third face on edge (0, 1).
        m.positions.push(Point::new(0.5, -1.0, 0.0));
        let fin = m.positions.len() as u32 - 1;
        m.push_face(&[0, 1, fin], 0);
        let e = EdgeMap::new(&m);
        assert_eq!(e.non_manifold_edges().len(), 1);
        assert!(!assess(&m).manifold);
    }

    #[test]
    fn union_find_labels_are_dense() {
        let mut uf = UnionFind::new(5);
        uf.union(0, 3);
        uf.union(4, 3);
        let (labels, n) = uf.labels();
        assert_eq!(n, 3);
        assert_eq!(labels, vec![0, 1, 2, 0, 0]);
    }
}
