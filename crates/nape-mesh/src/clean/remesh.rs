//! Isotropic remeshing of a closed surface toward one target edge length.
//!
//! The incremental scheme of Botsch & Kobbelt ("A remeshing approach to multiresolution
//! modeling", SGP 2004): each round splits edges longer than 4/3 of the target, collapses
//! edges shorter than 4/5 of it, flips edges toward valence 6 and relaxes every vertex in its
//! tangent plane, then projects it back onto the input surface. Sharp edges of the input
//! (faces meeting at more than the feature angle, such as the rim of a clipping cap) are kept:
//! they are never flipped, collapses run only along them, their vertices slide only along
//! them, and corners (where other than two of them meet) never move. Every operation is
//! refused when it would fold a face, so the result stays a closed, consistently oriented
//! 2-manifold when the input is one.
//!
//! TetGen keeps the surface it is given: a surface of needles and slivers (a decimated or
//! clipped scan) yields tetrahedra of the same quality, whatever its radius-edge bound.

use std::collections::HashSet;

use parry3d_f64::math::Vector as PVector;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;
use serde::{Deserialize, Serialize};
use smallvec::SmallVec;

use super::intersect::{count_self_intersections, self_intersecting_faces};
use crate::mesh::{Point, SurfaceMesh, Vector};
use crate::topology::{EdgeMap, non_manifold_vertices};

/// How [`remesh`] rebuilds a surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RemeshTarget {
    /// Target edge length, in metres.
    pub edge_length_m: f64,
    /// Rounds of split, collapse, flip and relaxation (default 10).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// Edges whose two faces' normals differ by more than this angle (degrees) are sharp
    /// features and kept (default 45).
    #[serde(default = "default_feature_angle")]
    pub feature_angle_deg: f64,
}

fn default_iterations() -> usize {
    10
}

fn default_feature_angle() -> f64 {
    45.0
}

impl RemeshTarget {
    /// Checks that the settings are usable.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.edge_length_m.is_finite() && self.edge_length_m > 0.0) {
            return Err(format!(
                "edge_length_m must be a positive length, not {}",
                self.edge_length_m
            ));
        }
        if self.iterations == 0 || self.iterations > 1000 {
            return Err(format!(
                "iterations must be between 1 and 1000, not {}",
                self.iterations
            ));
        }
        if !(self.feature_angle_deg > 0.0 && self.feature_angle_deg < 180.0) {
            return Err(format!(
                "feature_angle_deg must be between 0 and 180, not {}",
                self.feature_angle_deg
            ));
        }
        Ok(())
    }
}

/// What [`remesh`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RemeshReport {
    /// Triangles before.
    pub triangles_before: usize,
    /// Triangles after.
    pub triangles_after: usize,
    /// Vertices after.
    pub vertices_after: usize,
    /// Sharp edges found in the input and kept.
    pub feature_edges: usize,
    /// Corners (vertices where other than two sharp edges meet), never moved.
    pub corners: usize,
    /// Edge splits, collapses and flips performed over all rounds.
    pub splits: usize,
    /// See `splits`.
    pub collapses: usize,
    /// See `splits`.
    pub flips: usize,
    /// Smallest triangle angle before and after, degrees.
    pub min_angle_deg_before: f64,
    /// See `min_angle_deg_before`.
    pub min_angle_deg_after: f64,
    /// Share of triangles with an angle below 20 degrees, before and after.
    pub below_20_deg_before: f64,
    /// See `below_20_deg_before`.
    pub below_20_deg_after: f64,
    /// Mean, smallest and largest edge length after, metres.
    pub mean_edge_m: f64,
    /// See `mean_edge_m`.
    pub min_edge_m: f64,
    /// See `mean_edge_m`.
    pub max_edge_m: f64,
    /// Largest distance from an input vertex to the result, metres (how far the new surface
    /// strays from the old one).
    pub max_deviation_m: f64,
    /// Enclosed volume after relative to before, minus 1.
    pub volume_change: f64,
    /// Vertices held still in some pass because an operation on them made the surface
    /// cross itself (the pass is then redone without them).
    pub refused_for_crossing: usize,
    /// Pairs of triangles that cross, before and after.
    pub self_intersections_before: usize,
    /// See `self_intersections_before`.
    pub self_intersections: usize,
    /// Whether the result is closed (no boundary edges).
    pub closed: bool,
    /// Whether the result is 2-manifold.
    pub manifold: bool,
}

