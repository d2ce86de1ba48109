//! The models a study steps: the pipeline run by the `nape` tool (through the bake; stages
//! already up to date are skipped), then each scene baked by the `nape_bake` library, pruned
//! for the scene and, when the sweep asks for it, the full model with the scene compiled
//! against it (`nape_scene`). With `--artifacts`, the bakes an earlier `nape run` left
//! instead ([`from_artifacts`]).

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_format::Model;

use crate::StudyError;
use crate::config::{MeshVariantSpec, Study};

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

/// Keys of a pipeline file that hold paths relative to it: `(table, key)`; `select` is a list.
pub const PATH_KEYS: [(&str, &str); 7] = [
    ("anatomy", "dir"),
    ("clean", "profile"),
    ("fit", "landmarks"),
    ("volume", "profile"),
    ("constraints", "attachments"),
    ("constraints", "select"),
    ("bake", "tables"),
];

/// Makes the relative paths of a pipeline file's `table` ([`PATH_KEYS`]) absolute, joined to
/// `dir` (the file's directory), so that a copy of the file can live elsewhere.
pub fn absolute_paths(table: &mut toml::Table, dir: &Path) {
    let absolute = |v: &mut toml::Value| {
        if let toml::Value::String(p) = v
            && Path::new(p.as_str()).is_relative()
        {
            *p = dir.join(p.as_str()).to_string_lossy().into_owned();
        }
    };
    for (section, key) in PATH_KEYS {
        let Some(toml::Value::Table(t)) = table.get_mut(section) else {
            continue;
        };
        match t.get_mut(key) {
            Some(toml::Value::Array(list)) => list.iter_mut().for_each(absolute),
            Some(v) => absolute(v),
            None => {}
        }
    }
}

