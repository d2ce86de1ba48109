//! The in-memory baked model: plain Rust values, SI units, no linear-algebra types.
//!
//! Conventions (also in `docs/baked-format.md`):
//! - vectors are `[f64; 3]` (x, y, z);
//! - rotations are unit quaternions `[w, x, y, z]` (scalar first);
//! - inertia tensors are `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`, the entries of the symmetric
//!   tensor `I = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]` (so `Ixy = -∫ x y dm`),
//!   about the centre of mass, along the body-frame axes;
//! - every index is a `u32`, zero-based.

/// A whole baked model: what `nape-bake` writes and a runtime steps.
///
/// The format name, format version, units and content digest are not fields: the writer
/// always writes the current version in SI units and computes the digest; [`crate::Manifest`]
/// reports them for a file that was read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Model {
    /// Which tool made the model, from which inputs.
    pub provenance: Provenance,
    /// Rigid bodies (bones, cartilage, the merged base).
    pub bodies: Vec<Body>,
    /// Joints between rigid bodies.
    pub joints: Vec<Joint>,
    /// Hill-type point-to-point actuators.
    pub actuators: Vec<Actuator>,
    /// Every spring (epidermal, connecting, constraint, crossed, tie), struct-of-arrays.
    pub springs: Springs,
    /// Deformable (finite-element) bodies.
    pub fe_bodies: Vec<FeBody>,
    /// The points springs and actuators attach to; they refer to these by index.
    pub anchors: Vec<Anchor>,
    /// The skin: mass points, render triangles, its springs and per-vertex binding.
    pub skin: Skin,
    /// The scene the model was baked for, if any.
    pub scene: Option<Scene>,
    /// How a head motion is spread over the joints (format 1.1): per joint, in joint order,
    /// the share `[flexion/extension, lateral bending, axial rotation]` of a whole-head
    /// rotation that the joint takes about its x, y and z axes (each column sums to 1 over the
    /// joints, or is all 0). Empty when the model carries no such rule.
    pub head_shares: Vec<[f64; 3]>,
}

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Provenance {
    /// Name of the tool that wrote the file (e.g. `nape-bake`).
    pub tool: String,
    /// Version of that tool.
    pub tool_version: String,
    /// SHA-256 of the pipeline description (64 lowercase hex digits), empty if none.
    pub pipeline_sha256: String,
    /// Every input file with its hash, in the order the tool lists them.
    pub inputs: Vec<InputFile>,
    /// The attribution the source data requires of anything derived from it (BodyParts3D's
    /// CC BY-SA notice, for example); empty if none.
    pub attribution: String,
}

/// One input file of a bake.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct InputFile {
    /// Path as the tool was given it (informative only).
    pub path: String,
    /// SHA-256 of the file's bytes, 64 lowercase hex digits.
    pub sha256: String,
}

/// A rigid transform: the pose of a frame in another frame.
///
/// A point `p` given in the inner frame is `rotation * p + translation` in the outer frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Origin of the inner frame in the outer frame, metres.
    pub translation: [f64; 3],
    /// Orientation of the inner frame in the outer frame: unit quaternion `[w, x, y, z]`.
    pub rotation: [f64; 4],
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        translation: [0.0; 3],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

/// How a rigid body moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Motion {
    /// Never moves (ground).
    Static = 0,
    /// Moved by prescribed trajectories, not by forces.
    Kinematic = 1,
    /// Integrated from forces.
    Dynamic = 2,
}

impl Motion {
    /// The file tag.
    pub fn tag(self) -> u8 {
        self as u8
    }
    /// The motion for a file tag, if the tag is known.
    pub fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            0 => Some(Motion::Static),
            1 => Some(Motion::Kinematic),
            2 => Some(Motion::Dynamic),
            _ => None,
        }
    }
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Unique name (e.g. `C3`).
    pub name: String,
    /// Anatomical role (free text shared with the manifests, e.g. `vertebra`).
    pub role: String,
    /// Static, kinematic or dynamic.
    pub motion: Motion,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass in body-frame axes, kg m²:
    /// `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` (tensor entries, not products of inertia).
    pub inertia: [f64; 6],
    /// Pose of the body frame in the world at rest.
    pub rest_pose: Pose,
    /// Render/collision surface vertices in the body frame, m.
    pub surface_vertices: Vec<[f64; 3]>,
    /// Surface triangles (indices into `surface_vertices`, counter-clockwise seen from outside).
    pub surface_triangles: Vec<[u32; 3]>,
}

