//! Pruning a full model for a scene: what cannot move or lies outside the region goes, and
//! every removal is recorded with its reason.
//!
//! Rules, applied in this order (docs/scenes.md):
//! 1. **Bodies.** A dynamic body moves; the child of a driven joint is driven (kinematic, even
//!    if it was dynamic); a kinematic body moves when its joint to its parent is driven or its
//!    parent moves. Every other body never moves: all of them merge into one static body
//!    `ground` (masses, centres of mass and inertias combined, surfaces concatenated, every
//!    point on them re-expressed in the ground frame), or, if only one, it stays, static.
//! 2. **Joints.** A joint between two bodies that never move goes. On a joint between two
//!    non-dynamic bodies, a degree of freedom the scene does not drive is locked
//!    (`min == max == 0`): neither driven nor free.
//! 3. **FE bodies.** An FE body moves when a constraint spring, crossed spring or actuator ties
//!    it (directly or through other FE bodies) to a moving rigid body. One that cannot move
//!    goes (its rest shape is taken as its equilibrium), as does one with no node inside the
//!    region that is not tied to a dynamic body; their constraint springs go with them.
//! 4. **Actuators and crossed springs** with both ends on things that never move go.
//! 5. **Skin.** A simulated vertex stays simulated when it lies in the region, its carrier
//!    still exists, and its patch of simulated vertices can move (a carrier moves, or a static
//!    neighbour is carried by a moving body); otherwise it becomes static, carried by its
//!    rigid body or fixed in the world. Vertices that are neither simulated, in the region,
//!    nor a neighbour of a simulated one go, with the triangles that use them; epidermal
//!    springs need a simulated end and connecting springs a simulated vertex.
//! 6. Unused anchors go; every index is renumbered.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use nape_format::{
    Anchor, BindingKind, Body, Model, Motion, Pose, Scene, SkinBinding, SpringKind, Springs,
};
use serde::Serialize;

use crate::anchors::Anchors;

/// Model size figures, before and after pruning.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Counts {
    /// Rigid bodies.
    pub bodies: usize,
    /// Of which static.
    pub static_bodies: usize,
    /// Of which kinematic (driven).
    pub kinematic_bodies: usize,
    /// Of which dynamic.
    pub dynamic_bodies: usize,
    /// Joints.
    pub joints: usize,
    /// Joint degrees of freedom locked (`min == max`).
    pub locked_joint_dofs: usize,
    /// Actuators.
    pub actuators: usize,
    /// FE bodies.
    pub fe_bodies: usize,
    /// FE nodes.
    pub fe_nodes: usize,
    /// FE elements.
    pub fe_elements: usize,
    /// Springs per kind.
    pub springs: BTreeMap<String, usize>,
    /// Anchors.
    pub anchors: usize,
    /// Skin vertices.
    pub skin_vertices: usize,
    /// Of which simulated (bound by a connecting spring).
    pub simulated_skin_vertices: usize,
    /// Skin triangles.
    pub skin_triangles: usize,
    /// Degrees of freedom the integrator solves for: 6 per dynamic body, 3 per FE node and
    /// per simulated skin vertex, less the rows of joints that hold a dynamic body (6 minus
    /// the joint's free angles).
    pub dofs: usize,
}

