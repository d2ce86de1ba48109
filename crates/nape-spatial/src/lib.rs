//! Spatial queries on triangle surfaces for nape: an OBB tree (Gottschalk, Lin & Manocha,
//! "OBBTree", SIGGRAPH 1996) answering closest-point queries and ray casts.
//!
//! # Algorithm
//! [`ObbTree`] is built top down. Each node's oriented box takes its axes from the
//! eigenvectors of the area-weighted covariance of its triangles (the continuous
//! distribution over their surface, Gottschalk et al. §4.1); when the axis-aligned box of
//! the same triangles has a smaller surface area it is used instead, which helps on
//! axis-aligned geometry. A node splits along its longest box axis at the mean of its
//! triangle centroids; if one side would be empty it tries the other axes, then the median.
//! Leaves hold at most four triangles. Nodes, triangles and ids live in flat arrays in
//! depth-first order (the two children of a node are adjacent), so a query allocates
//! nothing: it walks a fixed-size stack, visits the nearer child first and prunes every box
//! farther than the best hit so far (point–box distance in the box frame, or the slab test
//! for rays). Leaf triangles are tested exactly with Ericson's region-based closest-point
//! routine or Möller–Trumbore ([`closest_point_on_triangle`], [`ray_triangle`]), so the
//! tree returns the same distance as a brute-force scan over all triangles.
//!
//! # Units and frames
//! Positions are `f64` metres. A tree lives in the frame it was built in: the tree of a
//! rigid body is built once in the body frame, and callers transform query points and rays
//! into that frame (and results back) themselves.
//!
//! # Results
//! Hits carry the triangle index in the tree's input order (for a mesh, the order of
//! `SurfaceMesh::triangles`), the source face index and barycentric coordinates `[u, v, w]`
//! (summing to 1) of the point on the triangle's corners, which is what skin binding and
//! soft constraints store.

mod tree;
mod triangle;

pub use tree::{BuildError, ClosestHit, ObbTree, RayHit};
pub use triangle::{closest_point_on_triangle, ray_triangle};
