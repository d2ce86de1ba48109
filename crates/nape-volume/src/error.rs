//! The error type of every nape-volume operation.

use nape_mesh::MeshDefect;

/// Why a volume mesh could not be made. Surface problems name what to fix (usually by
/// running the surface through `nape-clean` first).
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// The surface breaks the mesh invariants (bad index, NaN, no faces).
    #[error("the surface is not a valid mesh: {0}")]
    Defect(#[from] MeshDefect),
    /// The surface has holes.
    #[error(
        "the surface is open: {edges} boundary edges in {loops} holes (a volume needs a closed surface; close it with nape-clean)"
    )]
    OpenSurface {
        /// Edges with only one face.
        edges: usize,
        /// Boundary loops.
        loops: usize,
    },
    /// Some edges or vertices are shared by more than two faces or fans.
    #[error(
        "the surface is not manifold: {edges} non-manifold edges, {vertices} non-manifold vertices"
    )]
    NonManifold {
        /// Non-manifold edges.
        edges: usize,
        /// Non-manifold vertices.
        vertices: usize,
    },
    /// Neighbouring faces disagree about which side is outside.
    #[error(
        "the surface is not consistently oriented: neighbouring faces disagree about which side is outside"
    )]
    InconsistentOrientation,
    /// The faces point inward (a component encloses a negative volume).
    #[error(
        "the surface is inverted: its faces point inward (enclosed volume {volume_m3:.3e} m³); flip it with nape-clean"
    )]
    Inverted {
        /// The signed enclosed volume in m³.
        volume_m3: f64,
    },
    /// Triangles of the surface cross each other.
    #[error("the surface intersects itself: {count} pairs of triangles cross (first: faces {} and {})", first.0, first.1)]
    SelfIntersecting {
        /// Number of crossing pairs.
        count: usize,
        /// The first crossing pair (face indices).
        first: (u32, u32),
    },
    /// Faces with zero area or a repeated corner.
    #[error("the surface has {0} degenerate faces (zero area or a repeated corner)")]
    Degenerate(usize),
    /// An option is out of range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The extrusion could not produce any valid element.
    #[error("extrusion failed: {0}")]
    Extrusion(String),
}
