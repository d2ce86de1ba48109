//! Volume meshes for nape's finite-element muscles: linear tet, wedge and hex cells,
//! ray-cast hexahedral extrusion of a muscle surface ([`extrude`]), TetGen
//! tetrahedralization ([`tetrahedralize`]), element quality ([`quality`]), and export to
//! VTU ([`vtu`]) and Gmsh `.msh` 4.1 ([`gmsh`]).
//!
//! Units: metres everywhere (volumes in m³). Cells use VTK's node order.
//!
//! **Licence:** this crate depends on `tetgen-sys`, which links TetGen (AGPL-3.0-or-later),
//! so it is AGPL-3.0-or-later as well. Only `tetgen-sys`, this crate and the `nape-volume`
//! tool carry that licence; nothing else in nape may depend on them.

pub mod check;
pub mod error;
pub mod extrude;
pub mod gmsh;
pub mod mesh;
pub mod quality;
pub mod tet;
pub mod vtu;

pub use check::check_solid_surface;
pub use error::VolumeError;
pub use extrude::{ExtrudeOptions, ExtrudeOutcome, ExtrudeStats, QuadStrategy, extrude};

pub use mesh::{Cell, CellKind, Point, VolumeMesh, VolumeMeshDefect};
pub use quality::{CellQuality, QualitySummary, mesh_quality, summarize};
pub use tet::{TetOptions, TetOutcome, TetRunner, tetrahedralize};
pub use tetgen_sys;
pub use vtu::{DataArray, DataValues, VtuData, VtuEncoding, write_vtu};
