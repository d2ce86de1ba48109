//! The interactive viewer, `report/viewer.html` (docs/report.md, "The viewer"): a three.js
//! page that plays each scene's `sim/<scene>/motion.glb` (nape-export) and opens offline
//! from disk.
//!
//! Chromium refuses `fetch()` of `file://` URLs, so every glb is embedded as base64 in a
//! classic script, `viewer-data/<scene>.glb.js`, which the page loads with a `<script>`
//! element when the scene is picked. The page's one script, `viewer-data/viewer.js`, is the
//! esbuild bundle of `viewer/src` with three.js, committed as `assets/viewer.js` so that
//! building the report needs no npm.

use std::path::Path;

use base64::Engine as _;

use crate::ReportError;

/// The page template (`{{title}}`, `{{scenes}}`).
const TEMPLATE: &str = include_str!("../assets/viewer.html");
/// The bundled viewer script with three.js (`npm --prefix viewer run build`).
const BUNDLE: &str = include_str!("../assets/viewer.js");

/// The directory beside `viewer.html` that holds its scripts.
pub const DATA_DIR: &str = "viewer-data";

/// The top-level nodes every motion.glb must have (nape-export's layout).
const REQUIRED_NODES: [&str; 2] = ["bones", "skin"];

/// One scene as the viewer lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewerScene {
    /// The scene name.
    pub name: String,
    /// Size of its motion.glb, bytes; `None` when the scene has none.
    pub glb_bytes: Option<usize>,
    /// Why the scene has no motion (no file, or a file the viewer cannot play).
    pub missing: Option<String>,
}

/// The viewer's files, not yet written.
#[derive(Debug)]
pub struct Viewer {
    /// The scenes, in report order.
    pub scenes: Vec<ViewerScene>,
    /// Files relative to the report directory: `viewer.html` and `viewer-data/*`.
    pub files: Vec<(String, Vec<u8>)>,
    /// motion.glb files that exist but cannot be played (each also in `scenes`).
    pub problems: Vec<ReportError>,
}

impl Viewer {
    /// The bytes of every file together.
    pub fn total_bytes(&self) -> usize {
        self.files.iter().map(|(_, b)| b.len()).sum()
    }
}

/// The name of a scene's data script inside [`DATA_DIR`].
fn data_file(scene: &str) -> String {
    format!("{scene}.glb.js")
}

/// Checks that `bytes` (read from `path`) is a glTF 2.0 binary with nape-export's layout: the
/// default scene's top-level nodes include `bones` and `skin`, and there is an animation.
pub fn check_glb(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let gltf = gltf::Gltf::from_slice(bytes)
        .map_err(|e| ReportError::parse(path, format!("not a valid glTF binary: {e}")))?;
    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .ok_or_else(|| ReportError::parse(path, "the glTF has no scene"))?;
    let top: Vec<String> = scene
        .nodes()
        .filter_map(|n| n.name().map(str::to_string))
        .collect();
    let absent: Vec<&str> = REQUIRED_NODES
        .into_iter()
        .filter(|r| !top.iter().any(|t| t == r))
        .collect();
    if !absent.is_empty() {
        return Err(ReportError::parse(
            path,
            format!(
                "the scene has no top-level node {} (it has: {})",
                absent.join(", "),
                top.join(", ")
            ),
        ));
    }
    if gltf.animations().next().is_none() {
        return Err(ReportError::parse(path, "the glTF has no animation"));
    }
    Ok(())
}

/// JSON for a `<script type="application/json">` element (no `</` inside it).
fn script_json(v: &serde_json::Value) -> String {
    v.to_string().replace("</", "<\\/")
}

