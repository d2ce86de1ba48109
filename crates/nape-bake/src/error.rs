//! Errors of a bake: each names the file and what is wrong with it.

use std::path::PathBuf;

/// Why a bake failed.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file could not be parsed or holds a bad value.
    #[error("{}: {message}", path.display())]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter of the pipeline file is bad.
    #[error("{}: {field}: {message}", file.display())]
    Parameter {
        /// The pipeline file.
        file: PathBuf,
        /// The field, dotted (`bake.muscle.density`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The artifacts disagree with each other (e.g. a binding made from other meshes).
    #[error("{}: {message} (rerun the stages that make it: `nape run` does)", path.display())]
    Stale {
        /// The artifact that disagrees.
        path: PathBuf,
        /// How.
        message: String,
    },
    /// The rig could not be built from the cleaned anatomy.
    #[error(transparent)]
    Rig(#[from] nape_rig::RigError),
    /// The scene file is bad or does not fit the model.
    #[error(transparent)]
    Scene(#[from] nape_scene::SceneError),
    /// The assembled model breaks a rule of the format (a bug or a hostile input).
    #[error("the assembled model is invalid: {0}")]
    Format(#[from] nape_format::FormatError),
}

impl BakeError {
    /// An [`BakeError::Input`] error.
    pub fn input(path: impl Into<PathBuf>, message: impl Into<String>) -> BakeError {
        BakeError::Input {
            path: path.into(),
            message: message.into(),
        }
    }
}
