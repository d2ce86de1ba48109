//! The models a study steps: the pipeline run by the `nape` tool (through the bake; stages
//! already up to date are skipped), then each scene baked by the `nape_bake` library, pruned
//! for the scene and, when the sweep asks for it, the full model with the scene compiled
//! against it (`nape_scene`). With `--artifacts`, the bakes an earlier `nape run` left
//! instead ([`from_artifacts`]).

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_format::Model;

use crate::StudyError;
use crate::config::Study;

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
    let full = full.map(|m| with_scene(m, scene)).transpose()?;
    Ok(SceneModels {
        scene: name.to_string(),
        pruned,
        full,
    })
}

/// The full model with the scene file compiled against it.
fn with_scene(model: &Model, scene: &Path) -> Result<Model, StudyError> {
    let spec = nape_scene::SceneSpec::load(scene)?;
    let mut m = model.clone();
    m.scene = Some(spec.compile(model, scene)?);
    Ok(m)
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

/// The bakes of a `nape run` output directory `out`, as its `study` stage gives them: per
/// scene of the study the scene bake `<out>/sim/<scene>/model.nape` (so the scene must be
/// one of the pipeline's `[sim] scenes`) and, when the sweep has pruning off, the full bake
/// `<out>/bake/model.nape` with the study's scene file compiled against it. Nothing is run
/// or baked; every model is read before any is stepped.
pub fn from_artifacts(study: &Study, out: &Path) -> Result<Vec<SceneModels>, StudyError> {
    let read = |path: PathBuf, hint: &str| {
        nape_format::read_file(&path).map_err(|e| StudyError::Artifact {
            message: format!("{e}{hint}"),
            path,
        })
    };
    let full = if study.pruning.contains(&false) {
        Some(read(out.join("bake/model.nape"), "")?)
    } else {
        None
    };
    let mut models = Vec::new();
    for (name, file) in &study.scenes {
        let hint = format!(
            " (the study's scene {name} must be one of the pipeline's [sim] scenes, simulated \
             in {})",
            out.display()
        );
        let pruned = read(out.join("sim").join(name).join("model.nape"), &hint)?;
        let full = full.as_ref().map(|m| with_scene(m, file)).transpose()?;
        models.push(SceneModels {
            scene: name.clone(),
            pruned,
            full,
        });
    }
    Ok(models)
}
