//! Skin binding (Luo, Pronost & Egges 2013): every skin vertex in the region of interest is tied
//! by one connecting spring to its projection on the anatomically closest body; vertices
//! outside the region are static (carried rigidly by the nearest rigid body).
//!
//! For each vertex the closest point on every body within `max_distance` is a candidate.
//! A candidate is rejected when the skin and body normals disagree by more than
//! `max_normal_angle_deg` (the skin would bind to the far side of a body). When the segment
//! from the vertex to it crosses another body (it would bind through other tissue, e.g. to a
//! vertebra through the trapezius), the vertex binds where the segment first enters that
//! tissue instead, if the surface there faces the skin. Among the candidates the closest
//! wins, a muscle counting `muscle_preference` closer than it is: muscles lie between skin
//! and bone, so a muscle almost as close as a bone is the anatomically closest tissue. A
//! vertex whose every candidate fails binds to the closest skin-facing triangle with nothing
//! in between; only when there is none does it stay unbound (static, listed with the
//! reason). On an FE body the projection is embedded in the cell whose boundary face it lies on (tet: barycentric;
//! wedge and hex: natural coordinates by inverting the cell's map); on a rigid body it is
//! stored in the body frame. The spring's rest length is the vertex-to-anchor distance.

use nalgebra::Vector3;
use nape_mesh::SurfaceMesh;
use nape_volume::embed;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use nape_fit::{NeckRegion, Rule, RuleError};

use crate::anatomy::CleanAnatomy;
use crate::bodies::{Bodies, Body, BodyHit, BodyKind, Point};
use crate::error::BindError;
use crate::stats::DistanceStats;

/// Where skin vertices are bound; outside it they are static.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Region {
    /// Every vertex.
    All,
    /// Vertices with `z_min ≤ z ≤ z_max` (anatomy frame, +z superior), metres.
    Slab {
        /// Lower bound.
        z_min: f64,
        /// Upper bound.
        z_max: f64,
    },
    /// The neck: vertices with `z_min ≤ z ≤ z_max` on the lower side of a plane (anatomy
    /// frame).
    Neck {
        /// Lower bound (under the lowest point of C7), metres.
        z_min: f64,
        /// Upper bound (the mastoid level), metres.
        z_max: f64,
        /// A point of the upper plane, metres.
        plane_point: [f64; 3],
        /// The upper plane's unit normal, pointing out of the region (upwards).
        plane_normal: [f64; 3],
    },
}

impl Region {
    /// The neck as anatomists bound it, within the levels nape-fit encloses: from `below`
    /// under the lowest point of C7 up to the higher mastoid tip, and under the plane
    /// through both mastoid tips and the menton (the lowest point of the chin); `above`
    /// raises both upper bounds. The plane follows the mandible's lower border in front, so
    /// the face (nostrils, lips) stays out while the skin under the chin is in; the scalp
    /// above the mastoid level moves with the skull. The landmarks are nape-fit's anatomy
    /// rules.
    pub fn neck(anatomy: &CleanAnatomy, below: f64, above: f64) -> Result<Region, RuleError> {
        let tissues = anatomy.tissues();
        let levels = NeckRegion::of(&tissues)?;
        let left = Rule::MastoidLeft.find(&tissues)?.point;
        let right = Rule::MastoidRight.find(&tissues)?.point;
        let menton = Rule::Menton.find(&tissues)?.point;
        let mut normal = (left - menton).cross(&(right - menton));
        if normal.z < 0.0 {
            normal = -normal;
        }
        let normal = normal.try_normalize(1e-12).ok_or_else(|| RuleError {
            rule: "neck region",
            message: "the mastoid tips and the menton are collinear".into(),
        })?;
        let point = menton + normal * above;
        Ok(Region::Neck {
            z_min: levels.low - below,
            z_max: levels.high + above,
            plane_point: arr(&point),
            plane_normal: [normal.x, normal.y, normal.z],
        })
    }

    /// Whether `p` is in the region.
    pub fn contains(&self, p: &Point) -> bool {
        match *self {
            Region::All => true,
            Region::Slab { z_min, z_max } => (z_min..=z_max).contains(&p.z),
            Region::Neck {
                z_min,
                z_max,
                plane_point,
                plane_normal,
            } => {
                let d = (p - Point::from(plane_point)).dot(&Vector3::from(plane_normal));
                (z_min..=z_max).contains(&p.z) && d <= 0.0
            }
        }
    }
}

