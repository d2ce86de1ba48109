//! `nape-bake`: assembles the baked model (`.nape`, `docs/baked-format.md`) from a pipeline's
//! artifacts, and prunes it for a scene.
//!
//! - [`artifacts`] reads and cross-checks what the earlier stages wrote (cleaned surfaces,
//!   volume meshes, soft constraints, the fitted skin and its binding) and hashes every file;
//! - [`params`] is the pipeline file's `[bake]` section (materials, spring families, skin
//!   mass), the paper's values by default;
//! - [`assemble`] builds the full model: nape-rig's bodies (masses from `data/masses.toml`,
//!   inertia from each closed surface at d = m / v), joints and actuators, the FE muscles with
//!   the runtime's own rest data, the constraint springs, the skin network and its binding;
//! - [`ties`] joins the pieces one muscle's volume mesh fell into across their gaps;
//! - a scene file (`pipelines/scenes/*.toml`) is compiled into joint and activation tracks by
//!   `nape-scene` against the full model; [`prune`] leaves out what the scene cannot move or
//!   does not look at, and says why.
//!
//! The same inputs give a byte-identical model: nothing depends on time, hash-map order or
//! the paths the inputs were given by (provenance records paths relative to the artifacts
//! directory, and only the file names of the pipeline, scene and table files).
//!
//! ```no_run
//! # fn main() -> Result<(), nape_bake::BakeError> {
//! use std::path::Path;
//! let baked = nape_bake::bake(&nape_bake::BakeInputs {
//!     pipeline: Path::new("pipelines/default.toml").into(),
//!     artifacts: Path::new("out/default").into(),
//!     scene: Some(Path::new("pipelines/scenes/flexion.toml").into()),
//! })?;
//! nape_format::write_file(&baked.model, Path::new("flexion.nape"))?;
//! # Ok(())
//! # }
//! ```

pub mod anchors;
pub mod artifacts;
pub mod assemble;
pub mod error;
pub mod params;
pub mod prune;
pub mod ties;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

pub use artifacts::Artifacts;
pub use assemble::AssemblyReport;
pub use error::BakeError;
pub use nape_scene::SceneSpec;
pub use params::BakeParams;
pub use prune::{Counts, PruneReport};

/// What a bake reads.
#[derive(Clone, Debug)]
pub struct BakeInputs {
    /// The pipeline file (its `[bake]` section, and its hash for the provenance).
    pub pipeline: PathBuf,
    /// The pipeline's output directory (with `clean/`, `fit/`, `volume/`, `bind/`).
    pub artifacts: PathBuf,
    /// A scene file to bake for, if any.
    pub scene: Option<PathBuf>,
}

/// A baked model and what the bake did.
#[derive(Clone, Debug)]
pub struct Baked {
    /// The model.
    pub model: nape_format::Model,
    /// The report.
    pub report: BakeReport,
}

/// The bake report (`--report`).
#[derive(Clone, Debug, Serialize)]
pub struct BakeReport {
    /// `nape-bake-report`.
    pub format: &'static str,
    /// 1.
    pub version: u32,
    /// The pipeline's name.
    pub pipeline: String,
    /// The scene's name, if baked for one.
    pub scene: Option<String>,
    /// The parameters used, SI units.
    pub params: BakeParams,
    /// Figures of the model written.
    pub model: Counts,
    /// What the assembly did.
    pub assembly: AssemblyReport,
    /// What pruning for the scene did (`None` without a scene).
    pub prune: Option<PruneReport>,
    /// The rig: bodies' masses, densities and inertias, joints' pivots and distances to the
    /// surfaces, actuators' lengths (nape-rig's report).
    pub rig: serde_json::Value,
    /// Seconds per phase (`read`, `rig`, `assemble`, `prune`).
    pub seconds: BTreeMap<String, f64>,
}

