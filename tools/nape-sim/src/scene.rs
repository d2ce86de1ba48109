//! Which scene a run uses: a scene file given with `--scene` is compiled against the model by
//! `nape-scene` (full models and models baked for a scene alike: head motions use the
//! model's head shares); without `--scene`, the scene the model was baked with.

use std::path::Path;

use nape_format::Model;

use crate::SimError;

/// Settles `model.scene` for the run; returns a note on where the scene came from.
pub fn resolve(model: &mut Model, scene: Option<&Path>) -> Result<String, SimError> {
    let Some(path) = scene else {
        return Ok(match &model.scene {
            Some(s) => format!("scene {:?} baked into the model", s.name),
            None => "no scene".into(),
        });
    };
    let spec = nape_scene::SceneSpec::load(path).map_err(|e| SimError::Input(e.to_string()))?;
    let compiled = spec
        .compile(model, path)
        .map_err(|e| SimError::Input(e.to_string()))?;
    let note = match &model.scene {
        Some(baked) => format!(
            "scene {:?} compiled from {} against a model baked for {:?}",
            compiled.name,
            path.display(),
            baked.name
        ),
        None => format!(
            "scene {:?} compiled from {} against the full model",
            compiled.name,
            path.display()
        ),
    };
    model.scene = Some(compiled);
    Ok(note)
}
