//! FE pieces reduced to a floating frame and their lowest vibration modes
//! ([`crate::Options::reduced_modes`]).
//!
//! A connected piece of an FE body with rest node positions `Xᵢ`, lumped masses `mᵢ` and rest
//! stiffness `K` moves as `xᵢ = c + R (rᵢ + Φᵢ q)`: a rigid frame (centre of mass `c`,
//! rotation `R`) carries the rest offsets `rᵢ = Xᵢ − c₀` plus a combination of the `r`
//! lowest free–free modes `Φ` of `K φ = λ M φ`, mass-normalised (`Φᵀ M Φ = I`) and
//! orthogonal in `M` to the six rigid motions. Those are the mean-axis conditions
//! `Σ mᵢ Φᵢ = 0`, `Σ mᵢ rᵢ × Φᵢ = 0`: the frame's translation and rotation do not couple
//! to the modes through the mass at rest, so the frame is a rigid body of the piece's mass and
//! rest inertia, and each mode an oscillator of unit mass and stiffness `λ` (the linear
//! strain energy in the frame, `½ Σ λₖ qₖ²`). What is left out: the inertia's change with
//! `q` and the rotation–deformation (Coriolis, centrifugal) coupling, second order in the
//! deformation, and the rotations of the elements relative to the frame (the corotated
//! element model sees them; here the strain is linear in the frame). Forces at a node or an
//! embedded point reach the frame and the modes through the point's Jacobian
//! `[I, −R [sₓ], R Φₓ]`.
//!
//! Pieces that tie springs hold rigidly to each other are one piece here, the ties part of
//! its `K` (linearized at rest). With [`crate::Options::reduced_min_nodes`] the pieces below
//! that size stay full FE; their nodes keep their unknowns.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use nape_format::{Anchor, Model, Motion, SpringKind};
use nape_linalg::{Assembly, LinalgError, SymMatrix};

use super::{Point, Rigid, RuntimeError, World};
use crate::fem::Element;

/// One reduced piece: its frame (a dynamic body of the world), its nodes and modes.
#[derive(Clone, Debug)]
pub(crate) struct Piece {
    /// Index of the frame in the world's bodies.
    pub frame: usize,
    /// First unknown of the modal coordinates.
    pub qdof: usize,
    /// The piece's particles.
    pub nodes: Vec<usize>,
    /// Rest offsets from the centre of mass, frame axes (= world axes at rest).
    pub rest: Vec<Vector3<f64>>,
    /// Modes, node-major: `phi[(3 i + c) r + k]` is component `c` of node `i` in mode `k`.
    pub phi: Vec<f64>,
    /// Eigenvalues `λₖ = ωₖ²`, 1/s².
    pub values: Vec<f64>,
    /// Rayleigh α (1/s) and β (s) of the piece's material.
    pub alpha: f64,
    /// See `alpha`.
    pub beta: f64,
    /// Modal coordinates (m·√kg) and their rates, now and at the start of the step.
    pub q: Vec<f64>,
    /// See `q`.
    pub qd: Vec<f64>,
    /// See `q`.
    pub q0: Vec<f64>,
    /// See `q`.
    pub qd0: Vec<f64>,
}

impl Piece {
    /// Number of modes.
    pub fn modes(&self) -> usize {
        self.values.len()
    }

    /// Offset of local node `i` from the frame origin, frame axes, and `Φᵢ q̇`.
    pub fn node_offset(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let r = self.modes();
        offset(
            &self.rest[i],
            &self.phi[3 * i * r..3 * (i + 1) * r],
            &self.q,
            &self.qd,
        )
    }
}

/// `s + Φₛ q` and `Φₛ q̇` for a rest offset `s` and its `3 × r` rows of `Φ` (row-major).
fn offset(rest: &Vector3<f64>, phi: &[f64], q: &[f64], qd: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
    let r = q.len();
    let mut s = *rest;
    let mut sd = Vector3::zeros();
    for c in 0..3 {
        let row = &phi[c * r..(c + 1) * r];
        for k in 0..r {
            s[c] += row[k] * q[k];
            sd[c] += row[k] * qd[k];
        }
    }
    (s, sd)
}

