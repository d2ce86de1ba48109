//! `nape-export`: a nape-sim trajectory (`trajectory.mcap`) and the baked model it stepped,
//! taken into the formats animators and viewers use (docs/export.md).
//!
//! - [`trajectory`] reads the MCAP file's body poses and raw position channels and checks
//!   them against the model;
//! - [`motion`] builds the export document ([`Motion`]): the chosen layers resampled at the
//!   output frame rate, in nape's world frame;
//! - [`gltf`] writes it as glTF 2.0 binary (animated bone nodes, morph-target skins);
//! - [`usd`] hands it to the nape Python package, which writes USD through `usd-core`.
//!
//! [`export`] runs the whole path and writes the file atomically.

pub mod gltf;
pub mod motion;
pub mod trajectory;
pub mod usd;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use motion::{Group, Motion};
pub use trajectory::Trajectory;

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Wrong usage: an unknown layer, an unsupported extension, a bad option value.
    #[error("{0}")]
    Usage(String),
    /// An input is unusable (missing, truncated, not a trajectory); the message names it.
    #[error("{0}")]
    Input(String),
    /// The model is not the one the trajectory was simulated with.
    #[error("{0}")]
    Mismatch(String),
    /// The USD writer (Python, usd-core) is missing or failed.
    #[error("{0}")]
    Python(String),
    /// Writing the output failed.
    #[error("{0}")]
    Io(String),
}

impl ExportError {
    /// The exit code a tool gives for it: 2 wrong usage, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            ExportError::Usage(_) => 2,
            _ => 1,
        }
    }
}

/// What can be exported (`--layers`). The skin layer brings the LBS skin with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Layer {
    /// The physics skin and the LBS skin.
    Skin,
    /// The rigid bodies.
    Bones,
    /// The FE muscles' surfaces.
    Muscles,
    /// The soft-constraint springs.
    Springs,
}

impl Layer {
    /// The default layers: skin and bones.
    pub const DEFAULT: [Layer; 2] = [Layer::Skin, Layer::Bones];

    /// Parses a comma-separated list (`skin,bones,muscles,springs`).
    pub fn parse_list(list: &str) -> Result<Vec<Layer>, ExportError> {
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim) {
            let layer = match name {
                "skin" => Layer::Skin,
                "bones" => Layer::Bones,
                "muscles" => Layer::Muscles,
                "springs" => Layer::Springs,
                _ => {
                    return Err(ExportError::Usage(format!(
                        "--layers: unknown layer {name:?} (layers: skin, bones, muscles, springs)"
                    )));
                }
            };
            if !out.contains(&layer) {
                out.push(layer);
            }
        }
        out.sort();
        Ok(out)
    }
}

/// The output formats, chosen by the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// glTF 2.0 binary (`.glb`).
    Glb,
    /// USD text (`.usda`).
    Usda,
    /// USD binary crate file (`.usdc`).
    Usdc,
}

impl Format {
    /// The format of `path` by its extension.
    pub fn of(path: &Path) -> Result<Format, ExportError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("glb") => Ok(Format::Glb),
            Some("usda") => Ok(Format::Usda),
            Some("usdc") => Ok(Format::Usdc),
            _ => Err(ExportError::Usage(format!(
                "--out {}: the file must end in .glb, .usda or .usdc",
                path.display()
            ))),
        }
    }
}

/// What to export.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// The trajectory (`trajectory.mcap`).
    pub trajectory: PathBuf,
    /// The baked model the trajectory was simulated with.
    pub model: PathBuf,
    /// The output file (`.glb`, `.usda`, `.usdc`).
    pub out: PathBuf,
    /// Output frames per second (`None`: the recording's rate, at most 30).
    pub fps: Option<f64>,
    /// The layers.
    pub layers: Vec<Layer>,
    /// The Python for USD output.
    pub python: PathBuf,
}

/// What an export wrote (printed by the tool, and written by `--report`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Report {
    /// The output file.
    pub out: String,
    /// `glb`, `usda` or `usdc`.
    pub format: String,
    /// The scene (animation) name.
    pub scene: String,
    /// Output frames.
    pub frames: usize,
    /// Output frames per second.
    pub fps: f64,
    /// The recording's frame rate (`None` for a single recorded frame).
    pub recorded_fps: Option<f64>,
    /// Recorded frames in the trajectory.
    pub recorded_frames: usize,
    /// Largest distance between an output frame's time and the recorded frame used, s.
    pub max_time_offset_s: f64,
    /// Duration covered, s.
    pub duration_s: f64,
    /// The layers exported.
    pub layers: Vec<String>,
    /// Vertices per group (`bones` counts every bone surface's vertices once).
    pub vertices: BTreeMap<String, usize>,
    /// Bytes of the file.
    pub file_bytes: u64,
    /// glb: binary bytes per group and `animation` (shared key times and weights), and
    /// `json` (the document).
    pub bytes: BTreeMap<String, u64>,
    /// Wall time of the export, s.
    pub seconds: f64,
}

/// Runs an export (see the crate documentation): validates every input, then writes `out`
/// atomically; on an error nothing is left at `out`.
pub fn export(opts: &ExportOptions) -> Result<Report, ExportError> {
    let start = Instant::now();
    let format = Format::of(&opts.out)?;
    if opts.layers.is_empty() {
        return Err(ExportError::Usage("--layers: no layer given".into()));
    }
    let model = nape_format::read_file(&opts.model)
        .map_err(|e| ExportError::Input(format!("{}: {e}", opts.model.display())))?;
    let trajectory = Trajectory::read(&opts.trajectory, &model)?;
    let motion = Motion::build(&model, &trajectory, opts.fps, &opts.layers)?;
    let mut bytes = BTreeMap::new();
    match format {
        Format::Glb => {
            let (glb, size) = gltf::write_glb(&motion)?;
            nape_record::atomic::write_atomic(&opts.out, &glb)
                .map_err(|e| ExportError::Io(e.to_string()))?;
            bytes = size.bin_bytes;
            bytes.insert("json".into(), size.json_bytes);
        }
        Format::Usda | Format::Usdc => usd::write_usd(&motion, &opts.out, &opts.python)?,
    }
    let file_bytes = std::fs::metadata(&opts.out)
        .map_err(|e| ExportError::Io(format!("{}: {e}", opts.out.display())))?
        .len();
    let mut vertices = BTreeMap::new();
    if !motion.bones.is_empty() {
        vertices.insert(
            Group::Bones.name().to_string(),
            motion.bones.iter().map(|b| b.vertices.len()).sum(),
        );
    }
    for s in &motion.surfaces {
        *vertices.entry(s.group.name().to_string()).or_default() +=
            s.frames.first().map_or(0, Vec::len);
    }
    Ok(Report {
        out: opts.out.display().to_string(),
        format: opts
            .out
            .extension()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default(),
        scene: motion.scene.clone(),
        frames: motion.times.len(),
        fps: motion.fps,
        recorded_fps: motion.recorded_fps,
        recorded_frames: trajectory.len(),
        max_time_offset_s: motion.max_time_offset(),
        duration_s: motion.times.last().copied().unwrap_or(0.0),
        layers: opts
            .layers
            .iter()
            .map(|l| format!("{l:?}").to_lowercase())
            .collect(),
        vertices,
        file_bytes,
        bytes,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests;