/// Remeshes the triangles of `mesh` isotropically to `target` (see the module
/// documentation). The input should be closed and manifold (what [`super::clean`] produces);
/// edges with other than two faces are treated as features and left alone. Every triangle
/// takes the group of the input's first face. The report gives angle and edge statistics
/// before and after, and how far the result strays from the input.
pub fn remesh(mesh: &mut SurfaceMesh, target: &RemeshTarget) -> RemeshReport {
    let tris: Vec<[u32; 3]> = mesh.triangles().map(|(t, _)| t).collect();
    let mut report = RemeshReport {
        triangles_before: tris.len(),
        ..Default::default()
    };
    let (min_before, below_before) = angle_stats(&mesh.positions, &tris);
    report.min_angle_deg_before = min_before;
    report.below_20_deg_before = below_before;
    let volume_before = volume(&mesh.positions, &tris);
    report.self_intersections_before = count_self_intersections(mesh);
    let Some(reference) = Reference::new(&mesh.positions, &tris, target.feature_angle_deg) else {
        return report;
    };
    let mut work = Work::new(mesh.positions.clone(), tris, &reference);
    report.feature_edges = reference.segments.len();
    report.corners = work.kind.iter().filter(|&&k| k == Kind::Corner).count();
    let l = target.edge_length_m;
    for _ in 0..target.iterations {
        let (splits, blocked) =
            work.guarded(|w, blocked| w.split_long_edges(4.0 / 3.0 * l, blocked));
        report.splits += splits;
        report.refused_for_crossing += blocked;
        let (collapses, blocked) = work
            .guarded(|w, blocked| w.collapse_short_edges(4.0 / 5.0 * l, 4.0 / 3.0 * l, blocked));
        report.collapses += collapses;
        report.refused_for_crossing += blocked;
        let (flips, blocked) = work.guarded(|w, blocked| w.flip_to_valence_six(blocked));
        report.flips += flips;
        report.refused_for_crossing += blocked;
        let (_, blocked) = work.guarded(|w, blocked| {
            w.relax(&reference, blocked);
            0
        });
        report.refused_for_crossing += blocked;
    }
    let group = mesh.face_groups.first().copied().unwrap_or(0);
    let (positions, tris) = work.into_mesh();
    mesh.positions = positions;
    mesh.faces.clear();
    mesh.face_groups.clear();
    for t in &tris {
        mesh.push_face(t, group);
    }
    report.triangles_after = tris.len();
    report.vertices_after = mesh.positions.len();
    let (min_after, below_after) = angle_stats(&mesh.positions, &tris);
    report.min_angle_deg_after = min_after;
    report.below_20_deg_after = below_after;
    let lengths: Vec<f64> = unique_edges(&tris)
        .iter()
        .map(|&(a, b)| (mesh.positions[a as usize] - mesh.positions[b as usize]).norm())
        .collect();
    report.mean_edge_m = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
    report.min_edge_m = lengths.iter().copied().fold(f64::INFINITY, f64::min);
    report.max_edge_m = lengths.iter().copied().fold(0.0, f64::max);
    if let Some(result) = trimesh(&mesh.positions, &tris) {
        report.max_deviation_m = reference
            .points
            .iter()
            .map(|p| {
                let q = result.project_local_point(to_p(p), false).point;
                (from_p(q) - p).norm()
            })
            .fold(0.0, f64::max);
    }
    report.volume_change = volume(&mesh.positions, &tris) / volume_before - 1.0;
    report.self_intersections = count_self_intersections(mesh);
    let edges = EdgeMap::new(mesh);
    report.closed = edges.boundary_edges().is_empty();
    report.manifold =
        edges.non_manifold_edges().is_empty() && non_manifold_vertices(mesh, &edges).is_empty();
    report
}

