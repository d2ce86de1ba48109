//! Ray-cast hexahedral extrusion of a muscle surface, after Luo, Pronost & Egges (2013):
//! take the faces whose vertex normals are nearly parallel, cast a ray inward from each of
//! their vertices along the inverted vertex normal, and place inner nodes along it at a fixed
//! offset in a number of segments.
//!
//! Our surfaces are triangle meshes, so adjacent selected triangles are paired into good
//! quads (which become hexahedra) and the rest become wedges. Guards against real meshes:
//! - each ray is cast against the muscle's own surface, and the offset is clamped to a
//!   fraction of the local thickness, so no inner node leaves the muscle (and layers grown
//!   from opposite sides do not meet);
//! - every corner's scaled Jacobian must reach a threshold: where it does not, the rays of
//!   the offending element's vertices are turned towards the element's own normal and
//!   shortened (relaxation), and elements still below the threshold after the last
//!   relaxation pass are dropped (and counted in the statistics). No inverted element is
//!   ever returned.
//!
//! A target-element mode decimates the surface first (meshoptimizer's quadric simplifier),
//! searching for the triangle count whose extrusion lands nearest the requested number of
//! elements (the paper reports 91, 90 and 152 hexahedra).

use std::collections::HashMap;

use nalgebra::Vector3;
use nape_mesh::SurfaceMesh;
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::TriMesh;
use serde::Serialize;

use crate::check::check_extrudable_surface;
use crate::error::VolumeError;
use crate::mesh::{Cell, CellKind, Point, VolumeMesh};
use crate::quality::corner_scaled_jacobians;

/// How the extruded triangles are turned into quads (the bases of hexahedra).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QuadStrategy {
    /// Pair adjacent triangles into quads where the quad is convex and near rectangular;
    /// the unpaired triangles become wedges (the surface keeps its vertices).
    #[default]
    PairTriangles,
    /// Split each triangle into three quads at its edge midpoints and centroid: every element
    /// is a hexahedron (three per triangle), on a surface with added vertices.
    SplitTriangles,
}

/// Options for [`extrude`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExtrudeOptions {
    /// Inward offset of the innermost nodes in metres (paper: 2.5 mm).
    pub offset_m: f64,
    /// Number of element layers along each ray (paper: 1).
    pub segments: u32,
    /// A face is extruded when the angles between its vertex normals, and between each
    /// vertex normal and the face normal, are at most this (degrees).
    pub normal_angle_deg: f64,
    /// The offset at a vertex is at most this fraction of the local thickness (the distance
    /// along the inward ray to the far side of the surface).
    pub max_thickness_fraction: f64,
    /// Every corner's scaled Jacobian must be at least this (in (0, 1)); elements below it
    /// after relaxation are dropped.
    pub min_scaled_jacobian: f64,
    /// Two triangles make a quad when each quad corner angle is within this many degrees of
    /// 90°.
    pub quad_angle_tolerance_deg: f64,
    /// How the triangles become quads.
    pub quads: QuadStrategy,
    /// Maximum number of relaxation passes.
    pub relax_iterations: u32,
    /// Decimate the surface first so that the element count lands near this number.
    pub target_elements: Option<usize>,
    /// The body id given to every element.
    pub body: i32,
}

impl Default for ExtrudeOptions {
    fn default() -> Self {
        ExtrudeOptions {
            offset_m: 2.5e-3,
            segments: 1,
            normal_angle_deg: 30.0,
            max_thickness_fraction: 0.45,
            min_scaled_jacobian: 0.1,
            quad_angle_tolerance_deg: 60.0,
            quads: QuadStrategy::PairTriangles,
            relax_iterations: 30,
            target_elements: None,
            body: 0,
        }
    }
}

impl ExtrudeOptions {
    fn validate(&self) -> Result<(), VolumeError> {
        let bad = |m: String| Err(VolumeError::InvalidOption(m));
        if !(self.offset_m.is_finite() && self.offset_m > 0.0) {
            return bad(format!("offset must be positive, got {} m", self.offset_m));
        }
        if self.segments == 0 || self.segments > 64 {
            return bad(format!(
                "segments must be between 1 and 64, got {}",
                self.segments
            ));
        }
        if !(self.normal_angle_deg > 0.0 && self.normal_angle_deg < 90.0) {
            return bad(format!(
                "normal angle must be in (0, 90) degrees, got {}",
                self.normal_angle_deg
            ));
        }
        if !(self.max_thickness_fraction > 0.0 && self.max_thickness_fraction < 1.0) {
            return bad(format!(
                "thickness fraction must be in (0, 1), got {}",
                self.max_thickness_fraction
            ));
        }
        if !(self.min_scaled_jacobian > 0.0 && self.min_scaled_jacobian < 1.0) {
            return bad(format!(
                "minimum scaled Jacobian must be in (0, 1), got {}",
                self.min_scaled_jacobian
            ));
        }
        if !(self.quad_angle_tolerance_deg >= 0.0 && self.quad_angle_tolerance_deg < 90.0) {
            return bad(format!(
                "quad angle tolerance must be in [0, 90) degrees, got {}",
                self.quad_angle_tolerance_deg
            ));
        }
        if self.target_elements == Some(0) {
            return bad("target element count must be positive".into());
        }
        Ok(())
    }
}