/// HTML-escapes text.
fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Builds the viewer for `scenes` of the pipeline output `artifacts` (`sim/<scene>/motion.glb`
/// each). A scene without motion.glb is listed without motion; one whose file cannot be
/// played is listed so too and becomes one of [`Viewer::problems`].
pub fn build(artifacts: &Path, title: &str, scenes: &[String]) -> Viewer {
    let mut listed = Vec::new();
    let mut entries = Vec::new();
    let mut files = vec![(format!("{DATA_DIR}/viewer.js"), BUNDLE.as_bytes().to_vec())];
    let mut problems = Vec::new();
    for name in scenes {
        let path = artifacts.join("sim").join(name).join("motion.glb");
        let read = match std::fs::read(&path) {
            Ok(bytes) => check_glb(&path, &bytes).map(|()| Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(ReportError::io(&path, e)),
        };
        let scene = match read {
            Ok(Some(bytes)) => {
                let encoded = base64::engine::general_purpose::STANDARD.encode(&bytes);
                let script = format!(
                    "napeViewerData({}, \"{encoded}\");\n",
                    serde_json::Value::from(name.as_str())
                );
                let file = format!("{DATA_DIR}/{}", data_file(name));
                entries.push(serde_json::json!({
                    "name": name, "data": file, "bytes": bytes.len(),
                }));
                files.push((file, script.into_bytes()));
                ViewerScene {
                    name: name.clone(),
                    glb_bytes: Some(bytes.len()),
                    missing: None,
                }
            }
            Ok(None) => ViewerScene {
                name: name.clone(),
                glb_bytes: None,
                missing: Some(format!("no {}", path.display())),
            },
            Err(e) => {
                let why = e.to_string();
                problems.push(e);
                ViewerScene {
                    name: name.clone(),
                    glb_bytes: None,
                    missing: Some(why),
                }
            }
        };
        if let Some(why) = &scene.missing {
            entries.push(serde_json::json!({ "name": name, "data": null, "missing": why }));
        }
        listed.push(scene);
    }
    let html = TEMPLATE.replace("{{title}}", &esc(title)).replace(
        "{{scenes}}",
        &script_json(&serde_json::Value::from(entries)),
    );
    files.push(("viewer.html".into(), html.into_bytes()));
    Viewer {
        scenes: listed,
        files,
        problems,
    }
}

/// Removes scene scripts in `report_dir/viewer-data/` that are not among `files` (the
/// viewer's files, relative to `report_dir`): scenes of an earlier run.
pub fn remove_stale(report_dir: &Path, files: &[(String, Vec<u8>)]) -> Result<(), ReportError> {
    let dir = report_dir.join(DATA_DIR);
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(ReportError::io(&dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| ReportError::io(&dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let rel = format!("{DATA_DIR}/{name}");
        if name.ends_with(".glb.js") && !files.iter().any(|(f, _)| *f == rel) {
            std::fs::remove_file(entry.path()).map_err(|e| ReportError::io(&entry.path(), e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A glTF binary with a JSON chunk and a 16-byte BIN chunk of zeros.
    fn glb(json: &str) -> Vec<u8> {
        let mut j = json.as_bytes().to_vec();
        while !j.len().is_multiple_of(4) {
            j.push(b' ');
        }
        let bin = [0u8; 16];
        let total = 12 + 8 + j.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(j.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&j);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        out
    }

    /// glTF JSON whose scene has the top-level `nodes`; with `animated`, one animation
    /// (named `flexion`) moves the first node, keyed once.
    fn layout(nodes: &[&str], animated: bool) -> String {
        let list: Vec<String> = nodes
            .iter()
            .map(|n| format!("{{\"name\":\"{n}\"}}"))
            .collect();
        let idx: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
        let animation = if animated {
            ",\"animations\":[{\"name\":\"flexion\",\"channels\":[{\"sampler\":0,\
             \"target\":{\"node\":0,\"path\":\"translation\"}}],\
             \"samplers\":[{\"input\":0,\"output\":1}]}],\
             \"buffers\":[{\"byteLength\":16}],\
             \"bufferViews\":[{\"buffer\":0,\"byteLength\":4},\
             {\"buffer\":0,\"byteOffset\":4,\"byteLength\":12}],\
             \"accessors\":[{\"bufferView\":0,\"count\":1,\"componentType\":5126,\
             \"type\":\"SCALAR\",\"max\":[0],\"min\":[0]},\
             {\"bufferView\":1,\"count\":1,\"componentType\":5126,\"type\":\"VEC3\"}]"
        } else {
            ",\"buffers\":[{\"byteLength\":16}]"
        };
        format!(
            "{{\"asset\":{{\"version\":\"2.0\"}},\"scene\":0,\"scenes\":[{{\"nodes\":[{}]}}],\
             \"nodes\":[{}]{animation}}}",
            idx.join(","),
            list.join(",")
        )
    }

    #[test]
    fn builds_the_page_with_embedded_scenes_and_lists_missing_ones() {
        let dir = tempfile::tempdir().unwrap();
        let sim = dir.path().join("sim/flexion");
        std::fs::create_dir_all(&sim).unwrap();
        let json = layout(&["bones", "muscles", "skin", "skin_lbs"], true);
        let bytes = glb(&json);
        std::fs::write(sim.join("motion.glb"), &bytes).unwrap();
        let v = build(
            dir.path(),
            "t <1>",
            &["flexion".to_string(), "jaw-open".to_string()],
        );
        assert!(v.problems.is_empty(), "{:?}", v.problems);
        assert_eq!(v.scenes[0].glb_bytes, Some(bytes.len()));
        assert!(
            v.scenes[1]
                .missing
                .as_deref()
                .unwrap()
                .contains("motion.glb")
        );
        let file = |n: &str| {
            let (_, b) = v.files.iter().find(|(f, _)| f == n).unwrap();
            String::from_utf8(b.clone()).unwrap()
        };
        let html = file("viewer.html");
        assert!(html.contains("<title>t &lt;1&gt;</title>"));
        assert!(html.contains("\"data\":\"viewer-data/flexion.glb.js\""));
        assert!(html.contains("\"name\":\"jaw-open\"") && html.contains("\"data\":null"));
        assert!(!html.contains("{{"), "every placeholder is filled");
        let data = file("viewer-data/flexion.glb.js");
        let b64 = data
            .strip_prefix("napeViewerData(\"flexion\", \"")
            .and_then(|s| s.strip_suffix("\");\n"))
            .unwrap();
        let decoded = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        assert_eq!(
            decoded, bytes,
            "the embedded glb is the file, byte for byte"
        );
        assert!(file("viewer-data/viewer.js").starts_with("/* nape viewer bundle: three "));
        assert!(!v.files.iter().any(|(f, _)| f.contains("jaw-open")));
    }

    #[test]
    fn a_glb_without_the_layout_is_a_problem_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let sim = dir.path().join("sim/rot");
        std::fs::create_dir_all(&sim).unwrap();
        std::fs::write(sim.join("motion.glb"), glb(&layout(&["skin"], true))).unwrap();
        let v = build(dir.path(), "t", &["rot".to_string()]);
        assert_eq!(v.problems.len(), 1);
        let msg = v.problems[0].to_string();
        assert!(
            msg.contains("sim/rot/motion.glb") && msg.contains("no top-level node bones"),
            "{msg}"
        );
        std::fs::write(sim.join("motion.glb"), b"not a glb").unwrap();
        let v = build(dir.path(), "t", &["rot".to_string()]);
        assert!(
            v.problems[0]
                .to_string()
                .contains("not a valid glTF binary")
        );
        std::fs::write(
            sim.join("motion.glb"),
            glb(&layout(&["bones", "skin"], false)),
        )
        .unwrap();
        let v = build(dir.path(), "t", &["rot".to_string()]);
        assert!(v.problems[0].to_string().contains("no animation"));
        assert!(v.scenes[0].glb_bytes.is_none());
    }

    #[test]
    fn stale_scene_scripts_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join(DATA_DIR);
        std::fs::create_dir_all(&data).unwrap();
        std::fs::write(data.join("old.glb.js"), "x").unwrap();
        std::fs::write(data.join("viewer.js"), "x").unwrap();
        let v = build(dir.path(), "t", &[]);
        remove_stale(dir.path(), &v.files).unwrap();
        assert!(!data.join("old.glb.js").exists());
        assert!(data.join("viewer.js").exists());
    }
}