/// A point embedded in a reduced piece: its rest offset and its rows of `Φ` (weighted sums
/// over the nodes it interpolates).
#[derive(Clone, Debug)]
pub(crate) struct EmbeddedPoint {
    /// The piece.
    pub piece: usize,
    /// Rest offset in the frame.
    pub rest: Vector3<f64>,
    /// `3 × r`, row-major.
    pub phi: Vec<f64>,
    /// The offset now, `rest + Φ q`, and its rate `Φ q̇` (kept by [`World::sync_pieces`]:
    /// every line end reads them several times an evaluation).
    pub now: (Vector3<f64>, Vector3<f64>),
}

impl EmbeddedPoint {
    /// The point's offset in the frame and its rate, given the modal coordinates.
    pub fn offset(&self, q: &[f64], qd: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
        offset(&self.rest, &self.phi, q, qd)
    }
}

/// Lowest `count` free–free modes of a piece (`count` is capped at its `3 n − 6`
/// deformation modes): eigenvalues ascending and `Φ` node-major as in [`Piece::phi`].
/// `elements` are the piece's elements with their node indices local to the piece; `ties`
/// are springs inside it, `(a, b, K)` with the stiffness `K` of the difference `x_b − x_a`.
pub(crate) fn lowest_modes(
    rest: &[Vector3<f64>],
    masses: &[f64],
    elements: &[(&Element, Vec<usize>)],
    ties: &[(usize, usize, Matrix3<f64>)],
    count: usize,
) -> Result<(Vec<f64>, Vec<f64>), LinalgError> {
    let n = rest.len();
    let dim = 3 * n;
    let count = count.min(dim.saturating_sub(6));
    if count == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    let block =
        |a: usize, b: usize| (0..3).flat_map(move |r| (0..3).map(move |c| (3 * a + r, 3 * b + c)));
    let pairs = elements
        .iter()
        .flat_map(move |(_, nodes)| {
            nodes
                .iter()
                .flat_map(move |&a| nodes.iter().flat_map(move |&b| block(a, b)))
        })
        .chain(ties.iter().flat_map(move |&(a, b, _)| {
            block(a, a)
                .chain(block(b, b))
                .chain(block(a, b))
                .chain(block(b, a))
        }));
    let mut k = SymMatrix::from_pattern(dim, pairs);
    for (e, nodes) in elements {
        for (a, &na) in nodes.iter().enumerate() {
            for (b, &nb) in nodes.iter().enumerate() {
                let blk: &Matrix3<f64> = e.stiffness_block(a, b);
                for r in 0..3 {
                    for c in 0..3 {
                        let (i, j) = (3 * na + r, 3 * nb + c);
                        if i >= j
                            && let Some(slot) = k.slot(i, j)
                        {
                            k.values_mut()[slot] += blk[(r, c)];
                        }
                    }
                }
            }
        }
    }
    for (a, b, kt) in ties {
        for (na, nb, sign) in [(*a, *a, 1.0), (*b, *b, 1.0), (*a, *b, -1.0), (*b, *a, -1.0)] {
            for r in 0..3 {
                for c in 0..3 {
                    let (i, j) = (3 * na + r, 3 * nb + c);
                    if i >= j
                        && let Some(slot) = k.slot(i, j)
                    {
                        k.values_mut()[slot] += sign * kt[(r, c)];
                    }
                }
            }
        }
    }
    let mass: Vec<f64> = masses.iter().flat_map(|&m| [m; 3]).collect();
    // The six rigid motions: translations and rotations about the centre of mass.
    let mut rigid = vec![vec![0.0; dim]; 6];
    for (i, r) in rest.iter().enumerate() {
        for c in 0..3 {
            rigid[c][3 * i + c] = 1.0;
            let mut e = Vector3::zeros();
            e[c] = 1.0;
            let w = e.cross(r);
            for d in 0..3 {
                rigid[3 + c][3 * i + d] = w[d];
            }
        }
    }
    let modes = nape_linalg::lowest_modes(&k, &mass, &rigid, count, 1e-8)?;
    let mut phi = vec![0.0; dim * count];
    for (kk, v) in modes.vectors.iter().enumerate() {
        for (row, x) in v.iter().enumerate() {
            phi[row * count + kk] = *x;
        }
    }
    Ok((modes.values, phi))
}

