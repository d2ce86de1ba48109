//! The reference run the skin error is measured against: backward Euler at `dt / substeps`
//! with Newton iterations to a tight tolerance, the skin sampled after every `dt`.
//!
//! Cache file: the skin frames as raw little-endian f64 (frame, vertex, x y z), the format of
//! `crates/nape-runtime/examples/skin_error.rs` (`NAPE_REFERENCE`), so its caches are reused
//! as they are; a sidecar `<file>.json` ([`Sidecar`]) names the model (SHA-256 of its file)
//! and the settings. A cache without a sidecar is accepted when its length fits the model's
//! skin (and the report says it was only size-checked); one with a sidecar must match it.
//! A cache longer than asked for is used from its start (the same run, cut earlier).

use std::path::{Path, PathBuf};

use nape_format::Model;
use nape_runtime::{Integrator, Options, World};
use serde::{Deserialize, Serialize};

use crate::BenchError;
use crate::clock::Clocks;

/// Skin positions after each frame, m.
pub type Frames = Vec<Vec<[f64; 3]>>;

/// How the reference is run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSettings {
    /// The frame interval (the benchmark's step), s.
    pub dt: f64,
    /// Steps per frame.
    pub substeps: usize,
    /// Newton iterations per step at most.
    pub newton_iterations: usize,
    /// Newton tolerance, m.
    pub newton_tolerance: f64,
}

impl ReferenceSettings {
    /// The runtime options of the reference run.
    pub fn options(&self) -> Options {
        Options {
            integrator: Integrator::BackwardEuler,
            newton_iterations: self.newton_iterations,
            newton_tolerance: self.newton_tolerance,
            end_of_step_evaluation: false,
            ..Options::default()
        }
    }
}

/// The sidecar of a cache file: what the frames are of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    /// SHA-256 of the model file, hex.
    pub model_sha256: String,
    /// The settings of the run.
    pub settings: ReferenceSettings,
    /// Frames in the file.
    pub frames: usize,
    /// Skin vertices per frame.
    pub vertices: usize,
}

/// Where the reference came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Source {
    /// Read from a cache file.
    Cached {
        /// The file.
        path: PathBuf,
        /// Whether a sidecar confirmed model and settings (else only the size was checked).
        verified: bool,
    },
    /// Computed by this run and written to `path`.
    Computed {
        /// The cache file written.
        path: PathBuf,
        /// Wall time of the run, s.
        wall_seconds: f64,
        /// On-CPU time of the run, s.
        cpu_seconds: Option<f64>,
    },
}

/// A reference run: its frames, settings and origin.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Skin positions after each `dt`.
    pub frames: Frames,
    /// How it was run (as the sidecar says, or as asked when there is none).
    pub settings: ReferenceSettings,
    /// Where it came from.
    pub source: Source,
}

/// The sidecar's path for a cache file.
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".json");
    path.with_file_name(name)
}

/// Hex SHA-256 of a file's bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The cache file's bytes of `frames`: raw little-endian f64, frame by vertex by x y z.
fn encode(frames: &Frames) -> Vec<u8> {
    frames
        .iter()
        .flatten()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect()
}