/// Writes `<dir>/pipeline.toml`: the pipeline file `base` through the bake (its `[sim]` and
/// `[study]` left out: the study steps the models itself), its relative paths made absolute,
/// and, for a mesh variant, the phantom's resolution and the volume profile replaced (the
/// profile written to `<dir>/volume-profile.toml`). Returns the file written.
pub fn derived_pipeline(
    base: &Path,
    variant: Option<&MeshVariantSpec>,
    dir: &Path,
) -> Result<PathBuf, StudyError> {
    let bad = |message: String| StudyError::Pipeline {
        path: base.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(base).map_err(|e| bad(format!("cannot read: {e}")))?;
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let base_dir = std::path::absolute(base.parent().unwrap_or(Path::new(".")))
        .map_err(|e| bad(format!("cannot resolve its directory: {e}")))?;
    absolute_paths(&mut table, &base_dir);
    table.remove("sim");
    table.remove("study");
    std::fs::create_dir_all(dir).map_err(|e| StudyError::Output {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    if let Some(v) = variant {
        if let Some(toml::Value::Table(meta)) = table.get_mut("pipeline") {
            let name = meta
                .get("name")
                .and_then(toml::Value::as_str)
                .unwrap_or("pipeline")
                .to_string();
            meta.insert("name".into(), format!("{name}-mesh-{}", v.name).into());
        }
        if let Some(r) = v.phantom_resolution {
            let phantom = table
                .get_mut("anatomy")
                .and_then(|a| a.get_mut("phantom"))
                .and_then(toml::Value::as_table_mut)
                .ok_or_else(|| {
                    bad(format!(
                        "mesh variant `{}` sets phantom_resolution, but the pipeline has no \
                         [anatomy] phantom",
                        v.name
                    ))
                })?;
            phantom.insert("resolution".into(), i64::from(r).into());
        }
        for (stage, changes) in [("clean", &v.clean), ("volume", &v.volume)] {
            if let Some(changes) = changes {
                set_profile(&mut table, stage, changes, dir)?;
            }
        }
    }
    let out = dir.join("pipeline.toml");
    let body = format!(
        "# Written by nape-study from {} (docs/study.md): through the bake{}.\n{}",
        base.display(),
        variant.map_or_else(String::new, |v| format!(", mesh variant `{}`", v.name)),
        toml::to_string(&table).map_err(|e| bad(e.to_string()))?
    );
    crate::output::write_atomically(&out, body.as_bytes())?;
    Ok(out)
}

/// Merges `changes` over the profile of `[<stage>] profile` (already absolute; none: an
/// empty one), writes the result to `<dir>/<stage>-profile.toml` and points the stage at it.
fn set_profile(
    table: &mut toml::Table,
    stage: &str,
    changes: &toml::Table,
    dir: &Path,
) -> Result<(), StudyError> {
    let file = dir.join(format!("{stage}-profile.toml"));
    let out_err = |message: String| StudyError::Output {
        path: file.clone(),
        message,
    };
    let section = table
        .entry(stage)
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let toml::Value::Table(section) = section else {
        return Err(out_err(format!("the pipeline's [{stage}] is not a table")));
    };
    let mut profile = match section.get("profile").and_then(toml::Value::as_str) {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| StudyError::Pipeline {
                path: PathBuf::from(p),
                message: format!("cannot read the {stage} profile: {e}"),
            })?;
            toml::from_str::<toml::Table>(&text).map_err(|e| StudyError::Pipeline {
                path: PathBuf::from(p),
                message: e.to_string(),
            })?
        }
        None => toml::Table::new(),
    };
    merge(&mut profile, changes);
    let body = toml::to_string(&profile).map_err(|e| out_err(e.to_string()))?;
    crate::output::write_atomically(&file, body.as_bytes())?;
    let abs = std::path::absolute(&file).map_err(|e| out_err(e.to_string()))?;
    section.insert("profile".into(), abs.to_string_lossy().into_owned().into());
    Ok(())
}

/// Merges `over` into `base`: tables key by key (recursively), any other value replaced.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variant(text: &str) -> MeshVariantSpec {
        toml::from_str(text).expect("variant")
    }

    #[test]
    fn a_derived_pipeline_keeps_its_paths_and_applies_the_variant() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines");
        let dir = tempfile::tempdir().expect("temp dir");
        let v = variant(
            "name = \"v\"\nphantom_resolution = 1\n[volume.role.sternohyoid]\ntarget_elements = 45\n\
             [clean.role.trapezius]\nclip = { half_spaces = [] }\n",
        );
        let p =
            derived_pipeline(&root.join("default.toml"), Some(&v), dir.path()).expect("derived");
        let t: toml::Table =
            toml::from_str(&std::fs::read_to_string(&p).expect("read")).expect("toml");
        assert!(!t.contains_key("sim") && !t.contains_key("study"));
        assert_eq!(t["pipeline"]["name"].as_str(), Some("default-mesh-v"));
        assert_eq!(t["anatomy"]["phantom"]["resolution"].as_integer(), Some(1));
        assert_eq!(t["anatomy"]["phantom"]["seed"].as_integer(), Some(0));
        // The clean profile: the pipeline's phantom.toml with the change merged over it.
        let clean = Path::new(t["clean"]["profile"].as_str().expect("clean profile")).to_path_buf();
        assert!(clean.is_absolute() && clean.is_file());
        let merged: toml::Table =
            toml::from_str(&std::fs::read_to_string(&clean).expect("read")).expect("toml");
        let original: toml::Table = toml::from_str(
            &std::fs::read_to_string(root.join("profiles/phantom.toml")).expect("read"),
        )
        .expect("toml");
        for k in original.keys().filter(|k| *k != "role") {
            assert_eq!(merged.get(k), original.get(k), "{k}");
        }
        assert!(merged["role"]["trapezius"].get("clip").is_some());
        assert_eq!(
            merged["role"]["trapezius"].get("decimate"),
            original["role"]["trapezius"].get("decimate"),
            "the pipeline's own settings stay"
        );
        let volume = t["volume"]["profile"].as_str().expect("volume profile");
        let vt: toml::Table =
            toml::from_str(&std::fs::read_to_string(volume).expect("read")).expect("toml");
        assert_eq!(
            vt["role"]["sternohyoid"]["target_elements"].as_integer(),
            Some(45)
        );
        // Without a variant: the same pipeline through the bake, paths absolute.
        let base = derived_pipeline(&root.join("default.toml"), None, &dir.path().join("b"))
            .expect("base");
        let t: toml::Table =
            toml::from_str(&std::fs::read_to_string(&base).expect("read")).expect("toml");
        assert_eq!(t["pipeline"]["name"].as_str(), Some("default"));
        assert!(Path::new(t["clean"]["profile"].as_str().expect("profile")).is_file());
    }

    #[test]
    fn phantom_resolution_needs_a_phantom() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines");
        let dir = tempfile::tempdir().expect("temp dir");
        let v = variant("name = \"v\"\nphantom_resolution = 1\n");
        let e = derived_pipeline(&root.join("bodyparts3d-neck.toml"), Some(&v), dir.path())
            .expect_err("no phantom")
            .to_string();
        assert!(
            e.contains("bodyparts3d-neck.toml") && e.contains("no [anatomy] phantom"),
            "{e}"
        );
    }
}