/// Options of the skin binding.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SkinOptions {
    /// Bodies farther than this from a vertex are not candidates, metres.
    pub max_distance: f64,
    /// A muscle counts this much closer than it is, metres.
    pub muscle_preference: f64,
    /// Largest angle between the skin normal and the body normal at the projection, degrees.
    pub max_normal_angle_deg: f64,
    /// Where vertices are bound.
    pub region: Region,
}

impl SkinOptions {
    /// Defaults: 40 mm reach (subcutaneous tissue over the neck is at most ~25 mm thick),
    /// muscles preferred within 5 mm, normals within 80°.
    pub fn new(region: Region) -> Self {
        SkinOptions {
            max_distance: 0.040,
            muscle_preference: 0.005,
            max_normal_angle_deg: 80.0,
            region,
        }
    }
}

/// How a skin vertex is bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BindingKind {
    /// A spring to a point fixed in a rigid body's frame.
    Rigid,
    /// A spring to a point embedded in an FE element.
    Fem,
    /// Not simulated: carried rigidly by `body`.
    Static,
}

/// The binding of one skin vertex (the skin binding file's per-vertex record).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VertexBinding {
    /// Skin vertex index.
    pub vertex: u32,
    /// The body bound to (for `static`: the rigid body that carries the vertex).
    pub body: String,
    /// How it is bound.
    pub kind: BindingKind,
    /// Rigid and static: the anchor in the body frame, metres (static: the vertex itself).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub local: Option<[f64; 3]>,
    /// FEM: the element (cell index in the body's volume mesh).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub element: Option<u32>,
    /// FEM: shape-function weights of the anchor, one per element node (VTK order).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<f64>>,
    /// FEM: the anchor's natural coordinates in the element.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub natural: Option<[f64; 3]>,
    /// The anchor in the anatomy frame at rest, metres.
    pub point: [f64; 3],
    /// Spring rest length: vertex-to-anchor distance, metres (0 for static vertices).
    pub distance_m: f64,
    /// The vertex lies inside the body it is bound to (the skin penetrates it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub inside: bool,
}

/// Why a vertex in the region could not be bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UnboundReason {
    /// No body within the maximum distance.
    NoBodyWithinReach,
    /// Every candidate's normal disagreed with the skin's.
    NormalsDisagree,
    /// Every candidate was behind other tissue.
    Occluded,
    /// The projection could not be embedded in its element.
    EmbeddingFailed,
}

/// A vertex of the region left unbound (made static instead), with the reason.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unbound {
    /// Skin vertex index.
    pub vertex: u32,
    /// Why.
    pub reason: UnboundReason,
}

/// Per-body counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BodyCount {
    /// Body name.
    pub body: String,
    /// Vertices bound to it by a spring.
    pub bound: usize,
    /// Static vertices it carries.
    pub carried: usize,
}

/// Counts of what the guards did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GuardCounts {
    /// Candidates rejected because the normals disagreed.
    pub rejected_normal: usize,
    /// Candidates rejected because other tissue lay between.
    pub rejected_occluded: usize,
    /// Vertices bound to a muscle although a bone was closer.
    pub muscle_preferred: usize,
    /// Bound vertices that lie inside their body.
    pub inside_body: usize,
    /// Vertices bound where the segment to an occluded candidate enters the tissue in
    /// between.
    pub bound_to_occluder: usize,
    /// Vertices bound to the closest skin-facing triangle because every closest point
    /// faced away or lay behind other tissue.
    pub bound_to_facing: usize,
}

impl GuardCounts {
    fn add(&mut self, g: Guards) {
        self.rejected_normal += g.normal;
        self.rejected_occluded += g.occluded;
    }
}

/// The skin binding and its statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SkinBinding {
    /// The region bound.
    pub region: Region,
    /// One record per skin vertex, in vertex order.
    pub vertices: Vec<VertexBinding>,
    /// Region vertices that could not be bound (they are static in `vertices`).
    pub unbound: Vec<Unbound>,
    /// Counts per body.
    pub bodies: Vec<BodyCount>,
    /// What the guards did.
    pub guards: GuardCounts,
    /// Spring rest lengths of bound vertices.
    pub distance: Option<DistanceStats>,
    /// Largest distance between a reconstructed anchor and the surface it was projected
    /// onto, metres.
    pub max_anchor_surface_error_m: f64,
    /// Largest excursion of an FE anchor's natural coordinates outside its element.
    pub max_natural_outside: f64,
}

impl SkinBinding {
    /// Number of bound (spring) vertices.
    pub fn bound(&self) -> usize {
        self.vertices
            .iter()
            .filter(|v| v.kind != BindingKind::Static)
            .count()
    }
}

