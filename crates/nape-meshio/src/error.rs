//! The error type for reading and writing mesh files.

use std::path::PathBuf;

use nape_mesh::MeshDefect;

use crate::MeshFormat;

/// Why a mesh file could not be read or written. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file extension is not a mesh format nape reads or writes.
    #[error("{}: unknown mesh format (expected .obj, .stl, .ply, .off, .gltf or .glb)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The format is known, but nape does not write it.
    #[error("{}: nape does not write {format} files (write .obj, .ply or .stl)", path.display())]
    UnsupportedWrite {
        /// The file.
        path: PathBuf,
        /// The format its extension names.
        format: MeshFormat,
    },
    /// The file's contents do not follow its format.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// One-based line number, for text formats when known.
        line: Option<usize>,
        /// What is wrong, without a trailing period.
        message: String,
    },
    /// The file parsed, but the mesh in it is unusable.
    #[error("{}: {defect}", path.display())]
    Defect {
        /// The file.
        path: PathBuf,
        /// What is wrong with the mesh.
        defect: MeshDefect,
    },
    /// The requested group (OBJ group or object, glTF mesh or node) is not in the file.
    #[error("{}: no group named {group:?} ({})", path.display(), list_available(available))]
    NoSuchGroup {
        /// The file.
        path: PathBuf,
        /// The requested name.
        group: String,
        /// The group names the file does have.
        available: Vec<String>,
    },
}

/// How [`MeshError::NoSuchGroup`] lists the groups a file has.
fn list_available(available: &[String]) -> String {
    const SHOWN: usize = 20;
    match available.len() {
        0 => "the file has no groups".to_string(),
        n if n <= SHOWN => format!("the file has: {}", available.join(", ")),
        n => format!(
            "the file has: {}, and {} more",
            available[..SHOWN].join(", "),
            n - SHOWN
        ),
    }
}

impl MeshError {
    /// The file the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            MeshError::Io { path, .. }
            | MeshError::UnknownFormat { path }
            | MeshError::UnsupportedWrite { path, .. }
            | MeshError::Parse { path, .. }
            | MeshError::Defect { path, .. }
            | MeshError::NoSuchGroup { path, .. } => path,
        }
    }
}
