//! Mesh file formats for nape (to be written).

pub mod error;

pub use error::MeshError;
