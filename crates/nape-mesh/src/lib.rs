//! Surface meshes for nape: an indexed polygon mesh in metres, readers and writers for the
//! formats riggers export (OBJ, STL, PLY, OFF, glTF), topology queries, and the cleaning
//! operations behind `nape-clean`.

pub mod clean;
pub mod error;
pub mod io;
pub mod mesh;
pub mod topology;
pub mod units;

pub use error::MeshError;
pub use mesh::{MeshDefect, Point, Polygon, SurfaceMesh, Vector};
pub use units::LengthUnit;