/// The `[bake]` section and name of a pipeline file, and the file's SHA-256.
fn read_pipeline(path: &Path) -> Result<(String, BakeParams, String), BakeError> {
    let bytes = artifacts::read_bytes(path)?;
    let sha = artifacts::sha256_hex(&bytes);
    let text = String::from_utf8(bytes).map_err(|_| BakeError::input(path, "is not UTF-8 text"))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| BakeError::input(path, e.to_string()))?;
    let name = table
        .get("pipeline")
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str())
        .ok_or_else(|| BakeError::input(path, "has no [pipeline] name"))?
        .to_string();
    let section: params::BakeSection = match table.remove("bake") {
        None => params::BakeSection::default(),
        Some(v) => v
            .try_into()
            .map_err(|e: toml::de::Error| BakeError::input(path, format!("[bake]: {e}")))?,
    };
    let base = path.parent().unwrap_or(Path::new("."));
    Ok((name, BakeParams::from_section(&section, path, base)?, sha))
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.to_string_lossy().into_owned(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Bakes the artifacts of a pipeline run, for a scene if one is given.
pub fn bake(inputs: &BakeInputs) -> Result<Baked, BakeError> {
    let mut seconds = BTreeMap::new();
    let mut clock = Instant::now();
    let mut lap = |name: &str, seconds: &mut BTreeMap<String, f64>| {
        seconds.insert(name.to_string(), clock.elapsed().as_secs_f64());
        clock = Instant::now();
    };
    let (pipeline_name, params, pipeline_sha) = read_pipeline(&inputs.pipeline)?;
    let scene_spec = match &inputs.scene {
        Some(p) => Some((SceneSpec::load(p)?, p.clone())),
        None => None,
    };
    let art = Artifacts::load(&inputs.artifacts)?;
    let mut provenance_inputs = vec![nape_format::InputFile {
        path: file_name(&inputs.pipeline),
        sha256: pipeline_sha.clone(),
    }];
    provenance_inputs.extend(art.inputs.iter().cloned());
    let tables = match &params.tables {
        Some(dir) => {
            for f in [
                "masses.toml",
                "joints.toml",
                "actuators.toml",
                "ligaments.toml",
            ] {
                let p = dir.join(f);
                provenance_inputs.push(nape_format::InputFile {
                    path: format!("tables/{f}"),
                    sha256: artifacts::sha256_hex(&artifacts::read_bytes(&p)?),
                });
            }
            nape_rig::RigTables::load(dir)?
        }
        None => nape_rig::RigTables::embedded()?,
    };
    if let Some((_, p)) = &scene_spec {
        provenance_inputs.push(nape_format::InputFile {
            path: file_name(p),
            sha256: artifacts::sha256_hex(&artifacts::read_bytes(p)?),
        });
    }
    lap("read", &mut seconds);
    let rig = nape_rig::Rig::build(&art.anatomy, &tables)?;
    lap("rig", &mut seconds);
    let provenance = nape_format::Provenance {
        tool: "nape-bake".into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        pipeline_sha256: pipeline_sha,
        inputs: provenance_inputs,
        attribution: art.anatomy.manifest.anatomy.attribution.clone(),
    };
    let (full, assembly) = assemble::assemble(&art, &rig, &params, provenance)?;
    lap("assemble", &mut seconds);
    let (model, prune_report) = match &scene_spec {
        None => (full, None),
        Some((spec, path)) => {
            let compiled = spec.compile(&full, path)?;
            let (pruned, report) = prune::prune(&full, &compiled);
            pruned.validate()?;
            (pruned, Some(report))
        }
    };
    lap("prune", &mut seconds);
    Ok(Baked {
        report: BakeReport {
            format: "nape-bake-report",
            version: 1,
            pipeline: pipeline_name,
            scene: scene_spec.map(|(s, _)| s.name),
            params,
            model: Counts::of(&model),
            assembly,
            prune: prune_report,
            rig: rig.report(),
            seconds,
        },
        model,
    })
}