impl Counts {
    /// The figures of `model`.
    pub fn of(model: &Model) -> Counts {
        let motion = |m: Motion| model.bodies.iter().filter(|b| b.motion == m).count();
        let mut springs = BTreeMap::new();
        for k in &model.springs.kind {
            *springs.entry(kind_name(*k)).or_default() += 1;
        }
        let free = |j: &nape_format::Joint| {
            (0..j.kind.dofs())
                .filter(|&d| j.limits[d][0] < j.limits[d][1])
                .count()
        };
        let locked = model.joints.iter().map(|j| j.kind.dofs() - free(j)).sum();
        let dynamic = |b: u32| model.bodies[b as usize].motion == Motion::Dynamic;
        let joint_rows: usize = model
            .joints
            .iter()
            .filter(|j| dynamic(j.parent) || dynamic(j.child))
            .map(|j| 6 - free(j))
            .sum();
        let fe_nodes: usize = model.fe_bodies.iter().map(|f| f.nodes.len()).sum();
        let simulated = model
            .skin
            .bindings
            .iter()
            .filter(|b| b.kind != BindingKind::Static)
            .count();
        Counts {
            bodies: model.bodies.len(),
            static_bodies: motion(Motion::Static),
            kinematic_bodies: motion(Motion::Kinematic),
            dynamic_bodies: motion(Motion::Dynamic),
            joints: model.joints.len(),
            locked_joint_dofs: locked,
            actuators: model.actuators.len(),
            fe_bodies: model.fe_bodies.len(),
            fe_nodes,
            fe_elements: model.fe_bodies.iter().map(|f| f.element_kinds.len()).sum(),
            springs,
            anchors: model.anchors.len(),
            skin_vertices: model.skin.vertices.len(),
            simulated_skin_vertices: simulated,
            skin_triangles: model.skin.triangles.len(),
            dofs: (6 * motion(Motion::Dynamic) + 3 * fe_nodes + 3 * simulated)
                .saturating_sub(joint_rows),
        }
    }
}

/// The name of a spring kind in reports.
pub fn kind_name(k: SpringKind) -> String {
    format!("{k:?}").to_lowercase()
}

/// One thing (or group of things) the pruning removed or changed, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Removal {
    /// `body`, `joint`, `joint_dofs`, `fe_body`, `actuator`, `springs`, `skin_vertices`.
    pub what: String,
    /// Its name, or a summary of the group.
    pub name: String,
    /// How many items.
    pub count: usize,
    /// Why.
    pub reason: String,
}

/// What pruning did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PruneReport {
    /// Every removal or change, in the order of the rules.
    pub changes: Vec<Removal>,
    /// The bodies merged into the static `ground` body (empty if none merged).
    pub merged_into_ground: Vec<String>,
    /// Figures before.
    pub before: Counts,
    /// Figures after.
    pub after: Counts,
}

fn pose_parts(p: &Pose) -> (UnitQuaternion<f64>, Vector3<f64>) {
    let [w, x, y, z] = p.rotation;
    (
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        Vector3::from(p.translation),
    )
}

/// The merged static body and the transform of each merged body's points into its frame.
struct Ground {
    body: Body,
    /// Per merged body index: (rotation, translation) mapping its body-frame points into the
    /// ground frame.
    maps: BTreeMap<usize, (UnitQuaternion<f64>, Vector3<f64>)>,
}

fn merge(model: &Model, members: &[usize]) -> Ground {
    let mut mass = 0.0;
    let mut weighted = Vector3::zeros();
    for &b in members {
        let body = &model.bodies[b];
        let (r, t) = pose_parts(&body.rest_pose);
        weighted += body.mass * (t + r * Vector3::from(body.com));
        mass += body.mass;
    }
    let c = weighted / mass;
    let mut inertia = Matrix3::zeros();
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut maps = BTreeMap::new();
    for &b in members {
        let body = &model.bodies[b];
        let (r, t) = pose_parts(&body.rest_pose);
        let i = body.inertia;
        let local = Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]);
        let rm = r.to_rotation_matrix().into_inner();
        let d = t + r * Vector3::from(body.com) - c;
        inertia += rm * local * rm.transpose()
            + body.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose());
        let offset = vertices.len() as u32;
        let shift = t - c;
        vertices.extend(body.surface_vertices.iter().map(|p| {
            let q = r * Vector3::from(*p) + shift;
            [q.x, q.y, q.z]
        }));
        triangles.extend(
            body.surface_triangles
                .iter()
                .map(|tri| tri.map(|k| k + offset)),
        );
        maps.insert(b, (r, shift));
    }
    let sym = 0.5 * (inertia + inertia.transpose());
    Ground {
        body: Body {
            name: "ground".into(),
            role: "ground".into(),
            motion: Motion::Static,
            mass,
            com: [0.0; 3],
            inertia: [
                sym[(0, 0)],
                sym[(1, 1)],
                sym[(2, 2)],
                sym[(0, 1)],
                sym[(0, 2)],
                sym[(1, 2)],
            ],
            rest_pose: Pose {
                translation: [c.x, c.y, c.z],
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            surface_vertices: vertices,
            surface_triangles: triangles,
        },
        maps,
    }
}