/// What the extrusion did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ExtrudeStats {
    /// Triangles of the input surface.
    pub input_triangles: usize,
    /// Triangles of the surface that was extruded (after decimation, if any).
    pub surface_triangles: usize,
    /// Faces left out because they touch a self-intersection, a pinched (non-manifold)
    /// vertex, or are degenerate.
    pub excluded_faces: usize,
    /// Faces whose vertex normals passed the angle test.
    pub selected_faces: usize,
    /// Quads formed from pairs of selected triangles.
    pub quads: usize,
    /// Selected triangles left unpaired (each becomes wedges).
    pub single_triangles: usize,
    /// Rays whose offset was clamped by the local thickness.
    pub clamped_rays: usize,
    /// Rays that found no far side (their faces were skipped).
    pub missed_rays: usize,
    /// Vertices whose ray the relaxation changed.
    pub relaxed_vertices: usize,
    /// Relaxation passes run.
    pub relax_passes: u32,
    /// Elements dropped because their surface face alone is too poor (an extrusion straight
    /// along the face normal would stay below the scaled-Jacobian threshold).
    pub dropped_poor_faces: usize,
    /// Elements dropped because relaxation did not lift them above the threshold.
    pub dropped_elements: usize,
    /// Smallest, mean and largest offset used, in metres.
    pub offset_min_m: f64,
    /// Mean offset in metres.
    pub offset_mean_m: f64,
    /// Largest offset in metres.
    pub offset_max_m: f64,
    /// In target mode: the (surface triangles, elements) of every decimation level tried.
    pub decimation_trials: Vec<(usize, usize)>,
}

/// The result of [`extrude`].
#[derive(Clone, Debug)]
pub struct ExtrudeOutcome {
    /// The hex/wedge mesh (VTK order, every corner's scaled Jacobian at least the
    /// threshold). Region ids are layer indices (0 = outermost).
    pub mesh: VolumeMesh,
    /// The surface that was extruded (the input, or its decimation in target mode).
    pub surface: SurfaceMesh,
    /// What happened.
    pub stats: ExtrudeStats,
}

/// Extrudes `surface` inward into hexahedra and wedges (see the module docs).
///
/// The surface must be a closed, manifold, outward-oriented, non-self-intersecting surface
/// in metres (a `nape-clean` output); polygons are triangulated first.
pub fn extrude(
    surface: &SurfaceMesh,
    opts: &ExtrudeOptions,
) -> Result<ExtrudeOutcome, VolumeError> {
    opts.validate()?;
    let tri = surface.triangulated();
    let checked = check_extrudable_surface(&tri)?;
    let Some(target) = opts.target_elements else {
        let (mesh, mut stats) = extrude_once(&tri, &checked.excluded, opts)?;
        stats.input_triangles = tri.face_count();
        return Ok(ExtrudeOutcome {
            mesh,
            surface: tri,
            stats,
        });
    };

    // Target mode: multiplicative search on the decimated triangle count, keeping the level
    // whose element count is nearest the target.
    let n = tri.face_count();
    let mut trials: Vec<(usize, usize)> = Vec::new();
    let mut best: Option<(usize, ExtrudeOutcome)> = None;
    let mut last_error = None;
    let mut t = (target * 3).clamp(8, n);
    let mut lo: Option<(usize, usize)> = None;
    let mut hi: Option<(usize, usize)> = None;
    for _ in 0..24 {
        let Some(dec) = (if t >= n {
            Some(tri.clone())
        } else {
            decimate(&tri, t)
        }) else {
            trials.push((t, 0));
            t = ((t as f64 * 1.15) as usize + 1).min(n);
            continue;
        };
        let tris = dec.face_count();
        if trials.iter().any(|&(s, _)| s == tris) {
            break;
        }
        // A decimation level that breaks the surface (opens or folds it) is skipped.
        let result =
            check_extrudable_surface(&dec).and_then(|c| extrude_once(&dec, &c.excluded, opts));
        let elements = match result {
            Ok((mesh, stats)) => {
                let e = mesh.cells.len();
                let miss = e.abs_diff(target);
                if best.as_ref().is_none_or(|(m, _)| miss < *m) {
                    best = Some((
                        miss,
                        ExtrudeOutcome {
                            mesh,
                            surface: dec,
                            stats,
                        },
                    ));
                }
                e
            }
            Err(e) => {
                last_error = Some(e);
                0
            }
        };
        trials.push((tris, elements));
        if elements.abs_diff(target) * 50 <= target {
            break;
        }
        // Bracket the target between the finest level below it and the coarsest above it,
        // then interpolate inside the bracket; before that, step multiplicatively.
        if elements > 0 {
            if elements < target && lo.is_none_or(|(lt, _)| tris > lt) {
                lo = Some((tris, elements));
            }
            if elements > target && hi.is_none_or(|(ht, _)| tris < ht) {
                hi = Some((tris, elements));
            }
        }
        let next = match (lo, hi) {
            (Some((lt, le)), Some((ht, he))) => {
                if ht <= lt + 2 {
                    break;
                }
                let f = (target - le) as f64 / (he - le).max(1) as f64;
                ((lt as f64 + f * (ht - lt) as f64).round() as usize).clamp(lt + 1, ht - 1)
            }
            _ if elements == 0 => (tris as f64 * 1.05) as usize + 1,
            _ => (tris as f64 * target as f64 / elements as f64).round() as usize,
        };
        let next = next.clamp(8, n);
        if next == t || (next >= n && t >= n) {
            break;
        }
        t = next;
    }
    let (_, mut out) = best.ok_or_else(|| {
        VolumeError::Extrusion(format!(
            "no decimation level of the {n}-triangle surface gave a valid extrusion{}",
            last_error
                .map(|e| format!(" (last: {e})"))
                .unwrap_or_default()
        ))
    })?;
    out.stats.input_triangles = n;
    out.stats.decimation_trials = trials;
    Ok(out)
}

