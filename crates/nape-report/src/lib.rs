//! The report of a `nape run` (docs/report.md): `index.html` and `index.md` with the same
//! content, and PNGs beside them.
//!
//! It reads a pipeline's output directory through files only: the stage reports
//! (`volume/report.json`, `bind/*-report.json`, `bake/report.json`, `check/report.json`,
//! `clean/manifest.toml`), the stage timings (`logs/timings.json`, written by `nape run`),
//! the full bake (`bake/model.nape`, for body names, the anterior direction and its
//! provenance's attribution) and per scene `sim/<scene>/` as `nape-sim` writes it
//! (`summary.json`, `lbs.json`, `frames.pvd` with the VTU frames, `trajectory.mcap`'s
//! `/nape/energy` channel, `bake-report.json`). Per scene it renders the rest, peak (the
//! frame whose physics skin is furthest from rest, RMS) and last frames — physics skin over
//! the skeleton and FE muscles, those alone, the LBS skin over them — and plots the energy.
//! With a study (`--study <OUT>/study`), its `error_vs_runtime.csv` is plotted per scene
//! (error against run time, the Pareto front, the default setting) and its `stability.csv`
//! summarised (verdicts per integrator, failing cases with their reasons).
//! Beside it goes `viewer.html` (module [`viewer`]), which plays each scene's `motion.glb`.
//! A scene whose simulation failed is shown up to its failure, marked as failed; an input
//! that cannot be read becomes a warning in the report and an entry of
//! [`Report::problems`].

pub mod doc;
pub mod figures;
pub mod frames;
mod sections;
mod study;
pub mod viewer;

use std::path::{Path, PathBuf};

pub use doc::{Block, Document};

/// Errors reading the inputs or drawing.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file that cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file that does not hold what it should.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Rendering failed.
    #[error("render: {0}")]
    Render(String),
    /// Plotting failed.
    #[error("plot: {0}")]
    Plot(String),
}

impl ReportError {
    /// An IO error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> ReportError {
        ReportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A content error in `path`.
    pub fn parse(path: &Path, message: impl Into<String>) -> ReportError {
        ReportError::Parse {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// What to report on.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// The pipeline's output directory (`nape run --out`).
    pub artifacts: PathBuf,
    /// The scenes simulated, in order (`<artifacts>/sim/<scene>/`).
    pub scenes: Vec<String>,
    /// Width (and height) of one rendered panel, pixels.
    pub view_width: u32,
    /// The study's output directory, when a study stage ran (error against run time).
    pub study: Option<PathBuf>,
}

/// A generated report, not yet written.
#[derive(Clone, Debug)]
pub struct Report {
    /// The document.
    pub document: Document,
    /// PNG files: (file name, bytes).
    pub images: Vec<(String, Vec<u8>)>,
    /// The viewer's files: (path relative to the report directory, bytes).
    pub files: Vec<(String, Vec<u8>)>,
    /// Inputs that could not be read or drawn (each also a warning in the document).
    pub problems: Vec<String>,
    /// Scenes whose simulation failed, with the failure.
    pub failed_scenes: Vec<(String, String)>,
}

impl Report {
    /// Writes `index.html`, `index.md`, the PNGs and the viewer's files into `dir` (created
    /// if missing), each file to a temporary name first and renamed into place; scene
    /// scripts of an earlier run's viewer that this one does not list are removed.
    pub fn write(&self, dir: &Path) -> Result<(), ReportError> {
        std::fs::create_dir_all(dir).map_err(|e| ReportError::io(dir, e))?;
        for (name, bytes) in self.images.iter().chain(&self.files) {
            let path = dir.join(name);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent).map_err(|e| ReportError::io(parent, e))?;
            }
            write_atomic(&path, bytes)?;
        }
        viewer::remove_stale(dir, &self.files)?;
        write_atomic(&dir.join("index.md"), self.document.markdown().as_bytes())?;
        write_atomic(&dir.join("index.html"), self.document.html().as_bytes())
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    use std::io::Write as _;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| ReportError::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| ReportError::io(path, e))?;
    // Readable by everyone, like any other file the pipeline writes (temporary files are
    // created private).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(|e| ReportError::io(path, e))?;
    }
    tmp.persist(path)
        .map_err(|e| ReportError::io(path, e.error))?;
    Ok(())
}

/// Builds the report of the pipeline run in `opts.artifacts`. Missing or unreadable inputs
/// do not stop it: they are listed in [`Report::problems`] and shown in the document.
pub fn generate(opts: &ReportOptions) -> Report {
    sections::build(opts)
}
