//! `nape-study`: what nape's settings cost and what they give up (issue 8, docs/study.md).
//!
//! - [`config`] reads a study file (`pipelines/studies/*.toml`): the pipeline whose baked
//!   models are studied, the scenes and the sweep of the error study, the stability grid's
//!   duration, and the `[quick]` overrides;
//! - [`models`] runs the pipeline with the `nape` tool (incremental: unchanged stages are
//!   skipped) and bakes each scene with the `nape_bake` library, pruned and full, or reads
//!   the bakes of an earlier `nape run` (`--artifacts`);
//! - [`sweep`] is the error-against-run-time study: a converged reference run per scene,
//!   then every setting of the sweep, its skin and FE-node errors at common sample times
//!   and its wall and on-CPU time per simulated second;
//! - [`stability`] is the grid of stiff and extreme cases built in memory on
//!   `nape_format::sample::sample_model`, run with every integrator (backward Euler, Newmark, BDF2), with a verdict each;
//! - [`output`] writes the CSV files, the Pareto plots and the Markdown summary;
//! - [`peers`] is nape beside MuJoCo and the SOFA-style cantilever (a study file with a
//!   `[peers]` table).

pub mod config;
pub mod measure;
pub mod models;
pub mod output;
pub mod peers;
pub mod stability;
pub mod sweep;

use std::path::PathBuf;

/// Why a study could not run. Every variant names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The study file is unreadable or wrong.
    #[error("{path}: {message}")]
    Study {
        /// The study file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The pipeline run failed.
    #[error("{path}: the pipeline run failed: {message}")]
    Pipeline {
        /// The pipeline file.
        path: PathBuf,
        /// What happened.
        message: String,
    },
    /// A bake of a `nape run` output directory (`--artifacts`) could not be read.
    #[error("{path}: {message}")]
    Artifact {
        /// The model file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A bake failed.
    #[error("baking failed: {0}")]
    Bake(#[from] nape_bake::BakeError),
    /// A scene file could not be compiled against a model.
    #[error("{0}")]
    Scene(#[from] nape_scene::SceneError),
    /// A model could not be loaded by the runtime.
    #[error("{what}: the runtime refused the model: {source}")]
    Runtime {
        /// Which model.
        what: String,
        /// The runtime's error.
        source: nape_runtime::RuntimeError,
    },
    /// A scene's reference run failed: nothing can be compared with it.
    #[error("scene {scene}: the reference run failed: {message}")]
    Reference {
        /// The scene.
        scene: String,
        /// The runtime's error.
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
}