/// Area-weighted vertex normals.
pub fn vertex_normals(mesh: &SurfaceMesh) -> Vec<Vector3<f64>> {
    let mut n = vec![Vector3::zeros(); mesh.positions.len()];
    for (t, _) in mesh.triangles() {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let fnormal = (b - a).cross(&(c - a));
        for i in t {
            n[i as usize] += fnormal;
        }
    }
    n.into_iter()
        .map(|v| v.try_normalize(0.0).unwrap_or_default())
        .collect()
}

enum Outcome {
    Bound {
        body: usize,
        hit: BodyHit,
        via: Via,
        muscle_preferred: bool,
        guards: Guards,
    },
    Unbound(UnboundReason, Guards),
    Outside,
}

/// How a bound vertex found its anchor.
#[derive(Clone, Copy, Debug)]
enum Via {
    /// The closest point of its body.
    Closest,
    /// Where the segment to a farther candidate enters the tissue in between.
    Occluder,
    /// The closest point on the triangles facing the skin.
    Facing,
}

/// Candidates one vertex rejected.
#[derive(Clone, Copy, Debug, Default)]
struct Guards {
    normal: usize,
    occluded: usize,
}

fn choose(bodies: &Bodies, p: &Point, n: &Vector3<f64>, opts: &SkinOptions) -> Outcome {
    let mut cands: Vec<(f64, usize, BodyHit)> = bodies
        .list
        .iter()
        .enumerate()
        .filter_map(|(i, b)| {
            let h = b.closest_within(p, opts.max_distance)?;
            Some((preferred_distance(b, &h, opts), i, h))
        })
        .collect();
    if cands.is_empty() {
        return Outcome::Unbound(UnboundReason::NoBodyWithinReach, Guards::default());
    }
    cands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let cos_max = opts.max_normal_angle_deg.to_radians().cos();
    let agrees = |normal: &Vector3<f64>| n.dot(normal) >= cos_max;
    let mut guards = Guards::default();
    let closest_bone = cands
        .iter()
        .filter(|c| !bodies.list[c.1].is_fe())
        .map(|c| c.2.distance)
        .reduce(f64::min);
    let bound = |body: usize, hit: BodyHit, via: Via, guards: Guards| Outcome::Bound {
        body,
        muscle_preferred: bodies.list[body].is_fe()
            && closest_bone.is_some_and(|d| d < hit.distance),
        hit,
        via,
        guards,
    };
    for &(_, i, hit) in &cands {
        if !agrees(&hit.normal) {
            guards.normal += 1;
            continue;
        }
        match first_crossing(bodies, p, &hit.point, Some(i)) {
            None => return bound(i, hit, Via::Closest, guards),
            // Other tissue lies between: the first surface the segment meets is the
            // anatomically closest one, if it faces the skin.
            Some((j, entry)) => {
                guards.occluded += 1;
                if agrees(&entry.normal) {
                    return bound(j, entry, Via::Occluder, guards);
                }
            }
        }
    }
    // Every closest point faced away or lay behind other tissue: the closest point on the
    // triangles that face the skin, with nothing in between.
    let facing = bodies
        .list
        .iter()
        .enumerate()
        .filter_map(|(i, b)| {
            let h = b.closest_facing(p, opts.max_distance, agrees)?;
            Some((preferred_distance(b, &h, opts), i, h))
        })
        .filter(|(_, _, h)| first_crossing(bodies, p, &h.point, None).is_none())
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    if let Some((_, i, hit)) = facing {
        return bound(i, hit, Via::Facing, guards);
    }
    let reason = if guards.occluded > 0 {
        UnboundReason::Occluded
    } else {
        UnboundReason::NormalsDisagree
    };
    Outcome::Unbound(reason, guards)
}

/// The distance by which candidates are ranked: muscles count `muscle_preference` closer.
fn preferred_distance(body: &Body, hit: &BodyHit, opts: &SkinOptions) -> f64 {
    hit.distance
        - if body.is_fe() {
            opts.muscle_preference
        } else {
            0.0
        }
}

/// The first body surface the open segment from `p` to `q` crosses (other than body
/// `except`, whose surface `q` lies on), with where.
fn first_crossing(
    bodies: &Bodies,
    p: &Point,
    q: &Point,
    except: Option<usize>,
) -> Option<(usize, BodyHit)> {
    bodies
        .list
        .iter()
        .enumerate()
        .filter(|&(j, _)| Some(j) != except)
        .filter_map(|(j, b)| b.first_crossing(p, q).map(|h| (j, h)))
        .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
}

