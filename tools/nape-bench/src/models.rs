//! The models a benchmark steps: a pipeline run by the `nape` tool (incremental: stages
//! already up to date are skipped) on a copy of the pipeline file, then the scene baked by
//! the `nape_bake` library (`nape_study::models`) and written beside the run.
//!
//! The copy lives in the run's directory, so its paths are made absolute
//! (`nape_study::models::absolute_paths`, every path key of the pipeline format); its
//! `[sim] scenes` is emptied and its `[study]` left out (the benchmark bakes and steps the one
//! scene it needs), and the phantom's `resolution` can be replaced.

use std::path::{Path, PathBuf};

use crate::BenchError;

/// The text of a copy of the pipeline file `original`: paths absolute, no simulations and no
/// study, and `resolution` as the phantom's resolution when given (an error when the pipeline
/// has no phantom).
pub fn pipeline_copy(original: &Path, resolution: Option<u32>) -> Result<String, BenchError> {
    let err = |message: String| BenchError::Pipeline {
        path: original.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(original).map_err(|e| err(e.to_string()))?;
    let mut doc: toml::Table = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
    let base = std::path::absolute(original.parent().unwrap_or(Path::new(".")))
        .map_err(|e| err(e.to_string()))?;
    nape_study::models::absolute_paths(&mut doc, &base);
    if let Some(r) = resolution {
        let phantom = doc
            .get_mut("anatomy")
            .and_then(toml::Value::as_table_mut)
            .and_then(|t| t.get_mut("phantom"))
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(
                || err("[anatomy] has no `phantom` whose resolution could be set".into()),
            )?;
        phantom.insert("resolution".into(), toml::Value::Integer(i64::from(r)));
    }
    let sim = doc
        .entry("sim")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let Some(t) = sim.as_table_mut() {
        t.insert("scenes".into(), toml::Value::Array(Vec::new()));
    }
    // A study steps the pipeline's scene bakes, which the emptied `[sim]` no longer makes.
    doc.remove("study");
    let body = toml::to_string(&doc).map_err(|e| err(e.to_string()))?;
    Ok(format!(
        "# Written by nape-bench from {}: paths made absolute, no simulations, no study{}.\n{body}",
        original.display(),
        resolution.map_or(String::new(), |r| format!(", phantom resolution {r}"))
    ))
}

/// Runs the pipeline `original` (copied into `dir/pipeline.toml` as [`pipeline_copy`] says)
/// into `dir/run`, bakes `scene` from it and writes the model to `dir/<scene name>.nape`;
/// returns that file.
pub fn bake(
    original: &Path,
    resolution: Option<u32>,
    anatomy: Option<&Path>,
    scene: &Path,
    dir: &Path,
) -> Result<PathBuf, BenchError> {
    std::fs::create_dir_all(dir).map_err(|e| BenchError::Output {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let copy = dir.join("pipeline.toml");
    crate::write_output(&copy, pipeline_copy(original, resolution)?.as_bytes())?;
    let artifacts = nape_study::models::run_pipeline(&copy, &dir.join("run"), anatomy)?;
    let name = scene
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    let baked = nape_study::models::bake_scene(&copy, &artifacts, &name, scene, None)?;
    let out = dir.join(format!("{name}.nape"));
    nape_format::write_file(&baked.pruned, &out).map_err(|e| BenchError::Output {
        path: out.clone(),
        message: e.to_string(),
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_copy_has_absolute_paths_no_scenes_and_the_resolution() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("p.toml");
        std::fs::write(
            &p,
            "[pipeline]\nname = \"t\"\n[anatomy]\nphantom = { resolution = 2, dirty = true }\n\
             [clean]\nprofile = \"profiles/x.toml\"\n[constraints]\nselect = [\"a.toml\", \"b.toml\"]\n\
             [sim]\nscenes = [\"flexion\"]\nvtu_every = 10\n[study]\nfile = \"studies/quick.toml\"\n",
        )
        .expect("write");
        let text = pipeline_copy(&p, Some(5)).expect("copy");
        let doc: toml::Table = toml::from_str(&text).expect("valid TOML");
        let base = std::path::absolute(dir.path()).expect("absolute");
        assert_eq!(
            doc["clean"]["profile"].as_str(),
            Some(base.join("profiles/x.toml").to_str().expect("utf-8"))
        );
        assert_eq!(
            doc["constraints"]["select"][1].as_str(),
            Some(base.join("b.toml").to_str().expect("utf-8"))
        );
        assert_eq!(
            doc["anatomy"]["phantom"]["resolution"].as_integer(),
            Some(5)
        );
        assert_eq!(doc["anatomy"]["phantom"]["dirty"].as_bool(), Some(true));
        assert_eq!(doc["sim"]["scenes"].as_array().map(Vec::len), Some(0));
        assert_eq!(doc["sim"]["vtu_every"].as_integer(), Some(10));
        assert!(!doc.contains_key("study"), "{text}");
    }

    #[test]
    fn a_resolution_needs_a_phantom_and_a_missing_file_is_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("real.toml");
        std::fs::write(&p, "[pipeline]\nname = \"t\"\n[anatomy]\ndir = \"data\"\n").expect("write");
        let e = pipeline_copy(&p, Some(3)).expect_err("no phantom");
        assert!(e.to_string().contains("real.toml"), "{e}");
        assert!(pipeline_copy(&p, None).is_ok());
        let e = pipeline_copy(&dir.path().join("missing.toml"), None).expect_err("missing");
        assert!(e.to_string().contains("missing.toml"), "{e}");
    }
}