/// What a vertex may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// Anywhere on the surface.
    Free,
    /// Along a sharp feature line.
    Feature,
    /// Fixed.
    Corner,
}

/// The input surface that vertices are projected back onto.
struct Reference {
    points: Vec<Point>,
    surface: TriMesh,
    /// Sharp edges of the input, as vertex pairs (smaller index first).
    segments: Vec<(u32, u32)>,
}

impl Reference {
    fn new(points: &[Point], tris: &[[u32; 3]], feature_angle_deg: f64) -> Option<Reference> {
        let surface = trimesh(points, tris)?;
        let cos_feature = feature_angle_deg.to_radians().cos();
        let mut faces_of_edge: std::collections::HashMap<(u32, u32), SmallVec<[usize; 2]>> =
            std::collections::HashMap::new();
        for (f, t) in tris.iter().enumerate() {
            for k in 0..3 {
                faces_of_edge
                    .entry(sorted(t[k], t[(k + 1) % 3]))
                    .or_default()
                    .push(f);
            }
        }
        let normals: Vec<Vector> = tris.iter().map(|t| unit_normal(points, t)).collect();
        let mut segments: Vec<(u32, u32)> = faces_of_edge
            .iter()
            .filter(|(_, faces)| {
                faces.len() != 2 || normals[faces[0]].dot(&normals[faces[1]]) < cos_feature
            })
            .map(|(&e, _)| e)
            .collect();
        segments.sort_unstable();
        prune_open_chains(&mut segments, points.len());
        Some(Reference {
            points: points.to_vec(),
            surface,
            segments,
        })
    }

    /// The closest point of the input surface to `p`.
    fn project(&self, p: &Point) -> Point {
        from_p(self.surface.project_local_point(to_p(p), false).point)
    }

    /// The closest point to `p` on the sharp edges of the input.
    fn project_to_features(&self, p: &Point) -> Point {
        let mut best = *p;
        let mut best_d = f64::INFINITY;
        for &(a, b) in &self.segments {
            let (a, b) = (self.points[a as usize], self.points[b as usize]);
            let ab = b - a;
            let s = ((p - a).dot(&ab) / ab.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            let q = a + ab * s;
            let d = (q - p).norm_squared();
            if d < best_d {
                best_d = d;
                best = q;
            }
        }
        best
    }
}

/// Drops sharp edges that end nowhere (a vertex with one sharp edge), repeatedly: on scanned
/// data they are noise (a crease fading out), and keeping them would pin a corner at each
/// end. Closed feature lines (a clipping cap's rim) and networks between corners stay.
fn prune_open_chains(segments: &mut Vec<(u32, u32)>, vertices: usize) {
    loop {
        let mut degree = vec![0u32; vertices];
        for &(a, b) in segments.iter() {
            degree[a as usize] += 1;
            degree[b as usize] += 1;
        }
        let before = segments.len();
        segments.retain(|&(a, b)| degree[a as usize] > 1 && degree[b as usize] > 1);
        if segments.len() == before {
            return;
        }
    }
}

/// The mesh being remeshed: triangles with liveness flags and vertex-to-face incidence.
#[derive(Clone)]
struct Work {
    p: Vec<Point>,
    t: Vec<[u32; 3]>,
    alive: Vec<bool>,
    vf: Vec<SmallVec<[u32; 8]>>,
    kind: Vec<Kind>,
    removed: Vec<bool>,
    features: HashSet<(u32, u32)>,
    /// Vertices changed by the pass under way (see [`Work::guarded`]).
    touched: Vec<bool>,
}

/// Smallest cosine between a face's normal before and after an operation.
const MAX_NORMAL_TURN_COS: f64 = 0.5;

/// How often [`Work::guarded`] redoes a pass before giving the pass up.
const MAX_GUARDED_RETRIES: usize = 8;

impl Work {
    fn new(p: Vec<Point>, t: Vec<[u32; 3]>, reference: &Reference) -> Work {
        let n = p.len();
        let mut vf: Vec<SmallVec<[u32; 8]>> = vec![SmallVec::new(); n];
        for (f, tri) in t.iter().enumerate() {
            for &v in tri {
                vf[v as usize].push(f as u32);
            }
        }
        let features: HashSet<(u32, u32)> = reference.segments.iter().copied().collect();
        let mut degree = vec![0usize; n];
        for &(a, b) in &features {
            degree[a as usize] += 1;
            degree[b as usize] += 1;
        }
        let kind = degree
            .iter()
            .map(|&d| match d {
                0 => Kind::Free,
                2 => Kind::Feature,
                _ => Kind::Corner,
            })
            .collect();
        Work {
            alive: vec![true; t.len()],
            removed: vec![false; n],
            p,
            t,
            vf,
            kind,
            features,
            touched: Vec::new(),
        }
    }