impl World {
    /// Replaces every connected FE piece by a frame (a dynamic body appended to `bodies`)
    /// and its lowest [`crate::Options::reduced_modes`] modes; converts the points on its
    /// nodes and drops its elements from the evaluation.
    pub(super) fn reduce_pieces(&mut self, model: &Model) -> Result<(), RuntimeError> {
        let count = self.options.reduced_modes;
        let np = self.x.len();
        // The connected pieces: their elements, nodes (particles) and each node's place.
        let mut piece_of_node: Vec<Option<usize>> = vec![None; np];
        let mut pieces: Vec<Vec<usize>> = Vec::new();
        for (f, fe) in model.fe_bodies.iter().enumerate() {
            let offsets = fe.connectivity_offsets();
            let conns: Vec<&[u32]> = (0..fe.element_kinds.len())
                .map(|e| &fe.connectivity[offsets[e]..offsets[e + 1]])
                .collect();
            let labels = nape_format::connected_pieces(fe.nodes.len(), &conns);
            let base = self.fe_node_offsets[f];
            let first = pieces.len();
            for (c, &l) in conns.iter().zip(&labels) {
                for &n in c.iter() {
                    piece_of_node[base + n as usize] = Some(first + l);
                }
            }
            let n_pieces = labels.iter().copied().max().map_or(0, |m| m + 1);
            pieces.resize(first + n_pieces, Vec::new());
        }
        // Ties join the pieces of one muscle into one reduced piece; they become part of its
        // modal stiffness and are no longer evaluated as springs.
        let node_particle = |a: u32| match model.anchors.get(a as usize) {
            Some(Anchor::FeNode { fe_body, node }) => self
                .fe_node_offsets
                .get(*fe_body as usize)
                .map(|o| o + *node as usize),
            _ => None,
        };
        let mut ties: Vec<(usize, usize, usize)> = (0..model.springs.len())
            .filter(|&s| model.springs.kind[s] == SpringKind::Tie)
            .filter_map(|s| {
                let [a, b] = model.springs.anchors[s];
                Some((s, node_particle(a)?, node_particle(b)?))
            })
            .filter(|&(_, a, b)| piece_of_node[a].is_some() && piece_of_node[b].is_some())
            .collect();
        let merged = join_tied_pieces(&mut piece_of_node, pieces.len(), &mut ties, &self.x);
        let mut pieces: Vec<Vec<usize>> = vec![Vec::new(); merged];
        for (e, el) in self.elements.iter().enumerate() {
            if let Some(p) = piece_of_node[el.nodes[0] as usize] {
                pieces[p].push(e);
            }
        }
        // Every FE node is in a piece.
        let fe_nodes = self.fe_node_offsets.last().copied().unwrap_or(0);
        if let Some(n) = (0..fe_nodes).find(|&n| piece_of_node[n].is_none()) {
            return Err(RuntimeError::Unsupported(format!(
                "FE node particle {n} is in no element: a model with loose FE nodes cannot be \
                 reduced"
            )));
        }
        // The pieces reduced: those of at least `reduced_min_nodes` nodes (smaller ones stay
        // full FE), numbered in order.
        let mut piece_nodes: Vec<Vec<usize>> = vec![Vec::new(); pieces.len()];
        for (n, p) in piece_of_node.iter().enumerate() {
            if let Some(p) = *p {
                piece_nodes[p].push(n);
            }
        }
        let min_nodes = self.options.reduced_min_nodes;
        let mut reduced_index = vec![None; pieces.len()];
        let mut chosen = Vec::new();
        for (p, nodes) in piece_nodes.iter().enumerate() {
            if nodes.len() >= min_nodes {
                reduced_index[p] = Some(chosen.len());
                chosen.push(p);
            }
        }
        let mut owner: Vec<Option<(usize, usize)>> = vec![None; np];
        for (c, &p) in chosen.iter().enumerate() {
            for (local, &n) in piece_nodes[p].iter().enumerate() {
                owner[n] = Some((c, local));
            }
        }
        ties.retain(|&(_, a, _)| piece_of_node[a].is_some_and(|p| reduced_index[p].is_some()));
        // The unknowns without those nodes: the free particles renumbered in order, the
        // bodies' move down.
        self.free = (0..np).filter(|&n| owner[n].is_none()).collect();
        self.dof_of = vec![usize::MAX; np];
        for (i, &n) in self.free.iter().enumerate() {
            self.dof_of[n] = 3 * i;
        }
        let removed = 3 * (np - self.free.len());
        self.ndof -= removed;
        for b in &mut self.bodies {
            if let Some(d) = b.dof.as_mut() {
                *d -= removed;
            }
        }
        for row in &mut self.rows {
            for side in row.sides.iter_mut().flatten() {
                side.1 -= removed;
            }
        }
        let mut built = Vec::with_capacity(chosen.len());
        for &p in &chosen {
            let elements = &pieces[p];
            let nodes = &piece_nodes[p];
            let masses: Vec<f64> = nodes.iter().map(|&n| self.mass[n]).collect();
            let mass: f64 = masses.iter().sum();
            let c0 = nodes
                .iter()
                .zip(&masses)
                .fold(Vector3::zeros(), |a, (&n, m)| a + self.x[n] * *m)
                / mass;
            let rest: Vec<Vector3<f64>> = nodes.iter().map(|&n| self.x[n] - c0).collect();
            let mut inertia = Matrix3::zeros();
            for (r, m) in rest.iter().zip(&masses) {
                inertia += (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * *m;
            }
            if inertia.cholesky().is_none() {
                return Err(RuntimeError::Unsupported(format!(
                    "a reduced FE piece of {} nodes has no positive definite inertia",
                    nodes.len()
                )));
            }
            let local_of = |n: usize| owner[n].map_or(0, |o| o.1);
            let elem: Vec<(&Element, Vec<usize>)> = elements
                .iter()
                .map(|&e| {
                    let el = &self.elements[e];
                    let k = el.element.kind().node_count();
                    let local = el.nodes[..k]
                        .iter()
                        .map(|&n| local_of(n as usize))
                        .collect();
                    (&el.element, local)
                })
                .collect();
            let tie_blocks: Vec<(usize, usize, Matrix3<f64>)> = ties
                .iter()
                .filter(|&&(_, a, _)| piece_of_node[a] == Some(p))
                .map(|&(s, a, b)| {
                    let (k, l0) = (model.springs.k[s], model.springs.rest_length[s]);
                    let d = self.x[b] - self.x[a];
                    let stiffness = if l0 >= crate::spring::MIN_LENGTH && d.norm() > 0.0 {
                        let n = d.normalize();
                        n * n.transpose() * k
                    } else {
                        Matrix3::identity() * k
                    };
                    (local_of(a), local_of(b), stiffness)
                })
                .collect();
            let (values, phi) = lowest_modes(&rest, &masses, &elem, &tie_blocks, count)?;
            let rayleigh = self.elements[elements[0]].rayleigh;
            let frame = self.bodies.len();
            let dof = self.ndof;
            self.ndof += 6 + values.len();
            self.bodies.push(Rigid {
                motion: Motion::Dynamic,
                mass,
                inertia,
                com_local: Vector3::zeros(),
                pos: c0,
                rot: UnitQuaternion::identity(),
                v: Vector3::zeros(),
                w: Vector3::zeros(),
                dof: Some(dof),
            });
            let r = values.len();
            built.push(Piece {
                frame,
                qdof: dof + 6,
                nodes: nodes.clone(),
                rest,
                phi,
                values,
                alpha: rayleigh.alpha,
                beta: rayleigh.beta,
                q: vec![0.0; r],
                qd: vec![0.0; r],
                q0: vec![0.0; r],
                qd0: vec![0.0; r],
            });
        }
        self.elements
            .retain(|el| owner[el.nodes[0] as usize].is_none());
        for el in &mut self.elements {
            for k in 0..el.element.kind().node_count() {
                el.dofs[k] = self.dof_of[el.nodes[k] as usize] as u32;
            }
        }
        for &(s, _, _) in &ties {
            self.absorbed[s] = true;
        }
        self.pieces = built;
        // Points on the pieces' nodes.
        for p in 0..self.points.len() {
            let Point::Particles { n, idx, w } = self.points[p] else {
                continue;
            };
            let owners: Vec<Option<(usize, usize)>> =
                idx[..n].iter().map(|&i| owner[i as usize]).collect();
            if owners.iter().all(Option::is_none) {
                continue;
            }
            let piece = owners[0].map_or(usize::MAX, |o| o.0);
            if owners.iter().any(|o| o.map(|o| o.0) != Some(piece)) {
                return Err(RuntimeError::Unsupported(format!(
                    "point {p} interpolates nodes of more than one FE piece (or a reduced and \
                     a free particle)"
                )));
            }
            let pc = &self.pieces[piece];
            let r = pc.modes();
            let mut rest = Vector3::zeros();
            let mut phi = vec![0.0; 3 * r];
            for (k, o) in owners.iter().enumerate() {
                let local = o.map_or(0, |o| o.1);
                rest += pc.rest[local] * w[k];
                for c in 0..3 {
                    for m in 0..r {
                        phi[c * r + m] += w[k] * pc.phi[(3 * local + c) * r + m];
                    }
                }
            }
            self.points[p] = Point::Reduced(self.embedded.len());
            self.embedded.push(EmbeddedPoint {
                piece,
                rest,
                phi,
                now: (rest, Vector3::zeros()),
            });
        }
        self.reduced_owner = owner;
        self.force = vec![0.0; self.ndof];
        self.force0 = vec![0.0; self.ndof];
        self.kd = vec![0.0; self.ndof];
        self.bodies0 = self.bodies.clone();
        self.body_rot_factor = self
            .bodies
            .iter()
            .map(|b| b.rot.to_rotation_matrix().into_inner())
            .collect();
        self.sync_pieces();
        Ok(())
    }

    /// A new point at local node `local` of `piece` (for forces set on the node).
    pub(super) fn node_point(&mut self, piece: usize, local: usize) -> usize {
        let pc = &self.pieces[piece];
        let r = pc.modes();
        let mut phi = vec![0.0; 3 * r];
        for c in 0..3 {
            phi[c * r..(c + 1) * r]
                .copy_from_slice(&pc.phi[(3 * local + c) * r..(3 * local + c + 1) * r]);
        }
        let mut point = EmbeddedPoint {
            piece,
            rest: pc.rest[local],
            phi,
            now: (Vector3::zeros(), Vector3::zeros()),
        };
        point.now = point.offset(&pc.q, &pc.qd);
        self.embedded.push(point);
        self.points.push(Point::Reduced(self.embedded.len() - 1));
        self.points.len() - 1
    }

    /// The rotational geometric stiffness of force `f` (world frame) acting at `point`, if
    /// the point is on a reduced piece: the frame's torque `s × Rᵀ f` changes with the
    /// frame's rotation `δθ` through `Rᵀ f` as `[s]× [Rᵀ f]× δθ`; its symmetric part
    /// `(s · f̃) I − (f̃ sᵀ + s f̃ᵀ) / 2`, clamped to its positive eigenvalues so that the
    /// system stays definite, is added to the frame's angular block (and to `K δ`). A light
    /// frame pulled hard at a lever arm rotates stably with it; without it the rotation is
    /// integrated explicitly in that term (on the sample model's small pieces, which its
    /// springs pull with hundreds of newtons, that blows up at any step).
    pub(super) fn stamp_frame_geometric(
        &mut self,
        point: usize,
        f: &Vector3<f64>,
        asm: &mut Assembly,
        hth: f64,
        delta: Option<&[f64]>,
    ) {
        let Point::Reduced(e) = self.points[point] else {
            return;
        };
        let (b, s, _) = self.embedded_offset(e);
        let Some(dof) = b.dof else { return };
        let fb = b.rot.inverse() * f;
        self.stamp_lever(dof, &s, &fb, asm, hth, delta);
    }

    /// The frame of embedded point `e`, its offset in the frame and the offset's rate.
    pub(super) fn embedded_offset(&self, e: usize) -> (&Rigid, Vector3<f64>, Vector3<f64>) {
        let ep = &self.embedded[e];
        let (s, sd) = ep.now;
        (&self.bodies[self.pieces[ep.piece].frame], s, sd)
    }

    /// Sets the pieces' node positions and velocities from their frames and modes.
    pub(super) fn sync_pieces(&mut self) {
        for ep in &mut self.embedded {
            let piece = &self.pieces[ep.piece];
            ep.now = ep.offset(&piece.q, &piece.qd);
        }
        for piece in &self.pieces {
            let b = &self.bodies[piece.frame];
            for (i, &n) in piece.nodes.iter().enumerate() {
                let (s, sd) = piece.node_offset(i);
                self.x[n] = b.point(&s);
                self.v[n] = b.point_velocity(&s) + b.rot * sd;
            }
        }
    }

    /// The pieces' modal forces (linear stiffness `λ`, Rayleigh `α + β λ`) and their
    /// frames' Rayleigh α drag, energies, diagonal blocks of `A` and `K δ`.
    pub(super) fn evaluate_pieces(
        &mut self,
        asm: &mut Option<(&mut Assembly, f64)>,
        delta: Option<&[f64]>,
        potential: &mut f64,
        kinetic: &mut f64,
    ) {
        for piece in &self.pieces {
            let b = &self.bodies[piece.frame];
            let Some(fdof) = b.dof else { continue };
            let drag_v = b.v * (piece.alpha * b.mass);
            let drag_w = b.inertia * b.w * piece.alpha;
            for c in 0..3 {
                self.force[fdof + c] -= drag_v[c];
                self.force[fdof + 3 + c] -= drag_w[c];
            }
            if let Some((a, hth)) = asm.as_mut() {
                let hth = *hth;
                for c in 0..3 {
                    a.add(fdof + c, fdof + c, hth * piece.alpha * b.mass);
                }
                for r in 0..3 {
                    for c in 0..=r {
                        a.add(
                            fdof + 3 + r,
                            fdof + 3 + c,
                            hth * piece.alpha * b.inertia[(r, c)],
                        );
                    }
                }
            }
            for (k, &lambda) in piece.values.iter().enumerate() {
                let d = piece.qdof + k;
                let damping = piece.alpha + piece.beta * lambda;
                self.force[d] -= lambda * piece.q[k] + damping * piece.qd[k];
                *potential += 0.5 * lambda * piece.q[k] * piece.q[k];
                *kinetic += 0.5 * piece.qd[k] * piece.qd[k];
                if let Some((a, hth)) = asm.as_mut() {
                    let hth = *hth;
                    a.add(d, d, 1.0 + hth * damping + hth * hth * lambda);
                    if let Some(dl) = delta {
                        self.kd[d] += lambda * dl[d];
                    }
                }
            }
        }
    }
}

/// Joins the pieces (`piece_of_node`, `count` of them) that `ties` (spring, particle,
/// particle) hold rigidly to each other, relabelling the nodes with the joined pieces'
/// numbers, and keeps in `ties` only those inside a joined piece; returns the number of
/// pieces. Rigidly means three ties or more whose ends span a plane on both sides: fewer
/// leave the two free to move against each other, a mechanism that linear modes cannot carry
/// through large motion, and those ties stay springs between two reduced pieces.
fn join_tied_pieces(
    piece_of_node: &mut [Option<usize>],
    count: usize,
    ties: &mut Vec<(usize, usize, usize)>,
    x: &[Vector3<f64>],
) -> usize {
    let piece = |n: usize| piece_of_node[n].unwrap_or(0);
    let mut ends: std::collections::BTreeMap<(usize, usize), TieEnds> = Default::default();
    for &(_, a, b) in ties.iter() {
        let (pa, pb) = (piece(a), piece(b));
        let (key, (xa, xb)) = if pa <= pb {
            ((pa, pb), (x[a], x[b]))
        } else {
            ((pb, pa), (x[b], x[a]))
        };
        let e = ends.entry(key).or_default();
        e.0.push(xa);
        e.1.push(xb);
    }
    ties.retain(|&(_, a, b)| {
        let (pa, pb) = (piece(a), piece(b));
        pa == pb
            || ends
                .get(&(pa.min(pb), pa.max(pb)))
                .is_some_and(|(ea, eb)| spans_a_plane(ea) && spans_a_plane(eb))
    });
    // Union–find over the pieces, then the roots numbered in order.
    fn root(joined: &mut [usize], mut p: usize) -> usize {
        while joined[p] != p {
            joined[p] = joined[joined[p]];
            p = joined[p];
        }
        p
    }
    let mut joined: Vec<usize> = (0..count).collect();
    for &(_, a, b) in ties.iter() {
        let (ra, rb) = (root(&mut joined, piece(a)), root(&mut joined, piece(b)));
        joined[ra.max(rb)] = ra.min(rb);
    }
    let mut number = vec![usize::MAX; count];
    let mut merged = 0;
    for p in 0..count {
        let r = root(&mut joined, p);
        if number[r] == usize::MAX {
            number[r] = merged;
            merged += 1;
        }
        number[p] = number[r];
    }
    for slot in piece_of_node.iter_mut().flatten() {
        *slot = number[*slot];
    }
    merged
}

/// The tie ends on either side of a pair of pieces.
type TieEnds = (Vec<Vector3<f64>>, Vec<Vector3<f64>>);

/// Whether `points` do not all lie on one line (to a thousandth of their extent).
fn spans_a_plane(points: &[Vector3<f64>]) -> bool {
    let Some(&p0) = points.first() else {
        return false;
    };
    let Some(&p1) = points.iter().max_by(|a, b| {
        (*a - p0)
            .norm_squared()
            .total_cmp(&(*b - p0).norm_squared())
    }) else {
        return false;
    };
    let axis = p1 - p0;
    let extent = axis.norm();
    extent > 0.0
        && points
            .iter()
            .any(|p| axis.cross(&(p - p0)).norm() / extent > 1e-3 * extent)
}