/// Decimates a triangle surface to about `target` triangles the way `nape-clean` does:
/// [`nape_mesh::clean::clean`] with only a decimation target set, so meshoptimizer's edge
/// collapse is followed by the same repair pass (non-manifold fins and pinches, orientation).
/// Returns `None` when the cleaning fails.
pub fn decimate(tri: &SurfaceMesh, target: usize) -> Option<SurfaceMesh> {
    let profile = nape_mesh::clean::CleanProfile {
        decimate: Some(nape_mesh::clean::DecimateTarget {
            max_faces: Some(target.max(4)),
            max_error_m: None,
            avoid_crossings: false,
        }),
        ..nape_mesh::clean::CleanProfile::default()
    };
    nape_mesh::clean::clean(tri, &profile)
        .ok()
        .map(|(m, _)| m.triangulated())
}

fn to_p(v: Vector3<f64>) -> PVector {
    PVector::new(v.x, v.y, v.z)
}

/// The distance along `dir` from `origin` (on the surface) to the far side of the surface,
/// skipping hits closer than `skip` (the faces around the origin).
fn thickness(mesh: &TriMesh, origin: &Point, dir: &Vector3<f64>, skip: f64) -> Option<f64> {
    let mut start = 0.0;
    for _ in 0..8 {
        let o = origin.coords + dir * (start + skip);
        let ray = Ray::new(to_p(o), to_p(*dir));
        let toi = mesh.cast_local_ray(&ray, f64::MAX, false)?;
        let t = start + skip + toi;
        if t > 2.0 * skip {
            return Some(t);
        }
        start = t;
    }
    None
}