/// Prunes `model` (a full bake) for `scene`, returning the pruned model (carrying the scene)
/// and the report.
pub fn prune(model: &Model, scene: &Scene) -> (Model, PruneReport) {
    let before = Counts::of(model);
    let mut changes = Vec::new();
    let mut change = |what: &str, name: String, count: usize, reason: &str| {
        if count > 0 {
            changes.push(Removal {
                what: what.into(),
                name,
                count,
                reason: reason.into(),
            });
        }
    };
    let nb = model.bodies.len();
    let nj = model.joints.len();

    // 1. Bodies.
    let mut track_of = vec![None; nj];
    for t in &scene.joint_tracks {
        track_of[t.joint as usize] = Some(t);
    }
    let mut motion: Vec<Motion> = model.bodies.iter().map(|b| b.motion).collect();
    for (j, joint) in model.joints.iter().enumerate() {
        if track_of[j].is_some() && motion[joint.child as usize] == Motion::Dynamic {
            motion[joint.child as usize] = Motion::Kinematic;
            change(
                "body",
                model.bodies[joint.child as usize].name.clone(),
                1,
                &format!(
                    "driven by the scene through joint {}: dynamic → kinematic",
                    joint.name
                ),
            );
        }
    }
    let mut moves: Vec<bool> = motion.iter().map(|m| *m == Motion::Dynamic).collect();
    loop {
        let mut changed = false;
        for (j, joint) in model.joints.iter().enumerate() {
            let (p, c) = (joint.parent as usize, joint.child as usize);
            if motion[c] == Motion::Kinematic && !moves[c] && (track_of[j].is_some() || moves[p]) {
                moves[c] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let still: Vec<usize> = (0..nb).filter(|&b| !moves[b]).collect();
    let ground = (still.len() > 1).then(|| merge(model, &still));
    // New body list: the ground where the first still body was, movers in order.
    let mut body_map = vec![0u32; nb];
    let mut bodies = Vec::new();
    let mut ground_index = 0;
    for b in 0..nb {
        if let Some(g) = ground.as_ref().filter(|_| !moves[b]) {
            if b == still[0] {
                ground_index = bodies.len() as u32;
                bodies.push(g.body.clone());
            }
            body_map[b] = ground_index;
            continue;
        }
        body_map[b] = bodies.len() as u32;
        let mut body = model.bodies[b].clone();
        body.motion = if moves[b] { motion[b] } else { Motion::Static };
        bodies.push(body);
    }
    let mut merged_into_ground = Vec::new();
    if ground.is_some() {
        merged_into_ground = still
            .iter()
            .map(|&b| model.bodies[b].name.clone())
            .collect();
        change(
            "body",
            merged_into_ground.join(", "),
            still.len(),
            "never move in this scene (no driven joint below them): merged into the static body `ground`",
        );
    } else if let Some(&b) = still.first()
        && model.bodies[b].motion != Motion::Static
    {
        change(
            "body",
            model.bodies[b].name.clone(),
            1,
            "never moves in this scene: static",
        );
    }
    let map_point = |b: u32, p: [f64; 3]| -> (u32, [f64; 3]) {
        match ground.as_ref().and_then(|g| g.maps.get(&(b as usize))) {
            Some((r, t)) => {
                let q = r * Vector3::from(p) + t;
                (body_map[b as usize], [q.x, q.y, q.z])
            }
            None => (body_map[b as usize], p),
        }
    };
    let map_pose = |b: u32, f: &Pose| -> Pose {
        match ground.as_ref().and_then(|g| g.maps.get(&(b as usize))) {
            Some((r, t)) => {
                let (fr, ft) = pose_parts(f);
                let q = r * ft + t;
                Pose {
                    translation: [q.x, q.y, q.z],
                    rotation: crate::assemble::quaternion_array(&(r * fr)),
                }
            }
            None => *f,
        }
    };

    // 2. Joints.
    let mut joint_map = vec![None; nj];
    let mut joints = Vec::new();
    for (j, joint) in model.joints.iter().enumerate() {
        let (p, c) = (joint.parent as usize, joint.child as usize);
        if !moves[p] && !moves[c] {
            change(
                "joint",
                joint.name.clone(),
                1,
                "both bodies never move in this scene",
            );
            continue;
        }
        let mut out = joint.clone();
        out.parent = body_map[p];
        out.child = body_map[c];
        out.parent_frame = map_pose(joint.parent, &joint.parent_frame);
        out.child_frame = map_pose(joint.child, &joint.child_frame);
        let dynamic = |b: usize| moves[b] && motion[b] == Motion::Dynamic;
        if !dynamic(p) && !dynamic(c) {
            let mut locked = Vec::new();
            for d in 0..joint.kind.dofs() {
                let driven = track_of[j].is_some_and(|t| t.values.iter().any(|v| v[d] != 0.0));
                if !driven && joint.limits[d] != [0.0, 0.0] {
                    out.limits[d] = [0.0, 0.0];
                    locked.push(["x", "y", "z"][d]);
                }
            }
            change(
                "joint_dofs",
                format!("{} ({})", joint.name, locked.join(", ")),
                locked.len(),
                "neither driven by the scene nor free (both bodies are driven or static): locked",
            );
        }
        joint_map[j] = Some(joints.len() as u32);
        joints.push(out);
    }

    // 3. FE bodies: which can move, through constraint springs, crossed springs, actuators.
    let nf = model.fe_bodies.len();
    #[derive(Clone, Copy, PartialEq)]
    enum Part {
        Rigid(usize),
        Fe(usize),
        Other,
    }
    let part = |a: u32| match model.anchors[a as usize] {
        Anchor::Rigid { body, .. } => Part::Rigid(body as usize),
        Anchor::FeElement { fe_body, .. } | Anchor::FeNode { fe_body, .. } => {
            Part::Fe(fe_body as usize)
        }
        _ => Part::Other,
    };
    let mut ties: Vec<[Part; 2]> = model
        .springs
        .kind
        .iter()
        .zip(&model.springs.anchors)
        .filter(|(k, _)| matches!(k, SpringKind::Constraint | SpringKind::Crossed))
        .map(|(_, a)| [part(a[0]), part(a[1])])
        .collect();
    ties.extend(
        model
            .actuators
            .iter()
            .map(|a| [part(a.anchors[0]), part(a.anchors[1])]),
    );
    let mut fe_moves = vec![false; nf];
    let mut fe_dynamic_tie = vec![false; nf];
    loop {
        let mut changed = false;
        for t in &ties {
            for (a, b) in [(t[0], t[1]), (t[1], t[0])] {
                if let Part::Fe(f) = a {
                    let other_moves = match b {
                        Part::Rigid(r) => moves[r],
                        Part::Fe(g) => fe_moves[g],
                        Part::Other => false,
                    };
                    if let Part::Rigid(r) = b
                        && moves[r]
                        && motion[r] == Motion::Dynamic
                    {
                        fe_dynamic_tie[f] = true;
                    }
                    if other_moves && !fe_moves[f] {
                        fe_moves[f] = true;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    let [z0, z1] = scene.roi_z;
    let in_roi = |p: &[f64; 3]| p[2] >= z0 && p[2] <= z1;
    let mut fe_map = vec![None; nf];
    let mut fe_bodies = Vec::new();
    for (f, fe) in model.fe_bodies.iter().enumerate() {
        if !fe_moves[f] {
            change(
                "fe_body",
                fe.name.clone(),
                1,
                "every body it is tied to never moves in this scene (its rest shape is taken as its equilibrium)",
            );
            continue;
        }
        if !fe_dynamic_tie[f] && !fe.nodes.iter().any(in_roi) {
            change(
                "fe_body",
                fe.name.clone(),
                1,
                "no node inside the region and not tied to a dynamic body",
            );
            continue;
        }
        fe_map[f] = Some(fe_bodies.len() as u32);
        fe_bodies.push(fe.clone());
    }
    let anchor_moves = |a: u32| match part(a) {
        Part::Rigid(r) => moves[r],
        Part::Fe(f) => fe_map[f].is_some(),
        Part::Other => false,
    };

    // 4. Actuators.
    let mut actuator_map = vec![None; model.actuators.len()];
    let mut actuators = Vec::new();
    for (i, a) in model.actuators.iter().enumerate() {
        if !anchor_moves(a.anchors[0]) && !anchor_moves(a.anchors[1]) {
            change(
                "actuator",
                a.name.clone(),
                1,
                "both ends on bodies that never move in this scene",
            );
            continue;
        }
        actuator_map[i] = Some(actuators.len() as u32);
        actuators.push(a.clone());
    }

    // 5. Skin.
    let skin = &model.skin;
    let nv = skin.vertices.len();
    let mut neighbours = vec![Vec::new(); nv];
    let mut epidermal = Vec::new();
    let mut connecting = vec![None; nv];
    for (s, (k, a)) in model
        .springs
        .kind
        .iter()
        .zip(&model.springs.anchors)
        .enumerate()
    {
        let vertex = |i: usize| match model.anchors[a[i] as usize] {
            Anchor::SkinVertex { vertex } => Some(vertex as usize),
            _ => None,
        };
        match k {
            SpringKind::Epidermal => {
                if let (Some(u), Some(v)) = (vertex(0), vertex(1)) {
                    neighbours[u].push(v);
                    neighbours[v].push(u);
                    epidermal.push((s, u, v));
                }
            }
            SpringKind::Connecting => {
                if let Some(v) = vertex(0).or(vertex(1)) {
                    connecting[v] = Some(s);
                }
            }
            _ => {}
        }
    }
    let carrier_kept = |a: u32| match part(a) {
        Part::Fe(f) => fe_map[f].is_some(),
        _ => true,
    };
    // Candidates: simulated, in the region, carrier kept.
    let mut simulated: Vec<bool> = (0..nv)
        .map(|v| {
            skin.bindings[v].kind != BindingKind::Static
                && in_roi(&skin.vertices[v])
                && carrier_kept(skin.bindings[v].anchor)
        })
        .collect();
    let mut demoted_region = 0;
    let mut demoted_carrier = 0;
    for (v, &sim) in simulated.iter().enumerate() {
        if skin.bindings[v].kind != BindingKind::Static && !sim {
            if in_roi(&skin.vertices[v]) {
                demoted_carrier += 1;
            } else {
                demoted_region += 1;
            }
        }
    }
    // A static vertex (or one that becomes static) moves when its rigid carrier moves.
    let static_moves = |v: usize| match model.anchors[skin.bindings[v].anchor as usize] {
        Anchor::Rigid { body, .. } => moves[body as usize],
        _ => false,
    };
    let mut seen = vec![false; nv];
    let mut demoted_still = 0;
    for start in 0..nv {
        if !simulated[start] || seen[start] {
            continue;
        }
        let mut patch = vec![start];
        seen[start] = true;
        let mut k = 0;
        let mut movable = false;
        while k < patch.len() {
            let v = patch[k];
            k += 1;
            movable |= anchor_moves(skin.bindings[v].anchor);
            for &u in &neighbours[v] {
                if simulated[u] {
                    if !seen[u] {
                        seen[u] = true;
                        patch.push(u);
                    }
                } else {
                    movable |= static_moves(u);
                }
            }
        }
        if !movable {
            demoted_still += patch.len();
            for v in patch {
                simulated[v] = false;
            }
        }
    }
    change(
        "skin_vertices",
        "simulated → static".into(),
        demoted_region,
        "outside the region",
    );
    change(
        "skin_vertices",
        "simulated → static".into(),
        demoted_carrier,
        "bound to an FE body that was removed",
    );
    change(
        "skin_vertices",
        "simulated → static".into(),
        demoted_still,
        "their patch of skin cannot move (every carrier and neighbour is still)",
    );
    let keep: Vec<bool> = (0..nv)
        .map(|v| {
            simulated[v] || in_roi(&skin.vertices[v]) || neighbours[v].iter().any(|&u| simulated[u])
        })
        .collect();
    change(
        "skin_vertices",
        "static, removed".into(),
        keep.iter().filter(|k| !**k).count(),
        "outside the region and not next to a simulated vertex (render-only skin)",
    );
    let mut vertex_map = vec![None; nv];
    let mut kept_vertices = Vec::new();
    for v in 0..nv {
        if keep[v] {
            vertex_map[v] = Some(kept_vertices.len() as u32);
            kept_vertices.push(v);
        }
    }

    // 6. Rebuild springs and anchors.
    let mut anchors = Anchors::default();
    let remap = |anchors: &mut Anchors, a: u32| -> Option<u32> {
        let out = match &model.anchors[a as usize] {
            Anchor::World { point } => Anchor::World { point: *point },
            Anchor::Rigid { body, point } => {
                let (b, p) = map_point(*body, *point);
                Anchor::Rigid { body: b, point: p }
            }
            Anchor::FeElement {
                fe_body,
                element,
                weights,
            } => Anchor::FeElement {
                fe_body: fe_map[*fe_body as usize]?,
                element: *element,
                weights: *weights,
            },
            Anchor::FeNode { fe_body, node } => Anchor::FeNode {
                fe_body: fe_map[*fe_body as usize]?,
                node: *node,
            },
            Anchor::SkinVertex { vertex } => Anchor::SkinVertex {
                vertex: vertex_map[*vertex as usize]?,
            },
        };
        Some(anchors.add(out))
    };
    let mut springs = Springs::default();
    let mut skin_springs = Vec::new();
    let mut dropped: BTreeMap<(String, &str), usize> = BTreeMap::new();
    let epidermal_ok: BTreeSet<usize> = epidermal
        .iter()
        .filter(|(_, u, v)| keep[*u] && keep[*v] && (simulated[*u] || simulated[*v]))
        .map(|(s, _, _)| *s)
        .collect();
    let connecting_ok: BTreeSet<usize> = (0..nv)
        .filter(|&v| simulated[v])
        .filter_map(|v| connecting[v])
        .collect();
    for s in 0..model.springs.len() {
        let kind = model.springs.kind[s];
        let [a, b] = model.springs.anchors[s];
        let reason = match kind {
            SpringKind::Epidermal if !epidermal_ok.contains(&s) => Some("no simulated end left"),
            SpringKind::Connecting if !connecting_ok.contains(&s) => {
                Some("its skin vertex is no longer simulated")
            }
            SpringKind::Crossed | SpringKind::Constraint
                if !anchor_moves(a) && !anchor_moves(b) =>
            {
                Some("both ends never move or were removed")
            }
            SpringKind::Constraint | SpringKind::Tie if !carrier_kept(a) || !carrier_kept(b) => {
                Some("its FE body was removed")
            }
            _ => None,
        };
        let ends = match reason {
            None => remap(&mut anchors, a).zip(remap(&mut anchors, b)),
            Some(_) => None,
        };
        match ends {
            Some((a, b)) => {
                let i = springs.push(
                    kind,
                    [a, b],
                    model.springs.k[s],
                    model.springs.d[s],
                    model.springs.rest_length[s],
                );
                if matches!(kind, SpringKind::Epidermal | SpringKind::Connecting) {
                    skin_springs.push(i);
                }
            }
            None => {
                *dropped
                    .entry((kind_name(kind), reason.unwrap_or("an end was removed")))
                    .or_default() += 1;
            }
        }
    }
    for ((kind, reason), n) in dropped {
        change("springs", kind, n, reason);
    }
    let mut out_actuators = Vec::with_capacity(actuators.len());
    for mut a in actuators {
        let ends = [
            remap(&mut anchors, a.anchors[0]),
            remap(&mut anchors, a.anchors[1]),
        ];
        if let [Some(x), Some(y)] = ends {
            a.anchors = [x, y];
            out_actuators.push(a);
        }
    }
    let mut bindings = Vec::with_capacity(kept_vertices.len());
    let mut vertex_masses = Vec::with_capacity(kept_vertices.len());
    for &v in &kept_vertices {
        let b = skin.bindings[v];
        let binding = if simulated[v] {
            SkinBinding {
                kind: b.kind,
                anchor: remap(&mut anchors, b.anchor).unwrap_or(u32::MAX),
            }
        } else {
            // Static: carried by its rigid body at its own rest position, else fixed in the
            // world.
            let p = skin.vertices[v];
            let carrier = match (&model.anchors[b.anchor as usize], b.kind) {
                (Anchor::Rigid { body, point }, BindingKind::Static) => Anchor::Rigid {
                    body: *body,
                    point: *point,
                },
                (Anchor::Rigid { body, .. }, _) => {
                    let (r, t) = pose_parts(&model.bodies[*body as usize].rest_pose);
                    let q = r.inverse() * (Vector3::from(p) - t);
                    Anchor::Rigid {
                        body: *body,
                        point: [q.x, q.y, q.z],
                    }
                }
                _ => Anchor::World { point: p },
            };
            let carrier = match carrier {
                Anchor::Rigid { body, point } => {
                    let (b, q) = map_point(body, point);
                    Anchor::Rigid { body: b, point: q }
                }
                other => other,
            };
            SkinBinding {
                kind: BindingKind::Static,
                anchor: anchors.add(carrier),
            }
        };
        bindings.push(binding);
        vertex_masses.push(if simulated[v] {
            skin.vertex_masses[v]
        } else {
            0.0
        });
    }
    let triangles: Vec<[u32; 3]> = skin
        .triangles
        .iter()
        .filter_map(|t| {
            Some([
                vertex_map[t[0] as usize]?,
                vertex_map[t[1] as usize]?,
                vertex_map[t[2] as usize]?,
            ])
        })
        .collect();

    // The scene, renumbered.
    let mut out_scene = scene.clone();
    out_scene.joint_tracks = scene
        .joint_tracks
        .iter()
        .filter_map(|t| {
            let joint = joint_map[t.joint as usize]?;
            Some(nape_format::JointTrack { joint, ..t.clone() })
        })
        .collect();
    out_scene.activation_tracks = scene
        .activation_tracks
        .iter()
        .filter_map(|t| {
            let actuator = actuator_map[t.actuator as usize]?;
            Some(nape_format::ActivationTrack {
                actuator,
                ..t.clone()
            })
        })
        .collect();
    let dropped_tracks = scene.activation_tracks.len() - out_scene.activation_tracks.len();
    change(
        "activation_tracks",
        "tracks of removed actuators".into(),
        dropped_tracks,
        "their actuator was removed",
    );

    // Head shares of the kept joints; a head motion can no longer be spread as the rig says
    // once part of the chain went, so then they go too.
    let mut head_shares: Vec<[f64; 3]> = joint_map
        .iter()
        .zip(&model.head_shares)
        .filter(|(kept, _)| kept.is_some())
        .map(|(_, s)| *s)
        .collect();
    let partial = (0..3).any(|c| {
        let sum: f64 = head_shares.iter().map(|s| s[c]).sum();
        sum != 0.0 && (sum - 1.0).abs() > 1e-9
    });
    if partial {
        change(
            "head_shares",
            "head-motion shares".into(),
            head_shares.len(),
            "part of the cervical chain was removed: a head motion cannot be spread over it",
        );
        head_shares.clear();
    }

    let pruned = Model {
        provenance: model.provenance.clone(),
        bodies,
        joints,
        actuators: out_actuators,
        springs,
        fe_bodies,
        anchors: anchors.into_list(),
        skin: nape_format::Skin {
            vertices: kept_vertices.iter().map(|&v| skin.vertices[v]).collect(),
            vertex_masses,
            triangles,
            springs: skin_springs,
            bindings,
        },
        scene: Some(out_scene),
        head_shares,
    };
    let after = Counts::of(&pruned);
    (
        pruned,
        PruneReport {
            changes,
            merged_into_ground,
            before,
            after,
        },
    )
}