/// The kind of a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Three rotational degrees of freedom (intrinsic X-Y-Z Euler angles, see [`Joint::limits`]).
    Ball,
    /// One rotational degree of freedom about `axis`, a unit vector in the joint frame
    /// (the same in the parent's and the child's joint frame at zero angle).
    Revolute {
        /// Unit rotation axis in the joint frame.
        axis: [f64; 3],
    },
}

impl JointKind {
    /// The file tag: 0 ball, 1 revolute.
    pub fn tag(&self) -> u8 {
        match self {
            JointKind::Ball => 0,
            JointKind::Revolute { .. } => 1,
        }
    }
    /// Number of rotational degrees of freedom (3 or 1).
    pub fn dofs(&self) -> usize {
        match self {
            JointKind::Ball => 3,
            JointKind::Revolute { .. } => 1,
        }
    }
}

/// A joint between two rigid bodies.
///
/// The joint frame is fixed on each body (`parent_frame`, `child_frame`, each the pose of the
/// joint frame in that body's frame). The joint's configuration is the rotation of the
/// child's joint frame relative to the parent's, `R = R_parent_frameᵀ R_child_frame`
/// (in world terms), with the two frame origins coinciding.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Unique name (e.g. `C2-C3`).
    pub name: String,
    /// Ball or revolute.
    pub kind: JointKind,
    /// Index of the parent body.
    pub parent: u32,
    /// Index of the child body (different from the parent).
    pub child: u32,
    /// Pose of the joint frame in the parent body's frame.
    pub parent_frame: Pose,
    /// Pose of the joint frame in the child body's frame.
    pub child_frame: Pose,
    /// `[min, max]` per degree of freedom, rad. Ball: the intrinsic X-Y'-Z'' Euler angles
    /// `(a, b, c)` of the relative rotation, `R = Rx(a) Ry(b) Rz(c)`. Revolute: row 0 is the
    /// angle about the axis (right-handed); rows 1 and 2 are `[0, 0]`. `min == max` locks the
    /// degree of freedom.
    pub limits: [[f64; 2]; 3],
}

/// A linearized Hill-type point-to-point actuator (ArtiSynth's Peck axial muscle).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Unique name (e.g. `anterior_digastric_left`).
    pub name: String,
    /// The two end anchors (indices into [`Model::anchors`]).
    pub anchors: [u32; 2],
    /// Maximum isometric force f_o, N.
    pub f_o: f64,
    /// Optimal length l_o, m.
    pub l_o: f64,
    /// Length at which the passive force saturates, l_max, m.
    pub l_max: f64,
    /// Passive fraction γ (dimensionless).
    pub gamma: f64,
    /// Damping d_m on the strain rate, N (force per unit strain rate, strain rate in 1/s).
    pub d_m: f64,
    /// Tendon ratio r: tendon length r · l_o (dimensionless, 0 ≤ r < 1).
    pub tendon_ratio: f64,
}

/// The kind of a spring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum SpringKind {
    /// Skin edge of the epidermal mass-spring network.
    Epidermal = 0,
    /// Skin vertex to its projection on the underlying body.
    Connecting = 1,
    /// Soft constraint: FE node to its projection on a bone.
    Constraint = 2,
    /// Crossed elastic strand (cricoid–base, hyoid–thyroid membranes).
    Crossed = 3,
    /// Tie (1.2): an FE node to a node of another connected piece of the same FE body,
    /// bridging a gap the volume meshing left inside one muscle.
    Tie = 4,
}