/// Whether `x` is below `t` or NaN.
fn below(x: f64, t: f64) -> bool {
    x.is_nan() || x < t
}

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The extrusion of one (already checked) triangle surface.
fn extrude_once(
    tri: &SurfaceMesh,
    excluded: &[bool],
    opts: &ExtrudeOptions,
) -> Result<(VolumeMesh, ExtrudeStats), VolumeError> {
    let mut pos: Vec<Point> = tri.positions.clone();
    let faces: Vec<[u32; 3]> = tri.faces.iter().map(|f| [f[0], f[1], f[2]]).collect();
    let mut stats = ExtrudeStats {
        surface_triangles: faces.len(),
        excluded_faces: excluded.iter().filter(|&&e| e).count(),
        ..ExtrudeStats::default()
    };

    // Face normals and angle-weighted vertex normals.
    let face_normals: Vec<Vector3<f64>> = faces
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .unwrap_or_else(Vector3::zeros)
        })
        .collect();
    let mut vn = vec![Vector3::zeros(); pos.len()];
    for (t, n) in faces.iter().zip(&face_normals) {
        for k in 0..3 {
            let p = pos[t[k] as usize];
            let u = pos[t[(k + 1) % 3] as usize] - p;
            let v = pos[t[(k + 2) % 3] as usize] - p;
            let w = u.angle(&v);
            if w.is_finite() {
                vn[t[k] as usize] += n * w;
            }
        }
    }
    let mut vn: Vec<Vector3<f64>> = vn
        .iter()
        .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros))
        .collect();

    // Face selection.
    let limit = opts.normal_angle_deg;
    let selected: Vec<bool> = faces
        .iter()
        .zip(&face_normals)
        .zip(excluded)
        .map(|((t, n), &skip)| {
            !skip
                && n.norm() > 0.5
                && t.iter()
                    .all(|&v| vn[v as usize].norm() > 0.5 && angle(&vn[v as usize], n) <= limit)
                && (0..3).all(|k| angle(&vn[t[k] as usize], &vn[t[(k + 1) % 3] as usize]) <= limit)
        })
        .collect();
    stats.selected_faces = selected.iter().filter(|&&s| s).count();

    let (quads, singles) = match opts.quads {
        QuadStrategy::PairTriangles => pair_triangles(
            &pos,
            &faces,
            &face_normals,
            &selected,
            limit,
            opts.quad_angle_tolerance_deg,
        ),
        QuadStrategy::SplitTriangles => (
            split_triangles(&mut pos, &mut vn, &faces, &selected),
            Vec::new(),
        ),
    };
    stats.quads = quads.len();
    stats.single_triangles = singles.len();

    // Rays: depth per used vertex, clamped by the local thickness.
    let mut used = vec![false; pos.len()];
    for q in &quads {
        q.iter().for_each(|&v| used[v as usize] = true);
    }
    for t in &singles {
        t.iter().for_each(|&v| used[v as usize] = true);
    }
    let diag = tri.bounds().map_or(0.0, |(lo, hi)| (hi - lo).norm());
    let skip = 1e-7 * diag.max(1e-9);
    let trimesh = TriMesh::new(
        tri.positions
            .iter()
            .map(|p| PVector::new(p.x, p.y, p.z))
            .collect(),
        faces.clone(),
    )
    .map_err(|e| VolumeError::Extrusion(format!("cannot build the ray-cast structure: {e:?}")))?;
    let mut dir: Vec<Vector3<f64>> = vn.iter().map(|n| -n).collect();
    let mut depth = vec![0.0f64; pos.len()];
    for v in 0..pos.len() {
        if !used[v] {
            continue;
        }
        match thickness(&trimesh, &pos[v], &dir[v], skip) {
            Some(t) => {
                let cap = opts.max_thickness_fraction * t;
                if cap < opts.offset_m {
                    stats.clamped_rays += 1;
                }
                depth[v] = opts.offset_m.min(cap);
            }
            None => {
                stats.missed_rays += 1;
                depth[v] = 0.0;
            }
        }
    }

    // Elements: (kind, surface vertices of the outer face, layer).
    struct Proto {
        kind: CellKind,
        verts: [u32; 4],
        layer: u32,
    }
    let n_seg = opts.segments;
    let mut protos: Vec<Proto> = Vec::new();
    for q in &quads {
        if q.iter().all(|&v| depth[v as usize] > 0.0) {
            for layer in 0..n_seg {
                protos.push(Proto {
                    kind: CellKind::Hex8,
                    verts: *q,
                    layer,
                });
            }
        }
    }
    for t in &singles {
        if t.iter().all(|&v| depth[v as usize] > 0.0) {
            for layer in 0..n_seg {
                protos.push(Proto {
                    kind: CellKind::Wedge6,
                    verts: [t[0], t[1], t[2], u32::MAX],
                    layer,
                });
            }
        }
    }
    if protos.is_empty() {
        return Err(VolumeError::Extrusion(format!(
            "no face qualifies: {} of {} faces passed the {limit}° normal test and none could be extruded",
            stats.selected_faces,
            faces.len()
        )));
    }

    let node_at = |v: u32, k: u32, dir: &[Vector3<f64>], depth: &[f64]| -> Point {
        let v = v as usize;
        pos[v] + dir[v] * (depth[v] * f64::from(k) / f64::from(n_seg))
    };
    let corner_points = |p: &Proto, dir: &[Vector3<f64>], depth: &[f64]| -> Vec<Point> {
        let (k0, k1) = (p.layer, p.layer + 1);
        match p.kind {
            CellKind::Hex8 => {
                let inner = p.verts.map(|v| node_at(v, k1, dir, depth));
                let outer = p.verts.map(|v| node_at(v, k0, dir, depth));
                inner.into_iter().chain(outer).collect()
            }
            _ => {
                let t = [p.verts[0], p.verts[1], p.verts[2]];
                let outer = t.map(|v| node_at(v, k0, dir, depth));
                let inner = t.map(|v| node_at(v, k1, dir, depth));
                outer.into_iter().chain(inner).collect()
            }
        }
    };
    let proto_normal = |p: &Proto| -> Vector3<f64> {
        let k = if p.kind == CellKind::Hex8 { 4 } else { 3 };
        let mut s = Vector3::zeros();
        for i in 0..k {
            let a = pos[p.verts[i] as usize].coords;
            let b = pos[p.verts[(i + 1) % k] as usize].coords;
            s += a.cross(&b);
        }
        s.try_normalize(0.0).unwrap_or_else(Vector3::zeros)
    };
    let min_sj = |p: &Proto, dir: &[Vector3<f64>], depth: &[f64]| -> f64 {
        corner_scaled_jacobians(p.kind, &corner_points(p, dir, depth))
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    };

    // The best each element can do: its face extruded straight along the face normal.
    // Faces too poor for the threshold are dropped up front; the others are relaxed towards
    // 80 % of that best value (at least the threshold).
    let threshold = opts.min_scaled_jacobian;
    let base_sj: Vec<f64> = protos
        .iter()
        .map(|p| {
            let n = proto_normal(p);
            let k = if p.kind == CellKind::Hex8 { 4 } else { 3 };
            let h = p.verts[..k].iter().map(|&v| depth[v as usize]).sum::<f64>() / k as f64;
            let outer: Vec<Point> = p.verts[..k].iter().map(|&v| pos[v as usize]).collect();
            let inner: Vec<Point> = outer.iter().map(|q| q - n * h).collect();
            let pts: Vec<Point> = if p.kind == CellKind::Hex8 {
                inner.into_iter().chain(outer).collect()
            } else {
                outer.into_iter().chain(inner).collect()
            };
            corner_scaled_jacobians(p.kind, &pts)
                .into_iter()
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let goal: Vec<f64> = base_sj.iter().map(|&b| (0.8 * b).max(threshold)).collect();
    let alive: Vec<bool> = base_sj.iter().map(|&b| b >= threshold).collect();
    stats.dropped_poor_faces = alive.iter().filter(|&&a| !a).count();
    let min_depth: Vec<f64> = depth.iter().map(|d| 0.25 * d).collect();

    // Relaxation: turn the rays of elements below their goal towards the element's normal
    // and shorten them (never below a quarter of the first depth, never past the thickness
    // cap), until every element reaches its goal or the passes run out.
    let mut relaxed = vec![false; pos.len()];
    let mut passes = 0;
    for _ in 0..opts.relax_iterations {
        let bad: Vec<usize> = (0..protos.len())
            .filter(|&i| alive[i] && below(min_sj(&protos[i], &dir, &depth), goal[i]))
            .collect();
        if bad.is_empty() {
            break;
        }
        passes += 1;
        let mut pull: HashMap<u32, Vector3<f64>> = HashMap::new();
        for &i in &bad {
            let p = &protos[i];
            let n = proto_normal(p);
            let k = if p.kind == CellKind::Hex8 { 4 } else { 3 };
            for &v in &p.verts[..k] {
                *pull.entry(v).or_insert_with(Vector3::zeros) += n;
            }
        }
        let mut pulled: Vec<(u32, Vector3<f64>)> = pull.into_iter().collect();
        pulled.sort_by_key(|e| e.0);
        for (v, n) in pulled {
            let v = v as usize;
            relaxed[v] = true;
            let target = -n.try_normalize(0.0).unwrap_or(-dir[v]);
            dir[v] = (dir[v] * 2.0 + target).try_normalize(0.0).unwrap_or(dir[v]);
            depth[v] = (depth[v] * 0.9).max(min_depth[v]);
            if let Some(t) = thickness(&trimesh, &pos[v], &dir[v], skip) {
                depth[v] = depth[v].min(opts.max_thickness_fraction * t);
            }
        }
    }
    stats.relax_passes = passes;
    stats.relaxed_vertices = relaxed.iter().filter(|&&r| r).count();

    // Build the mesh from the elements that reach the threshold.
    let mut mesh = VolumeMesh::default();
    let mut node_index: HashMap<(u32, u32), u32> = HashMap::new();
    let mut offsets: Vec<f64> = Vec::new();
    let mut node = |v: u32, k: u32, mesh: &mut VolumeMesh| -> u32 {
        *node_index.entry((v, k)).or_insert_with(|| {
            mesh.nodes.push(node_at(v, k, &dir, &depth));
            (mesh.nodes.len() - 1) as u32
        })
    };
    for (i, p) in protos.iter().enumerate() {
        if !alive[i] {
            continue;
        }
        if below(min_sj(p, &dir, &depth), threshold) {
            stats.dropped_elements += 1;
            continue;
        }
        let (k0, k1) = (p.layer, p.layer + 1);
        let ids: Vec<u32> = match p.kind {
            CellKind::Hex8 => {
                let inner: Vec<u32> = p.verts.iter().map(|&v| node(v, k1, &mut mesh)).collect();
                let outer: Vec<u32> = p.verts.iter().map(|&v| node(v, k0, &mut mesh)).collect();
                inner.into_iter().chain(outer).collect()
            }
            _ => {
                let t = &p.verts[..3];
                let outer: Vec<u32> = t.iter().map(|&v| node(v, k0, &mut mesh)).collect();
                let inner: Vec<u32> = t.iter().map(|&v| node(v, k1, &mut mesh)).collect();
                outer.into_iter().chain(inner).collect()
            }
        };
        let cell = Cell::new(p.kind, &ids, p.layer as i32, opts.body)
            .ok_or_else(|| VolumeError::Extrusion("internal: wrong node count".into()))?;
        mesh.cells.push(cell);
    }
    for (&(v, k), _) in node_index.iter() {
        if k == 0 {
            offsets.push(depth[v as usize]);
        }
    }
    if mesh.cells.is_empty() {
        return Err(VolumeError::Extrusion(format!(
            "all {} candidate elements stayed below the scaled-Jacobian threshold {threshold}",
            protos.len()
        )));
    }
    stats.offset_min_m = offsets.iter().copied().fold(f64::INFINITY, f64::min);
    stats.offset_max_m = offsets.iter().copied().fold(0.0, f64::max);
    stats.offset_mean_m = offsets.iter().sum::<f64>() / offsets.len().max(1) as f64;
    Ok((mesh, stats))
}

/// Pairs adjacent selected triangles into quads, best (most rectangular) quads first;
/// returns the quads and the selected triangles left unpaired.
fn pair_triangles(
    pos: &[Point],
    faces: &[[u32; 3]],
    face_normals: &[Vector3<f64>],
    selected: &[bool],
    limit: f64,
    tol: f64,
) -> (Vec<[u32; 4]>, Vec<[u32; 3]>) {
    let mut edge_faces: HashMap<(u32, u32), usize> = HashMap::new();
    for (fi, t) in faces.iter().enumerate() {
        for k in 0..3 {
            edge_faces.insert((t[k], t[(k + 1) % 3]), fi);
        }
    }
    let mut candidates: Vec<(f64, usize, usize, [u32; 4])> = Vec::new();
    for (f1, t) in faces.iter().enumerate() {
        if !selected[f1] {
            continue;
        }
        for k in 0..3 {
            let (u, v, w1) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let Some(&f2) = edge_faces.get(&(v, u)) else {
                continue;
            };
            if f2 <= f1 || !selected[f2] {
                continue;
            }
            let Some(&w2) = faces[f2].iter().find(|&&x| x != u && x != v) else {
                continue;
            };
            if angle(&face_normals[f1], &face_normals[f2]) > limit {
                continue;
            }
            let quad = [u, w2, v, w1];
            if let Some(score) = quad_score(pos, &quad, tol) {
                candidates.push((score, f1, f2, quad));
            }
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut paired = vec![false; faces.len()];
    let mut quads: Vec<[u32; 4]> = Vec::new();
    for (_, f1, f2, quad) in candidates {
        if !paired[f1] && !paired[f2] {
            paired[f1] = true;
            paired[f2] = true;
            quads.push(quad);
        }
    }
    let singles: Vec<[u32; 3]> = (0..faces.len())
        .filter(|&f| selected[f] && !paired[f])
        .map(|f| faces[f])
        .collect();
    (quads, singles)
}

/// Splits every selected triangle into three quads (corner, edge midpoint, centroid, edge
/// midpoint), appending the midpoints (shared between neighbours) and centroids to `pos`
/// with interpolated normals in `vn`. Every element then is a hexahedron.
fn split_triangles(
    pos: &mut Vec<Point>,
    vn: &mut Vec<Vector3<f64>>,
    faces: &[[u32; 3]],
    selected: &[bool],
) -> Vec<[u32; 4]> {
    let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
    let mut quads = Vec::new();
    for (f, t) in faces.iter().enumerate() {
        if !selected[f] {
            continue;
        }
        let mut mid = |a: u32, b: u32, pos: &mut Vec<Point>, vn: &mut Vec<Vector3<f64>>| -> u32 {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (pa, pb) = (pos[a as usize], pos[b as usize]);
                pos.push(nalgebra::center(&pa, &pb));
                let n = vn[a as usize] + vn[b as usize];
                vn.push(n.try_normalize(0.0).unwrap_or_else(Vector3::zeros));
                (pos.len() - 1) as u32
            })
        };
        let m = [
            mid(t[0], t[1], pos, vn),
            mid(t[1], t[2], pos, vn),
            mid(t[2], t[0], pos, vn),
        ];
        let [a, b, c] = t.map(|i| pos[i as usize].coords);
        pos.push(Point::from((a + b + c) / 3.0));
        let n = vn[t[0] as usize] + vn[t[1] as usize] + vn[t[2] as usize];
        vn.push(n.try_normalize(0.0).unwrap_or_else(Vector3::zeros));
        let g = (pos.len() - 1) as u32;
        for k in 0..3 {
            quads.push([t[k], m[k], g, m[(k + 2) % 3]]);
        }
    }
    quads
}

/// A quad's score (worst corner angle deviation from 90°, degrees), or `None` if it is not
/// a convex quad within `tol` degrees of rectangular at every corner.
fn quad_score(pos: &[Point], q: &[u32; 4], tol: f64) -> Option<f64> {
    let p = q.map(|i| pos[i as usize]);
    let mut n = Vector3::zeros();
    for i in 0..4 {
        n += p[i].coords.cross(&p[(i + 1) % 4].coords);
    }
    let n = n.try_normalize(0.0)?;
    let mut worst: f64 = 0.0;
    for i in 0..4 {
        let a = p[(i + 3) % 4] - p[i];
        let b = p[(i + 1) % 4] - p[i];
        // Convex: each corner turns the same way as the quad normal.
        if b.cross(&a).dot(&n) <= 0.0 {
            return None;
        }
        worst = worst.max((a.angle(&b).to_degrees() - 90.0).abs());
    }
    (worst <= tol).then_some(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quality::{mesh_quality, summarize};

    /// A UV sphere of radius r at the origin (closed, outward).
    fn sphere(r: f64, rings: usize, segments: usize) -> SurfaceMesh {
        let mut pos = vec![Point::new(0.0, 0.0, r)];
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segments {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
                pos.push(Point::new(
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * th.cos(),
                ));
            }
        }
        pos.push(Point::new(0.0, 0.0, -r));
        let s = segments as u32;
        let ring = |i: u32, j: u32| 1 + i * s + (j % s);
        let south = pos.len() as u32 - 1;
        let mut tris = Vec::new();
        for j in 0..s {
            tris.push([0, ring(0, j), ring(0, j + 1)]);
        }
        for i in 0..(rings as u32 - 2) {
            for j in 0..s {
                tris.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                tris.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            }
        }
        for j in 0..s {
            tris.push([
                south,
                ring(rings as u32 - 2, j + 1),
                ring(rings as u32 - 2, j),
            ]);
        }
        SurfaceMesh::from_triangles(pos, tris, "sphere")
    }

    /// A closed box [0,a]×[0,b]×[0,c] with each face split into n×n quads, as triangles.
    fn box_surface(a: f64, b: f64, c: f64, n: u32) -> SurfaceMesh {
        let mut pos: Vec<Point> = Vec::new();
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut tris = Vec::new();
        let mut vid = |p: Point, pos: &mut Vec<Point>| -> u32 {
            let key = [(p.x * 1e9) as i64, (p.y * 1e9) as i64, (p.z * 1e9) as i64];
            *index.entry(key).or_insert_with(|| {
                pos.push(p);
                (pos.len() - 1) as u32
            })
        };
        let size = [a, b, c];
        // For each axis and side, a grid on that face with outward winding.
        for axis in 0..3 {
            for side in 0..2 {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for i in 0..n {
                    for j in 0..n {
                        let corner = |di: u32, dj: u32| {
                            let mut p = [0.0; 3];
                            p[axis] = size[axis] * side as f64;
                            p[u] = size[u] * f64::from(i + di) / f64::from(n);
                            p[v] = size[v] * f64::from(j + dj) / f64::from(n);
                            Point::new(p[0], p[1], p[2])
                        };
                        let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                        let mut ids: Vec<u32> = q.iter().map(|&p| vid(p, &mut pos)).collect();
                        if side == 0 {
                            ids.reverse();
                        }
                        tris.push([ids[0], ids[1], ids[2]]);
                        tris.push([ids[0], ids[2], ids[3]]);
                    }
                }
            }
        }
        SurfaceMesh::from_triangles(pos, tris, "box")
    }

    #[test]
    fn flat_box_faces_become_hexes_with_the_requested_offset() {
        // 40 × 30 × 20 mm box, 2.5 mm offset: the flat faces' interior grid triangles pair
        // into quads; face-edge vertices have tilted normals and are excluded by the
        // 30° test.
        let s = box_surface(0.04, 0.03, 0.02, 8);
        let out = extrude(&s, &ExtrudeOptions::default()).unwrap();
        let q = mesh_quality(&out.mesh);
        let sum = summarize(&out.mesh, &q);
        assert!(sum.min_scaled_jacobian >= 0.2, "{sum:?}");
        assert_eq!(sum.elements.wedge, 0, "{:?}", out.stats);
        // Interior 6×6 cells of each of the 6 faces.
        assert_eq!(sum.elements.hexahedron, 6 * 36, "{:?}", out.stats);
        // Each hex is a quad of the face grid times 2.5 mm.
        let expected: f64 = 2.0 * 36.0 * (0.04 * 0.03 + 0.04 * 0.02 + 0.03 * 0.02) / 64.0 * 2.5e-3;
        assert!(
            (sum.volume_m3 - expected).abs() < 1e-12,
            "{} vs {expected}",
            sum.volume_m3
        );
        assert!((out.stats.offset_max_m - 2.5e-3).abs() < 1e-12);
        assert_eq!(out.stats.clamped_rays, 0);
    }

    #[test]
    fn split_mode_makes_only_hexes_over_the_same_footprint() {
        let s = box_surface(0.04, 0.03, 0.02, 8);
        let pair = extrude(&s, &ExtrudeOptions::default()).unwrap();
        let opts = ExtrudeOptions {
            quads: QuadStrategy::SplitTriangles,
            ..ExtrudeOptions::default()
        };
        let split = extrude(&s, &opts).unwrap();
        let (a, b) = (
            summarize(&pair.mesh, &mesh_quality(&pair.mesh)),
            summarize(&split.mesh, &mesh_quality(&split.mesh)),
        );
        assert_eq!(b.elements.wedge, 0);
        assert_eq!(b.elements.hexahedron, 3 * split.stats.selected_faces);
        assert_eq!(split.stats.selected_faces, 2 * a.elements.hexahedron);
        assert!((a.volume_m3 - b.volume_m3).abs() < 1e-12 * a.volume_m3.max(1.0));
        // Split right triangles of the 5 × 3.75 mm grid give quads with corners down to
        // about 27° (sin ≈ 0.45).
        assert!(b.min_scaled_jacobian > 0.4, "{b:?}");
    }

    #[test]
    fn thin_parts_clamp_the_offset_and_layers_split_it() {
        // A 4 mm thin plate: a 2.5 mm offset would cross the middle, so it is clamped to
        // 45 % of the thickness (1.8 mm) and split into 3 layers.
        let s = box_surface(0.05, 0.05, 0.004, 10);
        let opts = ExtrudeOptions {
            segments: 3,
            ..ExtrudeOptions::default()
        };
        let out = extrude(&s, &opts).unwrap();
        assert!(out.stats.clamped_rays > 0);
        assert!(
            (out.stats.offset_min_m - 0.45 * 0.004).abs() < 1e-9,
            "{:?}",
            out.stats
        );
        let regions: std::collections::BTreeSet<i32> =
            out.mesh.cells.iter().map(|c| c.region).collect();
        assert_eq!(regions.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
        let sum = summarize(&out.mesh, &mesh_quality(&out.mesh));
        assert!(sum.min_scaled_jacobian >= 0.2);
        // No element grown from the top or bottom face reaches the mid-plane z = 2 mm
        // (elements grown from the side faces lie within 2.5 mm of x or y = 0 or 50 mm).
        let mut capped = 0;
        for c in &out.mesh.cells {
            let p: Vec<Point> = c
                .nodes()
                .iter()
                .map(|&i| out.mesh.nodes[i as usize])
                .collect();
            let on = |x: f64| !(0.003..=0.047).contains(&x);
            if p.iter().any(|q| on(q.x) || on(q.y)) {
                continue;
            }
            capped += 1;
            assert!(
                p.iter().all(|q| q.z < 0.002 - 1e-9) || p.iter().all(|q| q.z > 0.002 + 1e-9),
                "{p:?}"
            );
        }
        assert!(capped > 0);
    }

    #[test]
    fn curved_surfaces_give_valid_elements_and_target_mode_lands_near_the_target() {
        let s = sphere(0.015, 24, 48);
        let out = extrude(&s, &ExtrudeOptions::default()).unwrap();
        let sum = summarize(&out.mesh, &mesh_quality(&out.mesh));
        // The pole triangles have 7.5° corners: their wedges score sin 7.5° / sin 60° = 0.15.
        assert!(sum.min_scaled_jacobian >= 0.1, "{sum:?}");
        assert!(
            sum.elements.hexahedron > 900 && sum.elements.wedge <= 96,
            "{sum:?}"
        );
        assert!(sum.inverted_elements == 0);

        let opts = ExtrudeOptions {
            target_elements: Some(150),
            ..ExtrudeOptions::default()
        };
        let out = extrude(&s, &opts).unwrap();
        let e = out.mesh.cells.len();
        assert!(
            e.abs_diff(150) <= 30,
            "{e} elements, trials {:?}",
            out.stats.decimation_trials
        );
        assert!(out.stats.surface_triangles < s.face_count());
    }

    #[test]
    fn bad_options_are_refused() {
        let s = box_surface(0.01, 0.01, 0.01, 2);
        for o in [
            ExtrudeOptions {
                offset_m: 0.0,
                ..ExtrudeOptions::default()
            },
            ExtrudeOptions {
                segments: 0,
                ..ExtrudeOptions::default()
            },
            ExtrudeOptions {
                normal_angle_deg: 95.0,
                ..ExtrudeOptions::default()
            },
            ExtrudeOptions {
                max_thickness_fraction: 1.0,
                ..ExtrudeOptions::default()
            },
        ] {
            assert!(matches!(
                extrude(&s, &o),
                Err(VolumeError::InvalidOption(_))
            ));
        }
    }
}
