//! The full model of a pipeline run: the rig (bodies, joints, actuators, crossed ligament
//! strands), the FE muscles with their lumped masses and rest volumes, the soft constraints,
//! and the skin (mass points, epidermal and connecting springs, per-vertex binding).
//!
//! Rules (docs/baked-format.md has the format, docs/rig.md the rig):
//! - body frames are nape-bind's (origin at the enclosed volume's centroid, anatomy axes), so
//!   every local point of the bindings is used as written;
//! - FE rest volumes and lumped masses come from the runtime's own element rest data
//!   ([`nape_runtime::fem::Element`]), so the two cannot disagree;
//! - a spring's damping is given per family as a length-rate damping `c` (N·s/m) and stored
//!   as the strain-rate damping `d = c · l₀` of the format;
//! - skin vertex masses lump `skin_areal_density` × one third of every adjacent triangle's
//!   area to the simulated vertices; static vertices carry no mass;
//! - epidermal springs are the skin mesh edges with at least one simulated end (an edge
//!   between two static vertices can never stretch);
//! - the connected pieces of one FE body are tied across the gaps between them by tie
//!   springs ([`crate::ties`], `[bake.tie]`);
//! - an FE body's connected pieces that no soft constraint holds (directly, or through nodes
//!   or ties to held pieces) are left out (they would fall freely); skin vertices bound to
//!   them are re-bound to the nearest node of the rest of the muscle;
//! - each rigid body's stored surface is its cleaned surface simplified to `surface_error`
//!   (0.1 mm by default), unless that would open it;
//! - a rest length below [`MIN_REST_LENGTH`] (a node or vertex lying on its anchor) is raised
//!   to it, and counted.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion};
use nape_bind::BindingKind as BindKind;
use nape_format::{
    Actuator, Anchor, BindingKind, Body, ElementKind, FeBody, Joint, JointKind, MAX_ELEMENT_NODES,
    Model, Motion, Pose, Provenance, Skin, SkinBinding, SpringKind, Springs,
};
use nape_rig::{JointLimits, Rig};
use nape_volume::CellKind;
use serde::Serialize;

use crate::anchors::Anchors;
use crate::artifacts::Artifacts;
use crate::error::BakeError;
use crate::params::BakeParams;

/// Shortest rest length a spring gets, metres (1 µm).
pub const MIN_REST_LENGTH: f64 = 1e-6;

/// What the assembly did, for the bake report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AssemblyReport {
    /// Springs per kind.
    pub springs: BTreeMap<String, usize>,
    /// Springs whose rest length was raised to [`MIN_REST_LENGTH`], per kind.
    pub raised_rest_lengths: BTreeMap<String, usize>,
    /// Total rigid body mass, kg.
    pub rigid_mass_kg: f64,
    /// Total FE muscle mass, kg.
    pub fe_mass_kg: f64,
    /// Total simulated skin mass, kg.
    pub skin_mass_kg: f64,
    /// Per FE body: elements by kind, nodes, volume (cm³) and mass (kg).
    pub fe_bodies: Vec<FeSummary>,
    /// Pieces of FE bodies left out, per body, and why.
    pub dropped_pieces: Vec<DroppedPieces>,
    /// Tie springs per FE body that has them ([`crate::ties`]).
    pub ties: Vec<TieSummary>,
    /// Skin vertices bound to a left-out piece, re-bound to the nearest node of the rest of
    /// their muscle.
    pub skin_rebound_to_nodes: usize,
    /// Per rigid body: its name, and the triangles of its cleaned and of its stored surface.
    pub surface_triangles: Vec<(String, usize, usize)>,
}

/// The surface stored for a rigid body: the cleaned surface simplified to `max_error` metres
/// (vertices stay where they are), or the cleaned surface itself when `max_error` is 0 or the
/// simplified one would not be closed.
fn stored_surface(clean: &nape_mesh::SurfaceMesh, max_error: f64) -> nape_mesh::SurfaceMesh {
    if max_error <= 0.0 {
        return clean.clone();
    }
    let mut mesh = clean.clone();
    let report = nape_mesh::clean::decimate(
        &mut mesh,
        &nape_mesh::clean::DecimateTarget {
            max_faces: None,
            max_error_m: Some(max_error),
        },
    );
    // A merged body (the skull's cranium and face, the base's eight bones) can come out with
    // edges where its touching parts meet shared by four triangles: still closed, so inside
    // and outside stay defined, which is what the checks and renderers need.
    if !report.closed {
        return clean.clone();
    }
    mesh.remove_unused_vertices();
    mesh
}