    fn edges(&self) -> Vec<(u32, u32)> {
        let tris: Vec<[u32; 3]> = self
            .t
            .iter()
            .zip(&self.alive)
            .filter(|(_, a)| **a)
            .map(|(t, _)| *t)
            .collect();
        unique_edges(&tris)
    }

    fn len(&self, a: u32, b: u32) -> f64 {
        (self.p[a as usize] - self.p[b as usize]).norm()
    }

    /// Faces containing both `a` and `b`.
    fn edge_faces(&self, a: u32, b: u32) -> SmallVec<[u32; 2]> {
        self.vf[a as usize]
            .iter()
            .copied()
            .filter(|&f| self.t[f as usize].contains(&b))
            .collect()
    }

    /// The two faces of edge `a`–`b` as (face with a→b, its third vertex, face with b→a,
    /// its third vertex); none unless the edge has exactly two consistently oriented faces.
    fn edge_pair(&self, a: u32, b: u32) -> Option<(u32, u32, u32, u32)> {
        let faces = self.edge_faces(a, b);
        if faces.len() != 2 {
            return None;
        }
        let (f0, f1) = (faces[0], faces[1]);
        let (d0, c0) = directed(&self.t[f0 as usize], a, b);
        let (d1, c1) = directed(&self.t[f1 as usize], a, b);
        match (d0, d1) {
            (true, false) => Some((f0, c0, f1, c1)),
            (false, true) => Some((f1, c1, f0, c0)),
            _ => None,
        }
    }

    fn neighbours(&self, v: u32) -> SmallVec<[u32; 12]> {
        let mut n: SmallVec<[u32; 12]> = SmallVec::new();
        for &f in &self.vf[v as usize] {
            for &w in &self.t[f as usize] {
                if w != v && !n.contains(&w) {
                    n.push(w);
                }
            }
        }
        n
    }

    fn valence(&self, v: u32) -> usize {
        self.neighbours(v).len()
    }

    fn normal(&self, f: u32) -> Vector {
        unit_normal(&self.p, &self.t[f as usize])
    }

    fn split_long_edges(&mut self, max_len: f64, blocked: &HashSet<u32>) -> usize {
        let mut splits = 0;
        loop {
            let mut long: Vec<(f64, u32, u32)> = self
                .edges()
                .into_iter()
                .map(|(a, b)| (self.len(a, b), a, b))
                .filter(|&(l, a, b)| l > max_len && !blocked.contains(&a) && !blocked.contains(&b))
                .collect();
            if long.is_empty() {
                return splits;
            }
            long.sort_by(|x, y| y.0.total_cmp(&x.0));
            let before = splits;
            for (_, a, b) in long {
                if self.split(a, b) {
                    splits += 1;
                }
            }
            if splits == before {
                return splits;
            }
        }
    }