impl SpringKind {
    /// The file tag.
    pub fn tag(self) -> u8 {
        self as u8
    }
    /// The kind for a file tag, if the tag is known.
    pub fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            0 => Some(SpringKind::Epidermal),
            1 => Some(SpringKind::Connecting),
            2 => Some(SpringKind::Constraint),
            3 => Some(SpringKind::Crossed),
            4 => Some(SpringKind::Tie),
            _ => None,
        }
    }
}

/// Every spring of the model as parallel arrays (one entry per spring in each).
///
/// Force: `f = k (l − rest_length) + d ė`, with `ė = l̇ / rest_length`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Springs {
    /// Kind of each spring.
    pub kind: Vec<SpringKind>,
    /// The two end anchors of each spring (indices into [`Model::anchors`]).
    pub anchors: Vec<[u32; 2]>,
    /// Stiffness, N/m.
    pub k: Vec<f64>,
    /// Damping on the strain rate, N (force per unit strain rate, strain rate in 1/s).
    pub d: Vec<f64>,
    /// Rest length, m.
    pub rest_length: Vec<f64>,
}

impl Springs {
    /// Number of springs (the length of `kind`; [`Model::validate`] checks the others agree).
    pub fn len(&self) -> usize {
        self.kind.len()
    }
    /// Whether there are no springs.
    pub fn is_empty(&self) -> bool {
        self.kind.is_empty()
    }
    /// Appends one spring and returns its index.
    pub fn push(
        &mut self,
        kind: SpringKind,
        anchors: [u32; 2],
        k: f64,
        d: f64,
        rest_length: f64,
    ) -> u32 {
        let index = self.kind.len();
        self.kind.push(kind);
        self.anchors.push(anchors);
        self.k.push(k);
        self.d.push(d);
        self.rest_length.push(rest_length);
        u32::try_from(index).unwrap_or(u32::MAX)
    }
}

/// A finite-element type, tagged by its VTK cell type number; nodes in VTK order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum ElementKind {
    /// Linear tetrahedron, VTK_TETRA (10), 4 nodes.
    Tet4 = 10,
    /// Linear hexahedron, VTK_HEXAHEDRON (12), 8 nodes.
    Hex8 = 12,
    /// Linear wedge, VTK_WEDGE (13), 6 nodes.
    Wedge6 = 13,
}

impl ElementKind {
    /// The file tag (the VTK cell type).
    pub fn tag(self) -> u8 {
        self as u8
    }
    /// The kind for a file tag, if the tag is known.
    pub fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            10 => Some(ElementKind::Tet4),
            12 => Some(ElementKind::Hex8),
            13 => Some(ElementKind::Wedge6),
            _ => None,
        }
    }
    /// Number of nodes.
    pub fn nodes(self) -> usize {
        match self {
            ElementKind::Tet4 => 4,
            ElementKind::Wedge6 => 6,
            ElementKind::Hex8 => 8,
        }
    }
}

/// Linear elastic material of an FE body (corotated at run time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (dimensionless).
    pub poisson_ratio: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// Rayleigh mass-proportional damping α, 1/s.
    pub rayleigh_alpha: f64,
    /// Rayleigh stiffness-proportional damping β, s.
    pub rayleigh_beta: f64,
}

/// A deformable body meshed with linear tets, wedges and hexes (mixed allowed).
#[derive(Debug, Clone, PartialEq)]
pub struct FeBody {
    /// Unique name (e.g. `sternocleidomastoid_left`).
    pub name: String,
    /// Rest node positions in the world frame, m.
    pub nodes: Vec<[f64; 3]>,
    /// Lumped (diagonal) node masses, kg, one per node.
    pub node_masses: Vec<f64>,
    /// Type of each element.
    pub element_kinds: Vec<ElementKind>,
    /// Node indices (into `nodes`) of every element, concatenated in element order, each
    /// element's nodes in VTK order.
    pub connectivity: Vec<u32>,
    /// Rest volume of each element, m³.
    pub rest_volumes: Vec<f64>,
    /// The material.
    pub material: Material,
}