/// Pieces of one FE body the bake left out.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DroppedPieces {
    /// The FE body.
    pub fe_body: String,
    /// Pieces.
    pub pieces: usize,
    /// Their elements.
    pub elements: usize,
    /// Their nodes.
    pub nodes: usize,
    /// Why.
    pub reason: String,
}

/// The tie springs of one FE body.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TieSummary {
    /// The FE body.
    pub fe_body: String,
    /// Tie springs kept (both ends on kept pieces).
    pub springs: usize,
    /// The longest, mm.
    pub longest_mm: f64,
}

/// Old-to-new node and element numbers of an FE body (`u32::MAX`: left out).
struct FeMaps {
    node: Vec<u32>,
    element: Vec<u32>,
}

/// One FE body in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FeSummary {
    /// Name.
    pub name: String,
    /// Nodes.
    pub nodes: usize,
    /// Tetrahedra.
    pub tets: usize,
    /// Wedges.
    pub wedges: usize,
    /// Hexahedra.
    pub hexes: usize,
    /// Volume, cm³.
    pub volume_cm3: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Its connected pieces (elements sharing nodes), largest first: elements and the
    /// constrained nodes in each.
    pub components: Vec<Component>,
}

/// A connected piece of an FE body.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Component {
    /// Elements.
    pub elements: usize,
    /// Nodes tied to a bone by a soft constraint.
    pub constrained_nodes: usize,
    /// Nodes tied to another piece of the same FE body by tie springs.
    pub tied_nodes: usize,
}

/// Whether soft constraints at `points` hold a piece against rotation: at least three of
/// them, not on one line (one at least 1 mm off the line through the farthest pair: a
/// strap held across its width at both ends stays).
fn holds_rigidly(points: &[Point3<f64>]) -> bool {
    let Some(&a) = points.first() else {
        return false;
    };
    let far = |from: Point3<f64>| {
        points
            .iter()
            .copied()
            .max_by(|p, q| (p - from).norm().total_cmp(&(q - from).norm()))
            .unwrap_or(from)
    };
    let b = far(a);
    let a = far(b);
    let span = (b - a).norm();
    if span <= 0.0 {
        return false;
    }
    let axis = (b - a) / span;
    let off = points
        .iter()
        .map(|p| {
            let d = p - a;
            (d - axis * d.dot(&axis)).norm()
        })
        .fold(0.0, f64::max);
    off >= 1e-3
}