    fn split(&mut self, a: u32, b: u32) -> bool {
        let Some((f0, c0, f1, c1)) = self.edge_pair(a, b) else {
            return false;
        };
        let m = self.p.len() as u32;
        self.p
            .push(nalgebra::center(&self.p[a as usize], &self.p[b as usize]));
        self.removed.push(false);
        self.touched.push(true);
        for v in [a, b, c0, c1] {
            self.touched[v as usize] = true;
        }
        self.vf.push(SmallVec::new());
        let on_feature = self.features.remove(&sorted(a, b));
        self.kind.push(if on_feature {
            Kind::Feature
        } else {
            Kind::Free
        });
        if on_feature {
            self.features.insert(sorted(a, m));
            self.features.insert(sorted(m, b));
        }
        // f0 = (a, b, c0) → (a, m, c0) + (m, b, c0); f1 = (b, a, c1) → (b, m, c1) + (m, a, c1).
        for (f, u, v, c) in [(f0, a, b, c0), (f1, b, a, c1)] {
            self.t[f as usize] = [u, m, c];
            let g = self.t.len() as u32;
            self.t.push([m, v, c]);
            self.alive.push(true);
            self.vf[v as usize].retain(|x| *x != f);
            self.vf[v as usize].push(g);
            self.vf[c as usize].push(g);
            self.vf[m as usize].push(f);
            self.vf[m as usize].push(g);
        }
        true
    }

    fn collapse_short_edges(
        &mut self,
        min_len: f64,
        max_len: f64,
        blocked: &HashSet<u32>,
    ) -> usize {
        let mut short: Vec<(f64, u32, u32)> = self
            .edges()
            .into_iter()
            .map(|(a, b)| (self.len(a, b), a, b))
            .filter(|&(l, _, _)| l < min_len)
            .collect();
        short.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut collapses = 0;
        for (_, a, b) in short {
            if self.removed[a as usize]
                || self.removed[b as usize]
                || blocked.contains(&a)
                || blocked.contains(&b)
            {
                continue;
            }
            if self.len(a, b) < min_len && self.collapse(a, b, max_len) {
                collapses += 1;
            }
        }
        collapses
    }

    /// Merges the edge `a`–`b` into one vertex when that keeps the mesh manifold, its
    /// features and its faces' orientation, and makes no edge longer than `max_len`.
    fn collapse(&mut self, a: u32, b: u32, max_len: f64) -> bool {
        let (ka, kb) = (self.kind[a as usize], self.kind[b as usize]);
        let is_feature = self.features.contains(&sorted(a, b));
        // (kept, removed, new position of the kept vertex)
        let (keep, gone, q) = match ka.cmp(&kb) {
            _ if ka == Kind::Corner && kb == Kind::Corner => return false,
            std::cmp::Ordering::Greater => (a, b, self.p[a as usize]),
            std::cmp::Ordering::Less => (b, a, self.p[b as usize]),
            std::cmp::Ordering::Equal => (
                a,
                b,
                nalgebra::center(&self.p[a as usize], &self.p[b as usize]),
            ),
        };
        // A feature vertex only slides along its own line.
        if self.kind[gone as usize] != Kind::Free && !is_feature {
            return false;
        }
        let Some((f0, c0, f1, c1)) = self.edge_pair(a, b) else {
            return false;
        };
        let (na, nb) = (self.neighbours(a), self.neighbours(b));
        let common = na.iter().filter(|v| nb.contains(v)).count();
        if common != 2 || c0 == c1 || self.valence(c0) <= 3 || self.valence(c1) <= 3 {
            return false;
        }
        if na
            .iter()
            .chain(&nb)
            .any(|&v| v != a && v != b && (self.p[v as usize] - q).norm() > max_len)
        {
            return false;
        }
        // No remaining face of either end may fold or degenerate.
        for &v in &[a, b] {
            for &f in &self.vf[v as usize] {
                if f == f0 || f == f1 {
                    continue;
                }
                let mut moved = self.t[f as usize].map(|w| self.p[w as usize]);
                for (k, &w) in self.t[f as usize].iter().enumerate() {
                    if w == a || w == b {
                        moved[k] = q;
                    }
                }
                let n = (moved[1] - moved[0]).cross(&(moved[2] - moved[0]));
                if n.norm() <= f64::EPSILON * max_len * max_len
                    || n.normalize().dot(&self.normal(f)) < MAX_NORMAL_TURN_COS
                {
                    return false;
                }
            }
        }
        for f in [f0, f1] {
            self.alive[f as usize] = false;
            for &w in &self.t[f as usize] {
                self.vf[w as usize].retain(|x| *x != f);
            }
        }
        let moved: SmallVec<[u32; 8]> = std::mem::take(&mut self.vf[gone as usize]);
        for &f in &moved {
            for w in self.t[f as usize].iter_mut() {
                if *w == gone {
                    *w = keep;
                }
            }
            self.vf[keep as usize].push(f);
        }
        for &v in &(if gone == a { na } else { nb }) {
            if self.features.remove(&sorted(gone, v)) && v != keep {
                self.features.insert(sorted(keep, v));
            }
        }
        self.p[keep as usize] = q;
        self.removed[gone as usize] = true;
        self.touched[keep as usize] = true;
        true
    }

