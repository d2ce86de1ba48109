//! Recorders for nape simulations (docs/simulation.md).
//!
//! - [`mcap`]: an MCAP writer ([`McapRecorder`]) with Foxglove's JSON schemas
//!   (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`, embedded byte for byte from
//!   Foxglove's published definitions, MIT) and nape's raw channels (little-endian `f64`
//!   arrays, JSON records), written to a temporary file and renamed into place when closed.
//! - [`foxglove`]: the serde types of the Foxglove messages we write, with Foxglove's field
//!   names.
//! - [`vtu`]: VTK XML unstructured grids with mixed cells (triangles, tets, wedges, hexes)
//!   and a `.pvd` collection index for ParaView.
//! - [`atomic`]: write-to-temp-then-rename helpers.
//!
//! The recorders do IO (this crate is one of the export crates the architecture allows to
//! touch the filesystem); they know nothing about the runtime.

pub mod atomic;
pub mod foxglove;
pub mod mcap;
pub mod vtu;

pub use crate::mcap::{McapRecorder, RawLayout};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        source: ::mcap::McapError,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Json(#[from] serde_json::Error),
    /// The data given does not fit the mesh or layout.
    #[error("{0}")]
    Shape(String),
}