/// `[w, x, y, z]` of a rotation matrix, with `w ≥ 0`.
pub fn quaternion_of(m: &[[f64; 3]; 3]) -> [f64; 4] {
    let m = Matrix3::from_fn(|r, c| m[r][c]);
    quaternion_array(&UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// `[w, x, y, z]` of a unit quaternion, with `w ≥ 0` (the same rotation either way; one sign
/// keeps bakes byte-identical).
pub fn quaternion_array(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

fn element_kind(kind: CellKind) -> ElementKind {
    match kind {
        CellKind::Tet4 => ElementKind::Tet4,
        CellKind::Wedge6 => ElementKind::Wedge6,
        CellKind::Hex8 => ElementKind::Hex8,
    }
}

fn runtime_kind(kind: CellKind) -> nape_runtime::fem::ElementKind {
    match kind {
        CellKind::Tet4 => nape_runtime::fem::ElementKind::Tet4,
        CellKind::Wedge6 => nape_runtime::fem::ElementKind::Wedge6,
        CellKind::Hex8 => nape_runtime::fem::ElementKind::Hex8,
    }
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Builds the full model (no scene) from the artifacts and the rig.
pub fn assemble(
    art: &Artifacts,
    rig: &Rig,
    params: &BakeParams,
    provenance: Provenance,
) -> Result<(Model, AssemblyReport), BakeError> {
    let mut report = AssemblyReport::default();
    let mut anchors = Anchors::default();
    let mut springs = Springs::default();
    let add_spring = |springs: &mut Springs,
                      report: &mut AssemblyReport,
                      kind: SpringKind,
                      ends: [u32; 2],
                      k: f64,
                      c: f64,
                      rest: f64| {
        let name = crate::prune::kind_name(kind);
        let rest = if rest < MIN_REST_LENGTH {
            *report.raised_rest_lengths.entry(name.clone()).or_default() += 1;
            MIN_REST_LENGTH
        } else {
            rest
        };
        *report.springs.entry(name).or_default() += 1;
        springs.push(kind, ends, k, c * rest, rest)
    };

    // Rigid bodies, in the rig's (anatomy) order.
    let mut bodies = Vec::with_capacity(rig.bodies.len());
    for rb in &rig.bodies {
        let ab = art.anatomy.body(&rb.name).ok_or_else(|| {
            BakeError::input(&art.anatomy.manifest_path, format!("no body {}", rb.name))
        })?;
        let o = rb.origin;
        let i = &rb.inertia;
        let surface = stored_surface(&ab.surface, params.surface_error);
        report.surface_triangles.push((
            rb.name.clone(),
            ab.surface.triangles().count(),
            surface.triangles().count(),
        ));
        bodies.push(Body {
            name: rb.name.clone(),
            role: rb.role.clone(),
            motion: match rb.motion {
                nape_rig::Motion::Dynamic => Motion::Dynamic,
                nape_rig::Motion::Kinematic => Motion::Kinematic,
                nape_rig::Motion::Static => Motion::Static,
            },
            mass: rb.mass,
            com: rb.com,
            inertia: [i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]],
            rest_pose: Pose {
                translation: o,
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            surface_vertices: surface
                .positions
                .iter()
                .map(|p| [p.x - o[0], p.y - o[1], p.z - o[2]])
                .collect(),
            surface_triangles: surface.triangles().map(|(t, _)| t).collect(),
        });
        report.rigid_mass_kg += rb.mass;
    }
    let body_index: HashMap<&str, u32> = bodies
        .iter()
        .enumerate()
        .map(|(i, b)| (b.name.as_str(), i as u32))
        .collect();
    let body_of = |name: &str| {
        body_index.get(name).copied().ok_or_else(|| {
            BakeError::input(&art.anatomy.manifest_path, format!("no rigid body {name}"))
        })
    };

    // Joints.
    let mut joints = Vec::with_capacity(rig.joints.len());
    for rj in &rig.joints {
        let pose = |f: &nape_rig::JointFrame| Pose {
            translation: f.origin,
            rotation: quaternion_of(&f.rotation),
        };
        let kind = match rj.axis {
            None => JointKind::Ball,
            Some(axis) => {
                // The axis in the joint frame: the parent frame's axes are the columns of
                // its rotation (body axes are the anatomy's at rest).
                let r = Matrix3::from_fn(|r, c| rj.parent_frame.rotation[r][c]);
                let a = r.transpose() * nalgebra::Vector3::from(axis);
                let a = a.normalize();
                JointKind::Revolute {
                    axis: [a.x, a.y, a.z],
                }
            }
        };
        let limits = match rj.limits {
            JointLimits::Ball {
                flexion,
                extension,
                lateral_bending,
                axial_rotation,
            } => [
                [-extension, flexion],
                [-lateral_bending, lateral_bending],
                [-axial_rotation, axial_rotation],
            ],
            JointLimits::Revolute { min, max } => [[min, max], [0.0, 0.0], [0.0, 0.0]],
        };
        joints.push(Joint {
            name: rj.name.clone(),
            kind,
            parent: body_of(&rj.parent)?,
            child: body_of(&rj.child)?,
            parent_frame: pose(&rj.parent_frame),
            child_frame: pose(&rj.child_frame),
            limits,
        });
    }

    // How a head motion spreads over the cervical joints (nape-rig's shares by range of
    // motion); joints without a share take none.
    let head_shares: Vec<[f64; 3]> = rig
        .joints
        .iter()
        .map(|j| {
            j.share.as_ref().map_or([0.0; 3], |s| {
                [s.flexion_extension, s.lateral_bending, s.axial_rotation]
            })
        })
        .collect();

    // Actuators and crossed ligament strands.
    let rigid = |anchors: &mut Anchors, a: &nape_rig::Anchor| -> Result<u32, BakeError> {
        Ok(anchors.add(Anchor::Rigid {
            body: body_of(&a.body)?,
            point: a.local,
        }))
    };
    let mut actuators = Vec::with_capacity(rig.actuators.len());
    for ra in &rig.actuators {
        actuators.push(Actuator {
            name: ra.name.clone(),
            anchors: [
                rigid(&mut anchors, &ra.origin)?,
                rigid(&mut anchors, &ra.insertion)?,
            ],
            f_o: ra.f_o,
            l_o: ra.l_o,
            l_max: ra.l_max,
            gamma: ra.gamma,
            d_m: ra.damping,
            tendon_ratio: ra.tendon_ratio,
        });
    }
    for l in &rig.ligaments {
        let ends = [rigid(&mut anchors, &l.a)?, rigid(&mut anchors, &l.b)?];
        add_spring(
            &mut springs,
            &mut report,
            SpringKind::Crossed,
            ends,
            l.stiffness,
            l.damping,
            l.rest_length,
        );
    }

    // FE bodies: their pieces (elements joined through faces); a piece held at fewer than
    // three non-collinear nodes — by soft constraints or by nodes it shares with held pieces
    // — would fall, or swing about the one or two points that hold it (one- and two-point-
    // held fragments of an extrusion turned their elements by up to 90 degrees a step; a
    // hexahedron hanging from one edge of the phantom's sternocleidomastoid fell 10 cm in
    // 10 steps), so it is left out (`dropped_pieces`), its nodes and elements renumbered
    // away.
    let mut fe_bodies = Vec::with_capacity(art.volumes.len());
    let mut fe_maps = Vec::with_capacity(art.volumes.len());
    let mut fe_ties: Vec<Vec<crate::ties::Tie>> = Vec::with_capacity(art.volumes.len());
    for v in &art.volumes {
        let cells: Vec<&[u32]> = v
            .mesh
            .cells
            .iter()
            .map(|c| &c.nodes[..c.kind.node_count()])
            .collect();
        let piece = nape_format::face_connected_pieces(v.mesh.nodes.len(), &cells);
        let pieces = piece.iter().max().map_or(0, |m| m + 1);
        let mut piece_nodes: Vec<Vec<u32>> = vec![Vec::new(); pieces];
        let mut node_pieces: Vec<Vec<usize>> = vec![Vec::new(); v.mesh.nodes.len()];
        for (c, cell) in cells.iter().enumerate() {
            for &n in *cell {
                piece_nodes[piece[c]].push(n);
                node_pieces[n as usize].push(piece[c]);
            }
        }
        piece_nodes.iter_mut().for_each(|n| {
            n.sort_unstable();
            n.dedup();
        });
        node_pieces.iter_mut().for_each(|p| {
            p.sort_unstable();
            p.dedup();
        });
        let ties = crate::ties::find_ties(&v.mesh.nodes, &cells, &params.tie);
        let mut tied: Vec<Vec<u32>> = vec![Vec::new(); v.mesh.nodes.len()];
        for t in &ties {
            tied[t.a as usize].push(t.b);
            tied[t.b as usize].push(t.a);
        }
        let mut components = vec![
            Component {
                elements: 0,
                constrained_nodes: 0,
                tied_nodes: 0,
            };
            pieces
        ];
        for (n, t) in tied.iter().enumerate() {
            if !t.is_empty() {
                for &p in &node_pieces[n] {
                    components[p].tied_nodes += 1;
                }
            }
        }
        for &p in &piece {
            components[p].elements += 1;
        }
        let mut constrained = vec![false; v.mesh.nodes.len()];
        for c in art
            .constraints
            .constraints
            .iter()
            .filter(|c| c.muscle == v.name)
        {
            if let Some(slot) = constrained.get_mut(c.node as usize)
                && !*slot
            {
                *slot = true;
                for &p in &node_pieces[c.node as usize] {
                    components[p].constrained_nodes += 1;
                }
            }
        }
        // Held: by soft constraints, or through nodes shared with or tied to held pieces, at
        // three points off one line; repeated until nothing changes.
        let mut held = vec![false; pieces];
        loop {
            let mut changed = false;
            for p in 0..pieces {
                if held[p] {
                    continue;
                }
                let points: Vec<Point3<f64>> = piece_nodes[p]
                    .iter()
                    .filter(|&&n| {
                        let held_other =
                            |m: u32| node_pieces[m as usize].iter().any(|&q| q != p && held[q]);
                        constrained[n as usize]
                            || held_other(n)
                            || tied[n as usize].iter().any(|&m| held_other(m))
                    })
                    .map(|&n| v.mesh.nodes[n as usize])
                    .collect();
                if holds_rigidly(&points) {
                    held[p] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        if !held.iter().any(|&h| h) {
            return Err(BakeError::Stale {
                path: art.dir.join("bind/constraints.json"),
                message: format!("no soft constraint holds any part of {}", v.name),
            });
        }
        let mut node_map = vec![u32::MAX; v.mesh.nodes.len()];
        let mut kept_nodes = Vec::new();
        let mut element_map = vec![u32::MAX; cells.len()];
        let mut kept_cells = Vec::new();
        for (c, cell) in cells.iter().enumerate() {
            if !held[piece[c]] {
                continue;
            }
            element_map[c] = kept_cells.len() as u32;
            kept_cells.push(c);
            for &n in *cell {
                if node_map[n as usize] == u32::MAX {
                    node_map[n as usize] = kept_nodes.len() as u32;
                    kept_nodes.push(n as usize);
                }
            }
        }
        let dropped: Vec<&Component> = components
            .iter()
            .zip(&held)
            .filter(|(_, h)| !**h)
            .map(|(c, _)| c)
            .collect();
        if !dropped.is_empty() {
            report.dropped_pieces.push(DroppedPieces {
                fe_body: v.name.clone(),
                pieces: dropped.len(),
                elements: dropped.iter().map(|c| c.elements).sum(),
                nodes: v.mesh.nodes.len() - kept_nodes.len(),
                reason: "held at fewer than three non-collinear nodes (soft constraints, or \
                         nodes shared with or tied to held pieces): it would fall or swing freely"
                    .into(),
            });
        }

        let material = params.material_of(&v.name);
        let rt_material = nape_runtime::fem::Material {
            youngs_modulus: material.youngs_modulus,
            poisson_ratio: material.poisson_ratio,
            density: material.density,
        };
        let mut masses = vec![0.0; kept_nodes.len()];
        let mut kinds = Vec::with_capacity(kept_cells.len());
        let mut connectivity = Vec::new();
        let mut volumes = Vec::with_capacity(kept_cells.len());
        components.sort_by(|a, b| b.cmp(a));
        let mut summary = FeSummary {
            name: v.name.clone(),
            nodes: kept_nodes.len(),
            tets: 0,
            wedges: 0,
            hexes: 0,
            volume_cm3: 0.0,
            mass_kg: 0.0,
            components,
        };
        for &c in &kept_cells {
            let cell = &v.mesh.cells[c];
            let nodes: Vec<u32> = cells[c].iter().map(|&n| node_map[n as usize]).collect();
            let rest: Vec<Point3<f64>> =
                cells[c].iter().map(|&n| v.mesh.nodes[n as usize]).collect();
            let e = nape_runtime::fem::Element::new(runtime_kind(cell.kind), &rest, &rt_material)
                .map_err(|e| BakeError::input(&v.file, format!("cell {c}: {e}")))?;
            for (&n, m) in nodes.iter().zip(e.lumped_masses()) {
                masses[n as usize] += m;
            }
            match cell.kind {
                CellKind::Tet4 => summary.tets += 1,
                CellKind::Wedge6 => summary.wedges += 1,
                CellKind::Hex8 => summary.hexes += 1,
            }
            kinds.push(element_kind(cell.kind));
            connectivity.extend_from_slice(&nodes);
            volumes.push(e.volume());
        }
        summary.volume_cm3 = volumes.iter().sum::<f64>() * 1e6;
        summary.mass_kg = masses.iter().sum();
        report.fe_mass_kg += summary.mass_kg;
        report.fe_bodies.push(summary);
        let nodes: Vec<[f64; 3]> = kept_nodes
            .iter()
            .map(|&n| {
                let p = v.mesh.nodes[n];
                [p.x, p.y, p.z]
            })
            .collect();
        fe_bodies.push(FeBody {
            name: v.name.clone(),
            nodes,
            node_masses: masses,
            element_kinds: kinds,
            connectivity,
            rest_volumes: volumes,
            material,
        });
        fe_ties.push(
            ties.iter()
                .filter_map(|t| {
                    let (a, b) = (node_map[t.a as usize], node_map[t.b as usize]);
                    (a != u32::MAX && b != u32::MAX).then_some(crate::ties::Tie { a, b, ..*t })
                })
                .collect(),
        );
        fe_maps.push(FeMaps {
            node: node_map,
            element: element_map,
        });
    }
    let fe_of = |name: &str| -> u32 { art.volume_index(name).map_or(u32::MAX, |i| i as u32) };

    // Soft constraints.
    let k_constraint = params
        .constraint
        .stiffness
        .unwrap_or(art.constraints.stiffness_n_per_m);
    for c in &art.constraints.constraints {
        let f = fe_of(&c.muscle);
        let node = fe_maps[f as usize].node[c.node as usize];
        if node == u32::MAX {
            // On a dropped piece (`dropped_pieces`).
            continue;
        }
        let node = anchors.add(Anchor::FeNode { fe_body: f, node });
        let bone = anchors.add(Anchor::Rigid {
            body: body_of(&c.bone)?,
            point: c.local,
        });
        add_spring(
            &mut springs,
            &mut report,
            SpringKind::Constraint,
            [node, bone],
            k_constraint,
            params.constraint.damping,
            c.distance_m,
        );
    }

    // Ties inside FE bodies.
    for (f, ties) in fe_ties.iter().enumerate() {
        if ties.is_empty() {
            continue;
        }
        for t in ties {
            let ends = [t.a, t.b].map(|node| {
                anchors.add(Anchor::FeNode {
                    fe_body: f as u32,
                    node,
                })
            });
            add_spring(
                &mut springs,
                &mut report,
                SpringKind::Tie,
                ends,
                params.tie.stiffness,
                params
                    .tie
                    .damping
                    .unwrap_or(fe_bodies[f].material.rayleigh_beta * params.tie.stiffness),
                t.length,
            );
        }
        report.ties.push(TieSummary {
            fe_body: fe_bodies[f].name.clone(),
            springs: ties.len(),
            longest_mm: ties.iter().map(|t| t.length).fold(0.0, f64::max) * 1e3,
        });
    }

    // The skin.
    let vertices: Vec<[f64; 3]> = art
        .skin_mesh
        .positions
        .iter()
        .map(|p| [p.x, p.y, p.z])
        .collect();
    let triangles: Vec<[u32; 3]> = art.skin_mesh.triangles().map(|(t, _)| t).collect();
    let simulated: Vec<bool> = art
        .skin
        .vertices
        .iter()
        .map(|v| v.kind != BindKind::Static)
        .collect();
    let mut vertex_masses = vec![0.0; vertices.len()];
    let mut edges = BTreeSet::new();
    for t in &triangles {
        let area = art.skin_mesh.triangle_area(*t);
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if simulated[a as usize] {
                vertex_masses[a as usize] += params.skin_areal_density * area / 3.0;
            }
            if simulated[a as usize] || simulated[b as usize] {
                edges.insert((a.min(b), a.max(b)));
            }
        }
    }
    report.skin_mass_kg = vertex_masses.iter().sum();
    let mut skin_springs = Vec::new();
    let k_epidermal = params.epidermal.stiffness.unwrap_or(1.2e3);
    for (a, b) in edges {
        let ends = [
            anchors.add(Anchor::SkinVertex { vertex: a }),
            anchors.add(Anchor::SkinVertex { vertex: b }),
        ];
        let rest = distance(&vertices[a as usize], &vertices[b as usize]);
        skin_springs.push(add_spring(
            &mut springs,
            &mut report,
            SpringKind::Epidermal,
            ends,
            k_epidermal,
            params.epidermal.damping,
            rest,
        ));
    }
    let k_connecting = params.connecting.stiffness.unwrap_or(0.5e3);
    let mut bindings = Vec::with_capacity(vertices.len());
    let mut rebound = BTreeMap::new();
    for v in &art.skin.vertices {
        let body_anchor = match v.kind {
            BindKind::Static | BindKind::Rigid => Anchor::Rigid {
                body: body_of(&v.body)?,
                point: v.local.ok_or_else(|| {
                    BakeError::input(
                        &art.dir,
                        format!("skin vertex {} has no local point", v.vertex),
                    )
                })?,
            },
            BindKind::Fem => {
                let w = v.weights.as_deref().unwrap_or_default();
                if w.is_empty() || w.len() > MAX_ELEMENT_NODES {
                    return Err(BakeError::input(
                        &art.dir,
                        format!("skin vertex {} has {} weights", v.vertex, w.len()),
                    ));
                }
                let mut weights = [0.0; MAX_ELEMENT_NODES];
                weights[..w.len()].copy_from_slice(w);
                let f = fe_of(&v.body);
                let maps = &fe_maps[f as usize];
                let element = maps.element[v.element.unwrap_or(0) as usize];
                if element != u32::MAX {
                    Anchor::FeElement {
                        fe_body: f,
                        element,
                        weights,
                    }
                } else {
                    // Its piece was left out: the nearest node of the rest of the muscle
                    // carries it.
                    let nodes = &fe_bodies[f as usize].nodes;
                    let x = vertices[v.vertex as usize];
                    let near = (0..nodes.len())
                        .min_by(|&a, &b| {
                            distance(&nodes[a], &x).total_cmp(&distance(&nodes[b], &x))
                        })
                        .unwrap_or(0);
                    rebound.insert(v.vertex, distance(&nodes[near], &x));
                    Anchor::FeNode {
                        fe_body: f,
                        node: near as u32,
                    }
                }
            }
        };
        let anchor = anchors.add(body_anchor);
        let kind = match v.kind {
            BindKind::Static => BindingKind::Static,
            BindKind::Rigid => BindingKind::Rigid,
            BindKind::Fem => BindingKind::Fe,
        };
        if kind != BindingKind::Static {
            let vertex = anchors.add(Anchor::SkinVertex { vertex: v.vertex });
            skin_springs.push(add_spring(
                &mut springs,
                &mut report,
                SpringKind::Connecting,
                [vertex, anchor],
                k_connecting,
                params.connecting.damping,
                rebound.get(&v.vertex).copied().unwrap_or(v.distance_m),
            ));
        }
        bindings.push(SkinBinding { kind, anchor });
    }
    skin_springs.sort_unstable();
    report.skin_rebound_to_nodes = rebound.len();

    let model = Model {
        provenance,
        bodies,
        joints,
        actuators,
        springs,
        fe_bodies,
        anchors: anchors.into_list(),
        skin: Skin {
            vertices,
            vertex_masses,
            triangles,
            springs: skin_springs,
            bindings,
        },
        scene: None,
        head_shares,
    };
    model.validate()?;
    Ok((model, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_piece_is_held_only_at_three_points_off_one_line() {
        let p = |x: f64, y: f64| Point3::new(x, y, 0.0);
        assert!(!holds_rigidly(&[]));
        assert!(!holds_rigidly(&[p(0.0, 0.0)]));
        assert!(!holds_rigidly(&[p(0.0, 0.0), p(0.05, 0.0)]));
        // A row of nodes along one line is a hinge.
        let row: Vec<_> = (0..10).map(|i| p(0.01 * f64::from(i), 0.0)).collect();
        assert!(!holds_rigidly(&row));
        // 0.5 mm off the line is still a hinge; a strap held across its 2 mm width is not.
        assert!(!holds_rigidly(&[p(0.0, 0.0), p(0.05, 0.0), p(0.1, 0.0005)]));
        assert!(holds_rigidly(&[p(0.0, 0.0), p(0.1, 0.0), p(0.1, 0.002)]));
    }
}