/// `frames` frames of `vertices` vertices from the start of `bytes` ([`encode`]'s layout;
/// values past the end are NaN, which [`load`] refuses).
fn decode(bytes: &[u8], frames: usize, vertices: usize) -> Frames {
    let mut values = bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]));
    (0..frames)
        .map(|_| {
            (0..vertices)
                .map(|_| [0; 3].map(|_| values.next().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// Reads the cache `path` for `frames` frames of the model (file digest `model_sha256`,
/// `vertices` skin vertices) run with `settings`.
pub fn load(
    path: &Path,
    model_sha256: &str,
    vertices: usize,
    frames: usize,
    settings: &ReferenceSettings,
) -> Result<Reference, BenchError> {
    let err = |message: String| BenchError::Reference {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    let frame_bytes = vertices * 24;
    if frame_bytes == 0 {
        return Err(err("the model has no skin vertices to compare".into()));
    }
    if bytes.len() % frame_bytes != 0 {
        return Err(err(format!(
            "{} bytes is not a whole number of frames of {vertices} skin vertices ({frame_bytes} bytes each): a reference of another model?",
            bytes.len()
        )));
    }
    let available = bytes.len() / frame_bytes;
    if available < frames {
        return Err(err(format!(
            "holds {available} frames, {frames} are needed (a shorter run's reference; delete it or pass a longer one)"
        )));
    }
    let side = sidecar_path(path);
    let (verified, settings) = match std::fs::read_to_string(&side) {
        Ok(text) => {
            let s: Sidecar = serde_json::from_str(&text).map_err(|e| BenchError::Reference {
                path: side.clone(),
                message: e.to_string(),
            })?;
            let mismatch = if s.model_sha256 != model_sha256 {
                Some(format!(
                    "model {} (this one is {model_sha256})",
                    s.model_sha256
                ))
            } else if s.settings != *settings {
                Some(format!("settings {:?} (asked: {settings:?})", s.settings))
            } else if s.frames != available || s.vertices != vertices {
                Some(format!(
                    "{} frames of {} vertices, the file holds {available} of {vertices}",
                    s.frames, s.vertices
                ))
            } else {
                None
            };
            if let Some(m) = mismatch {
                return Err(BenchError::Reference {
                    path: side,
                    message: format!("the reference beside it is of {m}"),
                });
            }
            (true, s.settings)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (false, *settings),
        Err(e) => {
            return Err(BenchError::Reference {
                path: side,
                message: e.to_string(),
            });
        }
    };
    let frames = decode(&bytes[..frames * frame_bytes], frames, vertices);
    if frames.iter().flatten().flatten().any(|v| !v.is_finite()) {
        return Err(err("holds non-finite positions".into()));
    }
    Ok(Reference {
        frames,
        settings,
        source: Source::Cached {
            path: path.to_path_buf(),
            verified,
        },
    })
}

/// Runs the reference for `frames` frames, showing a progress bar, and caches it in `path`
/// (with its sidecar).
pub fn compute(
    model: &Model,
    model_sha256: &str,
    frames: usize,
    settings: &ReferenceSettings,
    path: &Path,
    progress: &indicatif::MultiProgress,
) -> Result<Reference, BenchError> {
    let what = format!("reference run ({} substeps)", settings.substeps);
    let mut world =
        World::new(model, settings.options()).map_err(|source| BenchError::Runtime {
            what: what.clone(),
            source,
        })?;
    let steps = frames * settings.substeps;
    let bar = progress.add(indicatif::ProgressBar::new(steps as u64));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} steps, {elapsed_precise} elapsed, ETA {eta_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(format!(
        "reference: backward Euler, dt/{}, Newton ≤ {} to {:e} m",
        settings.substeps, settings.newton_iterations, settings.newton_tolerance
    ));
    let h = settings.dt / settings.substeps as f64;
    let clocks = Clocks::start();
    let mut out = Vec::with_capacity(frames);
    let mut skin = Vec::new();
    for f in 0..frames {
        for s in 0..settings.substeps {
            world.step(h).map_err(|source| BenchError::Step {
                what: what.clone(),
                step: f * settings.substeps + s,
                source,
            })?;
            bar.inc(1);
        }
        world.skin_positions(&mut skin);
        out.push(skin.clone());
    }
    bar.finish_and_clear();
    let elapsed = clocks.elapsed();
    let bytes = encode(&out);
    let sidecar = Sidecar {
        model_sha256: model_sha256.to_string(),
        settings: *settings,
        frames,
        vertices: model.skin.vertices.len(),
    };
    let json = serde_json::to_string_pretty(&sidecar).map_err(|e| BenchError::Output {
        path: sidecar_path(path),
        message: e.to_string(),
    })?;
    crate::write_output(path, &bytes)?;
    crate::write_output(&sidecar_path(path), json.as_bytes())?;
    Ok(Reference {
        frames: out,
        settings: *settings,
        source: Source::Computed {
            path: path.to_path_buf(),
            wall_seconds: elapsed.wall,
            cpu_seconds: elapsed.thread_cpu,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> ReferenceSettings {
        ReferenceSettings {
            dt: 1.0 / 60.0,
            substeps: 2,
            newton_iterations: 2,
            newton_tolerance: 1e-9,
        }
    }

    #[test]
    fn a_computed_reference_is_cached_and_read_back() {
        let dir = tempfile::tempdir().expect("tempdir");
        let model = nape_format::sample::sample_model();
        let path = dir.path().join("ref.bin");
        let progress =
            indicatif::MultiProgress::with_draw_target(indicatif::ProgressDrawTarget::hidden());
        let made = compute(&model, "abc", 4, &settings(), &path, &progress).expect("compute");
        assert_eq!(made.frames.len(), 4);
        let back = load(&path, "abc", model.skin.vertices.len(), 3, &settings()).expect("load");
        assert_eq!(back.frames[..], made.frames[..3]);
        assert_eq!(
            back.source,
            Source::Cached {
                path: path.clone(),
                verified: true
            }
        );
        // Another model, other settings, more frames than cached: refused, naming a file.
        let e = load(&path, "other", model.skin.vertices.len(), 3, &settings())
            .expect_err("other model");
        assert!(e.to_string().contains("ref.bin.json"), "{e}");
        let mut s = settings();
        s.substeps = 32;
        assert!(load(&path, "abc", model.skin.vertices.len(), 3, &s).is_err());
        let e = load(&path, "abc", model.skin.vertices.len(), 5, &settings()).expect_err("short");
        assert!(e.to_string().contains("4 frames"), "{e}");
        // Without the sidecar only the size is checked.
        std::fs::remove_file(sidecar_path(&path)).expect("remove");
        let back = load(&path, "other", model.skin.vertices.len(), 4, &s).expect("size only");
        assert!(matches!(
            back.source,
            Source::Cached {
                verified: false,
                ..
            }
        ));
        let e = load(&path, "x", model.skin.vertices.len() + 1, 1, &s).expect_err("size");
        assert!(e.to_string().contains("whole number of frames"), "{e}");
    }
}