    fn flip_to_valence_six(&mut self, blocked: &HashSet<u32>) -> usize {
        let mut flips = 0;
        for (a, b) in self.edges() {
            if self.features.contains(&sorted(a, b)) || blocked.contains(&a) || blocked.contains(&b)
            {
                continue;
            }
            let Some((f0, c, f1, d)) = self.edge_pair(a, b) else {
                continue;
            };
            if c == d || self.neighbours(c).contains(&d) {
                continue;
            }
            let val = [a, b, c, d].map(|v| self.valence(v) as i64);
            if val[0] <= 3 || val[1] <= 3 {
                continue;
            }
            let dev = |v: u32, val: i64| {
                if self.kind[v as usize] == Kind::Corner {
                    0
                } else {
                    (val - 6).pow(2)
                }
            };
            let before: i64 = (0..4).map(|i| dev([a, b, c, d][i], val[i])).sum();
            let after =
                dev(a, val[0] - 1) + dev(b, val[1] - 1) + dev(c, val[2] + 1) + dev(d, val[3] + 1);
            if after >= before {
                continue;
            }
            // New faces (c, a, d) and (d, b, c) must face the way the old pair did.
            let mean = self.normal(f0) + self.normal(f1);
            let new = [[c, a, d], [d, b, c]];
            if new.iter().any(|t| {
                let n = unit_normal(&self.p, t);
                !n.iter().all(|x| x.is_finite()) || n.dot(&mean.normalize()) < MAX_NORMAL_TURN_COS
            }) {
                continue;
            }
            self.t[f0 as usize] = new[0];
            self.t[f1 as usize] = new[1];
            // f0 loses b and gains d; f1 loses a and gains c.
            self.vf[b as usize].retain(|x| *x != f0);
            self.vf[a as usize].retain(|x| *x != f1);
            self.vf[d as usize].push(f0);
            self.vf[c as usize].push(f1);
            for v in [a, b, c, d] {
                self.touched[v as usize] = true;
            }
            flips += 1;
        }
        flips
    }

    /// Tangential relaxation toward the neighbours' centroid, then back onto the input
    /// (feature vertices along their line, onto the input's sharp edges); a vertex whose
    /// move would fold one of its faces stays.
    fn relax(&mut self, reference: &Reference, blocked: &HashSet<u32>) {
        let n = self.p.len();
        let mut target = self.p.clone();
        for v in 0..n as u32 {
            let vi = v as usize;
            if self.removed[vi]
                || self.kind[vi] == Kind::Corner
                || self.vf[vi].is_empty()
                || blocked.contains(&v)
            {
                continue;
            }
            let p = self.p[vi];
            if self.kind[vi] == Kind::Feature {
                let line: SmallVec<[u32; 2]> = self
                    .neighbours(v)
                    .into_iter()
                    .filter(|&w| self.features.contains(&sorted(v, w)))
                    .collect();
                if line.len() != 2 {
                    continue;
                }
                let c = nalgebra::center(&self.p[line[0] as usize], &self.p[line[1] as usize]);
                target[vi] = reference.project_to_features(&nalgebra::center(&p, &c));
            } else {
                let nb = self.neighbours(v);
                let c = nb
                    .iter()
                    .fold(Vector::zeros(), |s, &w| s + self.p[w as usize].coords)
                    / nb.len() as f64;
                let normal = self.vf[vi]
                    .iter()
                    .fold(Vector::zeros(), |s, &f| s + self.normal(f))
                    .normalize();
                let d = c - p.coords;
                let tangential = d - normal * normal.dot(&d);
                target[vi] = reference.project(&(p + tangential * 0.5));
            }
        }
        for (v, &goal) in target.iter().enumerate() {
            if goal == self.p[v] {
                continue;
            }
            let folds = self.vf[v].iter().any(|&f| {
                let old = self.normal(f);
                let moved = self.t[f as usize].map(|w| {
                    if w as usize == v {
                        goal
                    } else {
                        self.p[w as usize]
                    }
                });
                let n = unit_normal(&moved, &[0, 1, 2]);
                !n.iter().all(|x| x.is_finite()) || n.dot(&old) < MAX_NORMAL_TURN_COS
            });
            if !folds {
                self.p[v] = goal;
                self.touched[v] = true;
            }
        }
    }