/// The connected pieces of a mesh whose `elements` (node lists, indices below `node_count`)
/// share nodes: per element, the number of its piece, pieces numbered in order of their first
/// element.
pub fn connected_pieces(node_count: usize, elements: &[&[u32]]) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..node_count).collect();
    for e in elements.iter().filter(|e| !e.is_empty()) {
        let r = find(&mut parent, e[0] as usize);
        for &n in &e[1..] {
            let q = find(&mut parent, n as usize);
            parent[q] = r;
        }
    }
    label(elements.len(), |e| {
        elements[e]
            .first()
            .map_or(usize::MAX, |&n| find(&mut parent, n as usize))
    })
}

/// Like [`connected_pieces`], but elements are joined only through shared faces (three or
/// more shared nodes): elements that meet at one node or one edge are hinged to each other,
/// not joined.
pub fn face_connected_pieces(node_count: usize, elements: &[&[u32]]) -> Vec<usize> {
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); node_count];
    for (e, nodes) in elements.iter().enumerate() {
        for &n in *nodes {
            around[n as usize].push(e);
        }
    }
    let mut parent: Vec<usize> = (0..elements.len()).collect();
    for at_node in &around {
        for (i, &a) in at_node.iter().enumerate() {
            for &b in &at_node[i + 1..] {
                if elements[a]
                    .iter()
                    .filter(|n| elements[b].contains(n))
                    .count()
                    >= 3
                {
                    let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                    parent[rb] = ra;
                }
            }
        }
    }
    label(elements.len(), |e| find(&mut parent, e))
}

/// The root of `x` in a union-find forest, halving paths on the way.
fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Numbers the roots `root(e)` of elements `0..count` in order of first appearance.
fn label(count: usize, mut root: impl FnMut(usize) -> usize) -> Vec<usize> {
    let mut label = std::collections::HashMap::new();
    (0..count)
        .map(|e| {
            let r = root(e);
            let next = label.len();
            *label.entry(r).or_insert(next)
        })
        .collect()
}

impl FeBody {
    /// Start of each element's nodes in `connectivity`, plus the total at the end
    /// (length `element_kinds.len() + 1`).
    pub fn connectivity_offsets(&self) -> Vec<usize> {
        let mut offsets = Vec::with_capacity(self.element_kinds.len() + 1);
        let mut at = 0usize;
        offsets.push(at);
        for kind in &self.element_kinds {
            at += kind.nodes();
            offsets.push(at);
        }
        offsets
    }
}

/// Maximum number of nodes of an element, the width of [`Anchor::FeElement`] weights.
pub const MAX_ELEMENT_NODES: usize = 8;

/// A point springs and actuators attach to.
#[derive(Debug, Clone, PartialEq)]
pub enum Anchor {
    /// A fixed point in the world, m.
    World {
        /// The point, world frame.
        point: [f64; 3],
    },
    /// A point fixed in a rigid body's frame.
    Rigid {
        /// Body index.
        body: u32,
        /// The point in the body frame, m.
        point: [f64; 3],
    },
    /// A point embedded in an FE element: `Σ weights[i] · node(element, i)`.
    FeElement {
        /// FE body index.
        fe_body: u32,
        /// Element index within that FE body.
        element: u32,
        /// Shape-function weights per element node in VTK order; entries past the element's
        /// node count are zero.
        weights: [f64; MAX_ELEMENT_NODES],
    },
    /// An FE node itself.
    FeNode {
        /// FE body index.
        fe_body: u32,
        /// Node index within that FE body.
        node: u32,
    },
    /// A skin vertex (a mass point of the skin network).
    SkinVertex {
        /// Skin vertex index.
        vertex: u32,
    },
}

