//! The models a study steps: the pipeline run by the `nape` tool (through the bake; stages
//! already up to date are skipped), then each scene baked by the `nape_bake` library, pruned
//! for the scene and, when the sweep asks for it, the full model with the scene compiled
//! against it (`nape_scene`).

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_format::Model;

use crate::StudyError;

/// The `nape` tool: next to this executable (or one directory up, for test binaries in
/// `deps/`), else `nape` on the `PATH`.
pub fn nape_tool() -> PathBuf {
    let name = format!("nape{}", std::env::consts::EXE_SUFFIX);
    if let Ok(exe) = std::env::current_exe() {
        for dir in exe.ancestors().skip(1).take(2) {
            let p = dir.join(&name);
            if p.is_file() {
                return p;
            }
        }
    }
    PathBuf::from(name)
}

/// Runs `nape run <pipeline> --out <out> [--anatomy <dir>]` and returns `out`.
pub fn run_pipeline(
    pipeline: &Path,
    out: &Path,
    anatomy: Option<&Path>,
) -> Result<PathBuf, StudyError> {
    let tool = nape_tool();
    let mut cmd = Command::new(&tool);
    cmd.arg("run")
        .arg(pipeline)
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    if let Some(a) = anatomy {
        cmd.arg("--anatomy").arg(a);
    }
    let output = cmd.output().map_err(|e| StudyError::Pipeline {
        path: pipeline.to_path_buf(),
        message: format!("cannot start {}: {e}", tool.display()),
    })?;
    if !output.status.success() {
        return Err(StudyError::Pipeline {
            path: pipeline.to_path_buf(),
            message: format!(
                "{} exited with {}: {}",
                tool.display(),
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            ),
        });
    }
    Ok(out.to_path_buf())
}

/// A scene's models: the pruned bake and, if asked for, the full model with the scene.
#[derive(Clone, Debug)]
pub struct SceneModels {
    /// The scene's name.
    pub scene: String,
    /// The scene bake (`nape-bake --scene`).
    pub pruned: Model,
    /// The full bake with the scene compiled against it.
    pub full: Option<Model>,
}

/// Bakes `scene` from the pipeline's artifacts.
pub fn bake_scene(
    pipeline: &Path,
    artifacts: &Path,
    name: &str,
    scene: &Path,
    full: Option<&Model>,
) -> Result<SceneModels, StudyError> {
    let pruned = nape_bake::bake(&nape_bake::BakeInputs {
        pipeline: pipeline.to_path_buf(),
        artifacts: artifacts.to_path_buf(),
        scene: Some(scene.to_path_buf()),
    })?
    .model;
    let full = match full {
        Some(model) => {
            let spec = nape_scene::SceneSpec::load(scene)?;
            let mut m = model.clone();
            m.scene = Some(spec.compile(model, scene)?);
            Some(m)
        }
        None => None,
    };
    Ok(SceneModels {
        scene: name.to_string(),
        pruned,
        full,
    })
}

/// The full bake (no scene).
pub fn bake_full(pipeline: &Path, artifacts: &Path) -> Result<Model, StudyError> {
    Ok(nape_bake::bake(&nape_bake::BakeInputs {
        pipeline: pipeline.to_path_buf(),
        artifacts: artifacts.to_path_buf(),
        scene: None,
    })?
    .model)
}