    /// Runs `pass` (which skips operations on the blocked vertices and marks the vertices it
    /// changes in `touched`); when the result crosses itself at a changed vertex, starts
    /// again from the state before with those vertices blocked. Returns the pass's count and
    /// how many vertices were blocked. Crossings the pass did not cause are left alone.
    fn guarded(
        &mut self,
        mut pass: impl FnMut(&mut Work, &HashSet<u32>) -> usize,
    ) -> (usize, usize) {
        let snapshot = self.clone();
        let mut blocked = HashSet::new();
        for _ in 0..MAX_GUARDED_RETRIES {
            self.touched = vec![false; self.p.len()];
            let count = pass(self, &blocked);
            let crossing = self.touched_crossing_vertices();
            if crossing.is_empty() {
                return (count, blocked.len());
            }
            blocked.extend(crossing);
            *self = snapshot.clone();
        }
        (0, blocked.len())
    }

    /// Vertices marked in `touched` that belong to a triangle crossing another one.
    fn touched_crossing_vertices(&self) -> Vec<u32> {
        let live: Vec<u32> = (0..self.t.len() as u32)
            .filter(|&f| self.alive[f as usize])
            .collect();
        let mut mesh = SurfaceMesh::new();
        mesh.positions = self.p.clone();
        for &f in &live {
            mesh.push_face(&self.t[f as usize], 0);
        }
        let mut out = Vec::new();
        for (i, j) in self_intersecting_faces(&mesh) {
            for f in [live[i as usize], live[j as usize]] {
                out.extend(
                    self.t[f as usize]
                        .iter()
                        .copied()
                        .filter(|&v| self.touched.get(v as usize) == Some(&true)),
                );
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The live triangles over the live vertices, renumbered.
    fn into_mesh(self) -> (Vec<Point>, Vec<[u32; 3]>) {
        let mut index = vec![u32::MAX; self.p.len()];
        let mut positions = Vec::new();
        let mut tris = Vec::new();
        for (t, _) in self.t.iter().zip(&self.alive).filter(|(_, a)| **a) {
            tris.push(t.map(|v| {
                let slot = &mut index[v as usize];
                if *slot == u32::MAX {
                    *slot = positions.len() as u32;
                    positions.push(self.p[v as usize]);
                }
                *slot
            }));
        }
        (positions, tris)
    }
}

/// Whether `tri` runs a→b (else b→a), and its third vertex.
fn directed(tri: &[u32; 3], a: u32, b: u32) -> (bool, u32) {
    let k = tri.iter().position(|&v| v == a).unwrap_or(0);
    let next = tri[(k + 1) % 3];
    let third = tri.iter().copied().find(|&v| v != a && v != b).unwrap_or(a);
    (next == b, third)
}

fn sorted(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

fn unique_edges(tris: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = tris
        .iter()
        .flat_map(|t| (0..3).map(move |k| sorted(t[k], t[(k + 1) % 3])))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

fn unit_normal(p: &[Point], t: &[u32; 3]) -> Vector {
    let [a, b, c] = t.map(|v| p[v as usize]);
    (b - a).cross(&(c - a)).normalize()
}

fn volume(p: &[Point], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| p[v as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

/// Smallest angle (degrees) and the share of triangles with an angle below 20 degrees.
fn angle_stats(p: &[Point], tris: &[[u32; 3]]) -> (f64, f64) {
    let mut min = 180.0f64;
    let mut below = 0usize;
    for t in tris {
        let [a, b, c] = t.map(|v| p[v as usize]);
        let angle = |o: Point, u: Point, w: Point| {
            let (x, y) = (u - o, w - o);
            x.angle(&y).to_degrees()
        };
        let m = angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b));
        if m.is_finite() {
            min = min.min(m);
        }
        if m.is_nan() || m < 20.0 {
            below += 1;
        }
    }
    (min, below as f64 / tris.len().max(1) as f64)
}

fn to_p(p: &Point) -> PVector {
    PVector::new(p.x, p.y, p.z)
}

fn from_p(p: PVector) -> Point {
    Point::new(p.x, p.y, p.z)
}

fn trimesh(points: &[Point], tris: &[[u32; 3]]) -> Option<TriMesh> {
    TriMesh::new(points.iter().map(to_p).collect(), tris.to_vec()).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::assess;

    fn target(l: f64) -> RemeshTarget {
        RemeshTarget {
            edge_length_m: l,
            iterations: 10,
            feature_angle_deg: 45.0,
        }
    }

    #[test]
    fn a_coarse_box_becomes_even_triangles_and_keeps_its_edges_and_volume() {
        let mut mesh = SurfaceMesh::cuboid(
            Point::new(0.0, 0.0, 0.0),
            Point::new(0.04, 0.02, 0.01),
            "box",
        );
        let r = remesh(&mut mesh, &target(0.003));
        assert_eq!((r.feature_edges, r.corners), (12, 8), "{r:?}");
        assert!(r.closed && r.manifold, "{r:?}");
        assert!(r.triangles_after > 200, "{r:?}");
        assert!(
            r.min_angle_deg_after > 15.0 && r.below_20_deg_after < 0.01,
            "{r:?}"
        );
        assert!(
            r.volume_change.abs() < 1e-9,
            "a box's faces are planar: {r:?}"
        );
        assert!((0.0025..0.0035).contains(&r.mean_edge_m), "{r:?}");
        let q = assess(&mesh);
        assert!(q.is_watertight_solid(), "{q:?}");
        // The eight corners stay where they were.
        for corner in [[0.0, 0.0, 0.0], [0.04, 0.02, 0.01], [0.04, 0.0, 0.01]] {
            let c = Point::from(corner);
            assert!(
                mesh.positions.iter().any(|p| (p - c).norm() < 1e-12),
                "{corner:?}"
            );
        }
    }

    #[test]
    fn a_sheet_thinner_than_the_target_length_stays_a_closed_uncrossed_solid() {
        // 2 mm thick, remeshed at 5 mm: edges across the thickness cannot be collapsed or
        // flipped through the other side.
        let mut mesh = SurfaceMesh::cuboid(
            Point::new(0.0, 0.0, 0.0),
            Point::new(0.06, 0.03, 0.002),
            "sheet",
        );
        let r = remesh(&mut mesh, &target(0.005));
        assert!(r.closed && r.manifold, "{r:?}");
        assert_eq!(
            (r.self_intersections, r.feature_edges, r.corners),
            (0, 12, 8),
            "{r:?}"
        );
        assert!(r.volume_change.abs() < 1e-9, "{r:?}");
        assert!(count_self_intersections(&mesh) == 0);
        assert!(r.triangles_after > 100, "{r:?}");
    }

    #[test]
    fn a_sphere_is_resampled_onto_itself() {
        let mut mesh = SurfaceMesh::icosphere(Point::origin(), 0.05, 1, "ball");
        let r = remesh(&mut mesh, &target(0.008));
        assert!(r.closed && r.manifold, "{r:?}");
        assert_eq!(r.feature_edges, 0, "{r:?}");
        assert!(r.min_angle_deg_after > 30.0, "{r:?}");
        // Projected onto the coarse input: every vertex lies on it, so inside the sphere.
        for p in &mesh.positions {
            assert!(p.coords.norm() <= 0.05 + 1e-12);
        }
    }
}
