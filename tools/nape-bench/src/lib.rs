//! `nape-bench`: the runtime benchmark of issue 6 (docs/runtime.md, "Speed").
//!
//! On one baked model with its scene (by default the BodyParts3D flexion bake) it measures
//! steps per second on each thread count and Newton setting, the skin error of each against a
//! converged reference run, the load time and the peak memory; on the phantom baked at several
//! resolutions it measures how the time per step grows with the unknowns. The modules:
//!
//! - [`clock`] reads the wall clock, the on-CPU times (`/proc/thread-self/schedstat`,
//!   `/proc/self/stat`), the resident memory and the load average;
//! - [`models`] bakes the models: a pipeline run by the `nape` tool on a copy of the pipeline
//!   file (without its simulations), then the scene bake by the `nape_bake` library;
//! - [`reference`] loads a cached reference run (raw skin frames, with a JSON sidecar naming
//!   the model and settings) or computes and caches one;
//! - [`speed`] steps the model with one setting, timing each step and comparing each frame's
//!   skin with the reference;
//! - [`scaling`] measures the time per step of each resolution and fits the exponent;
//! - [`report`] holds the results and writes them as JSON and as a Markdown table.

pub mod clock;
pub mod models;
pub mod reference;
pub mod report;
pub mod scaling;
pub mod speed;

use std::path::PathBuf;

/// Why a benchmark could not run. Every variant names the file or the run it is about.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A model file is unreadable or invalid.
    #[error("{path}: {message}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The runtime refused a model.
    #[error("{what}: the runtime refused the model: {source}")]
    Runtime {
        /// Which model.
        what: String,
        /// The runtime's error.
        source: nape_runtime::RuntimeError,
    },
    /// A step failed.
    #[error("{what}: step {step} failed: {source}")]
    Step {
        /// Which run.
        what: String,
        /// The step's index.
        step: usize,
        /// The runtime's error.
        source: nape_runtime::RuntimeError,
    },
    /// A reference file is unusable for this model and these settings.
    #[error("{path}: {message}")]
    Reference {
        /// The reference file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A pipeline file could not be read or copied.
    #[error("{path}: {message}")]
    Pipeline {
        /// The pipeline (or scene) file.
        path: PathBuf,
        /// What happened.
        message: String,
    },
    /// An output could not be written.
    #[error("{path}: {message}")]
    Output {
        /// The output file.
        path: PathBuf,
        /// What happened.
        message: String,
    },
    /// A pipeline run or a scene bake failed (the message names the file).
    #[error(transparent)]
    Study(#[from] nape_study::StudyError),
    /// The arguments ask for something that cannot be measured.
    #[error("{0}")]
    Usage(String),
}

/// Writes `bytes` to `path` atomically (a temporary file, then a rename).
pub fn write_output(path: &std::path::Path, bytes: &[u8]) -> Result<(), BenchError> {
    nape_record::atomic::write_atomic(path, bytes).map_err(|e| BenchError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
