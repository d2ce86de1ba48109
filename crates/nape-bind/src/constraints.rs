//! Soft-constraint node selection (Luo, Pronost & Egges 2013): FE muscle nodes inside or
//! near the bodies a muscle attaches to (the [`AttachmentTable`]) are tied by a spring to
//! their projection on that body's surface, stored in the body frame. Region selectors add
//! or remove nodes. Every muscle must end up constrained at both of its ends.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::attachments::{Action, Attachment, AttachmentTable, Selector};
use crate::bodies::{Bodies, Body, BodyKind, Point};
use crate::error::BindError;
use crate::stats::DistanceStats;

/// One soft constraint (the constraint file's per-node record).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Constraint {
    /// The FE muscle body.
    pub muscle: String,
    /// The node of its volume mesh.
    pub node: u32,
    /// The rigid body it is tied to.
    pub bone: String,
    /// The node's projection on the bone surface, in the bone's frame, metres.
    pub local: [f64; 3],
    /// The same point in the anatomy frame at rest, metres.
    pub point: [f64; 3],
    /// Node-to-projection distance (the spring's rest length), metres.
    pub distance_m: f64,
    /// The node lies inside the bone.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub inside: bool,
}

/// What happened to one muscle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MuscleConstraints {
    /// The muscle body.
    pub muscle: String,
    /// Its node count.
    pub nodes: usize,
    /// Constrained nodes.
    pub constrained: usize,
    /// Constrained nodes per bone.
    pub per_bone: BTreeMap<String, usize>,
    /// Constrained nodes inside their bone.
    pub inside: usize,
    /// Added and removed by selectors.
    pub selected_added: usize,
    /// Removed by selectors.
    pub selected_removed: usize,
    /// Constrained nodes in the first and last quarter of the muscle's length along its
    /// principal axis: both must be non-zero.
    pub ends: [usize; 2],
}

/// The soft constraints of every FE muscle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConstraintSet {
    /// Spring stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// The constraints, muscle by muscle, node order.
    pub constraints: Vec<Constraint>,
    /// Per-muscle summary.
    pub muscles: Vec<MuscleConstraints>,
    /// Rest lengths.
    pub distance: Option<DistanceStats>,
    /// Largest distance between a reconstructed anchor and its bone surface, metres.
    pub max_anchor_surface_error_m: f64,
}

impl ConstraintSet {
    /// Muscles not constrained at both ends.
    pub fn missing_ends(&self) -> Vec<&str> {
        self.muscles
            .iter()
            .filter(|m| m.ends.contains(&0))
            .map(|m| m.muscle.as_str())
            .collect()
    }
}