/// The rigid body that carries a static vertex: the nearest rigid body. Bodies are visited
/// by the distance to their bounds, each searched only within the best distance so far, so
/// a vertex far from the neck (a foot) costs a few box tests rather than full searches.
fn carrier(bodies: &Bodies, p: &Point) -> Option<(usize, f64)> {
    let mut order: Vec<(f64, usize)> = bodies
        .list
        .iter()
        .enumerate()
        .filter(|(_, b)| !b.is_fe())
        .map(|(i, b)| (b.bounds_distance(p), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(usize, f64)> = None;
    for (lower, i) in order {
        let reach = best.map_or(f64::INFINITY, |(_, d)| d);
        if lower > reach {
            break;
        }
        if let Some(h) = bodies.list[i].closest_within(p, reach)
            && best.is_none_or(|(_, d)| h.distance < d)
        {
            best = Some((i, h.distance));
        }
    }
    best
}

fn arr(p: &Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// Binds every vertex of `skin` (anatomy frame, metres) to `bodies`.
pub fn bind_skin(
    skin: &SurfaceMesh,
    bodies: &Bodies,
    opts: &SkinOptions,
) -> Result<SkinBinding, BindError> {
    if !bodies.list.iter().any(|b| !b.is_fe()) {
        return Err(BindError::Check(
            "the anatomy has no rigid body to carry static skin vertices".into(),
        ));
    }
    let normals = vertex_normals(skin);
    let outcomes: Vec<Outcome> = skin
        .positions
        .par_iter()
        .zip(&normals)
        .map(|(p, n)| {
            if opts.region.contains(p) {
                choose(bodies, p, n, opts)
            } else {
                Outcome::Outside
            }
        })
        .collect();
    let mut out = SkinBinding {
        region: opts.region,
        vertices: Vec::with_capacity(skin.positions.len()),
        unbound: Vec::new(),
        bodies: bodies
            .list
            .iter()
            .map(|b| BodyCount {
                body: b.name.clone(),
                ..BodyCount::default()
            })
            .collect(),
        guards: GuardCounts::default(),
        distance: None,
        max_anchor_surface_error_m: 0.0,
        max_natural_outside: 0.0,
    };
    let mut dists = Vec::new();
    for (v, (p, outcome)) in skin.positions.iter().zip(outcomes).enumerate() {
        let v = v as u32;
        let bound = match outcome {
            Outcome::Bound {
                body,
                hit,
                via,
                muscle_preferred,
                guards,
            } => {
                out.guards.add(guards);
                out.guards.muscle_preferred += usize::from(muscle_preferred);
                match via {
                    Via::Closest => {}
                    Via::Occluder => out.guards.bound_to_occluder += 1,
                    Via::Facing => out.guards.bound_to_facing += 1,
                }
                match anchor(&bodies.list[body], v, p, &hit) {
                    Some(rec) => Some((body, rec)),
                    None => {
                        out.unbound.push(Unbound {
                            vertex: v,
                            reason: UnboundReason::EmbeddingFailed,
                        });
                        None
                    }
                }
            }
            Outcome::Unbound(reason, guards) => {
                out.guards.add(guards);
                out.unbound.push(Unbound { vertex: v, reason });
                None
            }
            Outcome::Outside => None,
        };
        let rec = match bound {
            Some((body, rec)) => {
                out.bodies[body].bound += 1;
                out.guards.inside_body += usize::from(rec.inside);
                dists.push(rec.distance_m);
                rec
            }
            None => {
                let (body, _) = carrier(bodies, p).ok_or_else(|| {
                    BindError::Check(format!("skin vertex {v}: no rigid body to carry it"))
                })?;
                out.bodies[body].carried += 1;
                let b = &bodies.list[body];
                VertexBinding {
                    vertex: v,
                    body: b.name.clone(),
                    kind: BindingKind::Static,
                    local: Some(arr(&(p - b.origin()))),
                    element: None,
                    weights: None,
                    natural: None,
                    point: arr(p),
                    distance_m: 0.0,
                    inside: false,
                }
            }
        };
        out.vertices.push(rec);
    }
    out.distance = DistanceStats::of(&dists);
    verify(&mut out, bodies)?;
    Ok(out)
}

/// The anchor record of vertex `v` at `p` bound to `hit` on `body`, or `None` when the
/// projection cannot be embedded in its element.
fn anchor(body: &Body, v: u32, p: &Point, hit: &BodyHit) -> Option<VertexBinding> {
    let inside = (p - hit.point).dot(&hit.normal) < 0.0 && body.contains(p);
    let mut rec = VertexBinding {
        vertex: v,
        body: body.name.clone(),
        kind: BindingKind::Rigid,
        local: None,
        element: None,
        weights: None,
        natural: None,
        point: arr(&hit.point),
        distance_m: (p - hit.point).norm(),
        inside,
    };
    match &body.kind {
        BodyKind::Rigid { origin } => {
            rec.local = Some(arr(&Point::from(hit.point - origin)));
        }
        BodyKind::Fe {
            mesh,
            triangle_cell,
            ..
        } => {
            let cell = triangle_cell[hit.triangle];
            let c = &mesh.cells[cell as usize];
            let nodes = mesh.cell_points(c);
            let e = embed(c.kind, &nodes, &hit.point)?;
            // On a hexahedron or wedge with non-planar quads the triangulated boundary bulges
            // out of the cell; the anchor moves onto the cell's own face.
            let natural = nape_volume::shape::clamp(c.kind, e.natural);
            let q = nape_volume::shape::position(c.kind, &nodes, natural);
            let (w, _) = nape_volume::shape::shape_functions(c.kind, natural);
            rec.kind = BindingKind::Fem;
            rec.element = Some(cell);
            rec.weights = Some(w[..c.kind.node_count()].to_vec());
            rec.natural = Some(natural);
            rec.point = arr(&q);
            rec.distance_m = (p - q).norm();
        }
    }
    Some(rec)
}

/// Largest distance an FE anchor, moved onto its cell's own face, may lie from the
/// triangulated boundary it was projected onto: how far a non-planar quad face bulges from
/// its two triangles, metres.
pub const MAX_FACE_BULGE: f64 = 5e-4;

/// Reconstructs every anchor from what the file stores and measures its distance to the
/// surface it was projected onto: a rigid anchor must lie on it (1e-9 m), an FE anchor inside
/// its element and within [`MAX_FACE_BULGE`] of it.
fn verify(out: &mut SkinBinding, bodies: &Bodies) -> Result<(), BindError> {
    let mut worst_rigid: f64 = 0.0;
    let mut worst_fe: f64 = 0.0;
    let mut outside: f64 = 0.0;
    for rec in out
        .vertices
        .iter()
        .filter(|r| r.kind != BindingKind::Static)
    {
        let Some(body) = bodies.get(&rec.body) else {
            continue;
        };
        let q = reconstruct(body, rec.local, rec.element, rec.weights.as_deref());
        let d = body.closest(&q).map_or(f64::INFINITY, |h| h.distance);
        if let (BodyKind::Fe { mesh, .. }, Some(e), Some(n)) =
            (&body.kind, rec.element, rec.natural)
        {
            worst_fe = worst_fe.max(d);
            let kind = mesh.cells[e as usize].kind;
            outside = outside.max(nape_volume::shape::outside(kind, n));
        } else {
            worst_rigid = worst_rigid.max(d);
        }
    }
    out.max_anchor_surface_error_m = worst_rigid.max(worst_fe);
    out.max_natural_outside = outside;
    if worst_rigid > 1e-9 || worst_fe > MAX_FACE_BULGE || outside > 1e-12 {
        return Err(BindError::Check(format!(
            "an anchor lies off the surface it was projected onto: rigid {worst_rigid:.3e} m \
             (limit 1e-9 m), FE {worst_fe:.3e} m (limit {MAX_FACE_BULGE:e} m), natural \
             coordinates {outside:.3e} outside the element (limit 1e-12)"
        )));
    }
    Ok(())
}

/// The anchor position from a record's stored data: `origin + local` for rigid bodies,
/// `Σ wᵢ xᵢ` over the element's nodes for FE bodies.
pub fn reconstruct(
    body: &Body,
    local: Option<[f64; 3]>,
    element: Option<u32>,
    weights: Option<&[f64]>,
) -> Point {
    match (&body.kind, local, element, weights) {
        (BodyKind::Rigid { origin }, Some(l), _, _) => origin + Vector3::from(l),
        (BodyKind::Fe { mesh, .. }, _, Some(e), Some(w)) => {
            let c = &mesh.cells[e as usize];
            let mut s = Vector3::zeros();
            for (&n, &wi) in c.nodes().iter().zip(w) {
                s += mesh.nodes[n as usize].coords * wi;
            }
            Point::from(s)
        }
        _ => Point::new(f64::NAN, f64::NAN, f64::NAN),
    }
}