impl Anchor {
    /// The file tag: 0 world, 1 rigid, 2 FE element, 3 FE node, 4 skin vertex.
    pub fn tag(&self) -> u8 {
        match self {
            Anchor::World { .. } => 0,
            Anchor::Rigid { .. } => 1,
            Anchor::FeElement { .. } => 2,
            Anchor::FeNode { .. } => 3,
            Anchor::SkinVertex { .. } => 4,
        }
    }
}

/// How a skin vertex follows the body under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum BindingKind {
    /// Not simulated: moves rigidly with its carrier anchor (rigid or world).
    Static = 0,
    /// Simulated, tied by a connecting spring to a rigid anchor.
    Rigid = 1,
    /// Simulated, tied by a connecting spring to an FE anchor (element or node).
    Fe = 2,
}

impl BindingKind {
    /// The file tag.
    pub fn tag(self) -> u8 {
        self as u8
    }
    /// The kind for a file tag, if the tag is known.
    pub fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            0 => Some(BindingKind::Static),
            1 => Some(BindingKind::Rigid),
            2 => Some(BindingKind::Fe),
            _ => None,
        }
    }
}

/// The binding of one skin vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkinBinding {
    /// Static, bound to a rigid body, or bound to an FE body.
    pub kind: BindingKind,
    /// Static: the anchor that carries the vertex (its rest position). Bound: the anchor at
    /// the body end of the vertex's connecting spring.
    pub anchor: u32,
}

/// The skin.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Skin {
    /// Rest vertex positions, world frame, m.
    pub vertices: Vec<[f64; 3]>,
    /// Mass of each vertex as a point of the mass-spring network, kg (0 for static ones).
    pub vertex_masses: Vec<f64>,
    /// Render triangles (indices into `vertices`).
    pub triangles: Vec<[u32; 3]>,
    /// The springs (indices into [`Model::springs`], strictly increasing) of the skin:
    /// its epidermal network and its connecting springs.
    pub springs: Vec<u32>,
    /// One binding per vertex.
    pub bindings: Vec<SkinBinding>,
}

/// A prescribed joint trajectory: piecewise-linear keyframes.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrack {
    /// Joint index.
    pub joint: u32,
    /// Keyframe times, s, strictly increasing.
    pub times: Vec<f64>,
    /// Value per keyframe and degree of freedom, rad (the joint's limit parameterisation;
    /// revolute joints use column 0 and keep columns 1 and 2 zero).
    pub values: Vec<[f64; 3]>,
}

/// An actuator activation trajectory: piecewise-linear keyframes.
#[derive(Debug, Clone, PartialEq)]
pub struct ActivationTrack {
    /// Actuator index.
    pub actuator: u32,
    /// Keyframe times, s, strictly increasing.
    pub times: Vec<f64>,
    /// Activation α per keyframe (0 to 1).
    pub values: Vec<f64>,
}

/// The scene a model was baked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Scene name (e.g. `flexion`).
    pub name: String,
    /// Duration, s.
    pub duration: f64,
    /// Gravity, m/s², world frame.
    pub gravity: [f64; 3],
    /// Region of interest: `[z_min, z_max]` in the world frame, m.
    pub roi_z: [f64; 2],
    /// Driven joints, at most one track per joint, in increasing joint order.
    pub joint_tracks: Vec<JointTrack>,
    /// Actuator activations, at most one track per actuator, in increasing actuator order.
    pub activation_tracks: Vec<ActivationTrack>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_join_through_nodes_or_only_through_faces() {
        // Hexahedra 0 and 1 share a face (4 nodes), 1 and 2 an edge (2 nodes), 2 and 3
        // nothing.
        let hexes: [&[u32]; 4] = [
            &[0, 1, 2, 3, 4, 5, 6, 7],
            &[1, 8, 9, 2, 5, 10, 11, 6],
            &[9, 12, 13, 14, 11, 15, 16, 17],
            &[20, 21, 22, 23, 24, 25, 26, 27],
        ];
        assert_eq!(connected_pieces(28, &hexes), vec![0, 0, 0, 1]);
        assert_eq!(face_connected_pieces(28, &hexes), vec![0, 0, 1, 2]);
    }
}