fn arr(p: &Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// Area-weighted outward normals of an FE body's boundary nodes (zero for interior nodes).
fn boundary_normals(body: &Body) -> Vec<Vector3<f64>> {
    let s = &body.surface;
    let mut n = vec![Vector3::zeros(); s.positions.len()];
    for t in &s.triangles {
        let [a, b, c] = t.map(|i| s.positions[i as usize]);
        let f = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.into_iter()
        .map(|v| v.try_normalize(0.0).unwrap_or_default())
        .collect()
}

fn selects(sel: &Selector, i: usize, p: &Point, n: &Vector3<f64>) -> bool {
    sel.aabb
        .is_none_or(|(lo, hi)| (0..3).all(|k| lo[k] <= p[k] && p[k] <= hi[k]))
        && sel.sphere.is_none_or(|(c, r)| (p - c).norm() <= r)
        && sel
            .normal
            .is_none_or(|(d, a)| n.norm() > 0.0 && n.dot(&d) >= a.cos())
        && sel
            .nodes
            .as_ref()
            .is_none_or(|ids| ids.contains(&(i as u32)))
}

fn applies(sel: &Selector, muscle: &Body) -> bool {
    sel.muscle == muscle.name || sel.muscle == muscle.role.name()
}

/// The closest of `bones` to `p`: `(bone index, distance, projection, inside)`. With a
/// attachment's reach (per bone), only bones within it or containing `p` count.
fn nearest_bone(
    bodies: &Bodies,
    bones: &[usize],
    p: &Point,
    reach: Option<&Attachment>,
) -> Option<(usize, f64, Point, bool)> {
    bones
        .iter()
        .filter_map(|&b| {
            let body = &bodies.list[b];
            let inside = body.contains(p);
            let hit = match reach {
                Some(att) if !inside => body.closest_within(p, att.reach(body.role))?,
                _ => body.closest(p)?,
            };
            Some((b, hit.distance, hit.point, inside))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Chooses the soft-constraint nodes of every FE body in `bodies`.
pub fn select_constraints(
    bodies: &Bodies,
    table: &AttachmentTable,
    selectors: &[Selector],
) -> Result<ConstraintSet, BindError> {
    for sel in selectors {
        if !bodies.list.iter().any(|b| b.is_fe() && applies(sel, b)) {
            return Err(BindError::Check(format!(
                "selector for `{}`: no FE muscle of that name or role",
                sel.muscle
            )));
        }
        if let Some(name) = &sel.body
            && bodies.get(name).is_none_or(|b| b.is_fe())
        {
            return Err(BindError::Check(format!(
                "selector for `{}`: `{name}` is not a rigid body of the anatomy",
                sel.muscle
            )));
        }
    }
    let mut set = ConstraintSet {
        stiffness_n_per_m: table.stiffness,
        constraints: Vec::new(),
        muscles: Vec::new(),
        distance: None,
        max_anchor_surface_error_m: 0.0,
    };
    for muscle in bodies.list.iter().filter(|b| b.is_fe()) {
        let BodyKind::Fe { mesh, .. } = &muscle.kind else {
            continue;
        };
        let att = table.of(muscle.role).ok_or_else(|| {
            BindError::Check(format!(
                "muscle `{}`: the attachment table has no entry for role {}",
                muscle.name, muscle.role
            ))
        })?;
        let bones: Vec<usize> = bodies
            .list
            .iter()
            .enumerate()
            .filter(|(_, b)| !b.is_fe() && att.bodies.contains(&b.role))
            .map(|(i, _)| i)
            .collect();
        if bones.is_empty() {
            return Err(BindError::Check(format!(
                "muscle `{}`: none of its attachment bodies ({}) is in the anatomy",
                muscle.name,
                att.bodies
                    .iter()
                    .map(|r| r.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let normals = boundary_normals(muscle);
        let mut chosen: Vec<Option<(usize, f64, Point, bool)>> = mesh
            .nodes
            .par_iter()
            .map(|p| nearest_bone(bodies, &bones, p, Some(att)))
            .collect();
        let ends = end_masks(&mesh.nodes);
        if att.ends_only {
            for (i, c) in chosen.iter_mut().enumerate() {
                if !(ends[0][i] || ends[1][i]) {
                    *c = None;
                }
            }
        }
        let (mut added, mut removed) = (0, 0);
        for sel in selectors.iter().filter(|s| applies(s, muscle)) {
            let target: Vec<usize> = match &sel.body {
                Some(name) => bodies
                    .list
                    .iter()
                    .position(|b| &b.name == name)
                    .into_iter()
                    .collect(),
                None => bones.clone(),
            };
            for (i, p) in mesh.nodes.iter().enumerate() {
                if !selects(sel, i, p, &normals[i]) {
                    continue;
                }
                match sel.action {
                    Action::Remove => {
                        removed += usize::from(chosen[i].take().is_some());
                    }
                    Action::Add => {
                        added += usize::from(chosen[i].is_none());
                        chosen[i] = nearest_bone(bodies, &target, p, None);
                    }
                }
            }
        }
        let mut summary = MuscleConstraints {
            muscle: muscle.name.clone(),
            nodes: mesh.nodes.len(),
            constrained: 0,
            per_bone: BTreeMap::new(),
            inside: 0,
            selected_added: added,
            selected_removed: removed,
            ends: [0, 0],
        };
        for (i, c) in chosen.into_iter().enumerate() {
            let Some((b, distance, q, inside)) = c else {
                continue;
            };
            let bone = &bodies.list[b];
            summary.constrained += 1;
            *summary.per_bone.entry(bone.name.clone()).or_default() += 1;
            summary.inside += usize::from(inside);
            for (k, mask) in ends.iter().enumerate() {
                summary.ends[k] += usize::from(mask[i]);
            }
            set.constraints.push(Constraint {
                muscle: muscle.name.clone(),
                node: i as u32,
                bone: bone.name.clone(),
                local: arr(&Point::from(q - bone.origin())),
                point: arr(&q),
                distance_m: distance,
                inside,
            });
        }
        set.muscles.push(summary);
    }
    let d: Vec<f64> = set.constraints.iter().map(|c| c.distance_m).collect();
    set.distance = DistanceStats::of(&d);
    let mut worst: f64 = 0.0;
    for c in &set.constraints {
        let Some(bone) = bodies.get(&c.bone) else {
            continue;
        };
        let q = Point::from(Vector3::from(c.local) + bone.origin());
        worst = worst.max(bone.closest(&q).map_or(f64::INFINITY, |h| h.distance));
    }
    set.max_anchor_surface_error_m = worst;
    if worst > 1e-9 {
        return Err(BindError::Check(format!(
            "a constraint anchor lies {worst:.3e} m from its bone surface (limit 1e-9 m)"
        )));
    }
    Ok(set)
}

/// For each node: whether it lies in the first, and in the last, quarter of the node cloud's
/// extent along its principal axis.
fn end_masks(nodes: &[Point]) -> [Vec<bool>; 2] {
    let n = nodes.len().max(1) as f64;
    let c = nodes.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let cov = nodes.iter().fold(Matrix3::zeros(), |a, p| {
        let d = p.coords - c;
        a + d * d.transpose()
    });
    let eig = SymmetricEigen::new(cov);
    let k = eig.eigenvalues.imax();
    let axis = eig.eigenvectors.column(k).into_owned();
    let t: Vec<f64> = nodes.iter().map(|p| (p.coords - c).dot(&axis)).collect();
    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let q = 0.25 * (hi - lo);
    [
        t.iter().map(|&x| x <= lo + q).collect(),
        t.iter().map(|&x| x >= hi - q).collect(),
    ]
}
