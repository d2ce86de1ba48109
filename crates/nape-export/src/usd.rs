//! USD through Pixar's `usd-core`: the export document goes to Python as a safetensors file
//! (the exchange below), and `python -m nape.usd <EXCHANGE> --out <FILE>` (the nape Python
//! package, `crates/nape-py/python/nape/usd.py`) writes the `.usda`/`.usdc` stage.
//!
//! The exchange (docs/export.md): tensors `times` `F64[N]` (s), `bones.translation`
//! `F64[N, B, 3]` and `bones.rotation` `F64[N, B, 4]` (`wxyz`), `bones.vertex_offsets` /
//! `bones.triangle_offsets` `U32[B + 1]`, `bones.vertices` `F64[SV, 3]` (body frames),
//! `bones.triangles` `U32[ST, 3]`, and per deforming surface `i` `surface.<i>.points`
//! `F64[N, V, 3]` and `surface.<i>.indices` `U32[T, 3]` (triangles) or `U32[L, 2]` (lines);
//! the metadata key `nape-export` holds a JSON document with the scene, fps, body names and
//! the surfaces' groups and names. Everything in nape's world frame, metres.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use safetensors::tensor::{Dtype, TensorView};

use crate::ExportError;
use crate::motion::{Motion, Primitive};

/// The environment variable naming the Python interpreter (default `python3`).
pub const PYTHON_ENV: &str = "NAPE_PYTHON";

/// The document under the exchange's `nape-export` metadata key.
#[derive(serde::Serialize)]
struct Document<'a> {
    scene: &'a str,
    fps: f64,
    attribution: &'a str,
    bodies: Vec<&'a str>,
    surfaces: Vec<SurfaceEntry<'a>>,
}

#[derive(serde::Serialize)]
struct SurfaceEntry<'a> {
    group: &'static str,
    name: &'a str,
    primitive: &'static str,
}

fn f64_bytes(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(|x| x.to_le_bytes()).collect()
}

fn u32_bytes(values: impl Iterator<Item = u32>) -> Vec<u8> {
    values.flat_map(|x| x.to_le_bytes()).collect()
}

/// The exchange file's bytes for `motion` (see the module documentation).
pub fn exchange(motion: &Motion) -> Result<Vec<u8>, ExportError> {
    let n = motion.times.len();
    let nb = motion.bones.len();
    let mut tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
    tensors.push((
        "times".into(),
        Dtype::F64,
        vec![n],
        f64_bytes(motion.times.iter().copied()),
    ));
    let frame_major = |f: &dyn Fn(usize, usize) -> Vec<f64>| {
        f64_bytes((0..n).flat_map(|k| (0..nb).flat_map(move |b| f(k, b))))
    };
    tensors.push((
        "bones.translation".into(),
        Dtype::F64,
        vec![n, nb, 3],
        frame_major(&|k, b| motion.bones[b].poses[k].translation.to_vec()),
    ));
    tensors.push((
        "bones.rotation".into(),
        Dtype::F64,
        vec![n, nb, 4],
        frame_major(&|k, b| motion.bones[b].poses[k].rotation.to_vec()),
    ));
    let mut vo = vec![0u32];
    let mut to = vec![0u32];
    for b in &motion.bones {
        vo.push(vo[vo.len() - 1] + b.vertices.len() as u32);
        to.push(to[to.len() - 1] + b.triangles.len() as u32);
    }
    let sv = vo[nb] as usize;
    let st = to[nb] as usize;
    tensors.push((
        "bones.vertex_offsets".into(),
        Dtype::U32,
        vec![nb + 1],
        u32_bytes(vo.into_iter()),
    ));
    tensors.push((
        "bones.triangle_offsets".into(),
        Dtype::U32,
        vec![nb + 1],
        u32_bytes(to.into_iter()),
    ));
    tensors.push((
        "bones.vertices".into(),
        Dtype::F64,
        vec![sv, 3],
        f64_bytes(
            motion
                .bones
                .iter()
                .flat_map(|b| b.vertices.iter().flatten().copied()),
        ),
    ));
    tensors.push((
        "bones.triangles".into(),
        Dtype::U32,
        vec![st, 3],
        u32_bytes(
            motion
                .bones
                .iter()
                .flat_map(|b| b.triangles.iter().flatten().copied()),
        ),
    ));
    let mut surfaces = Vec::new();
    for (i, s) in motion.surfaces.iter().enumerate() {
        let v = s.frames.first().map_or(0, Vec::len);
        tensors.push((
            format!("surface.{i}.points"),
            Dtype::F64,
            vec![n, v, 3],
            f64_bytes(s.frames.iter().flat_map(|f| f.iter().flatten().copied())),
        ));
        let (shape, primitive) = match &s.primitive {
            Primitive::Triangles(t) => (vec![t.len(), 3], "triangles"),
            Primitive::Lines(l) => (vec![l.len(), 2], "lines"),
        };
        tensors.push((
            format!("surface.{i}.indices"),
            Dtype::U32,
            shape,
            u32_bytes(s.primitive.indices().into_iter()),
        ));
        surfaces.push(SurfaceEntry {
            group: s.group.name(),
            name: &s.name,
            primitive,
        });
    }
    let doc = Document {
        scene: &motion.scene,
        fps: motion.fps,
        attribution: &motion.attribution,
        bodies: motion.bones.iter().map(|b| b.name.as_str()).collect(),
        surfaces,
    };
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, data)| {
            TensorView::new(*dtype, shape.clone(), data)
                .map(|v| (name.clone(), v))
                .map_err(|e| ExportError::Input(format!("exchange tensor {name}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let metadata = HashMap::from([(
        "nape-export".to_string(),
        serde_json::to_string(&doc).map_err(|e| ExportError::Input(e.to_string()))?,
    )]);
    safetensors::tensor::serialize(views, Some(metadata))
        .map_err(|e| ExportError::Input(format!("encoding the USD exchange: {e}")))
}

/// The Python interpreter: `$NAPE_PYTHON`, else `python3`.
pub fn python() -> PathBuf {
    std::env::var_os(PYTHON_ENV).map_or_else(|| PathBuf::from("python3"), PathBuf::from)
}

/// Writes `motion` to the USD file `out` (its extension chooses `.usda` text or `.usdc`
/// binary) through `python -m nape.usd`; the stage is written under a temporary name beside
/// `out` and renamed into place, the exchange lives in a temporary directory.
pub fn write_usd(motion: &Motion, out: &Path, python: &Path) -> Result<(), ExportError> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let work = tempfile::Builder::new()
        .prefix(".nape-export-")
        .tempdir_in(dir)
        .map_err(|e| {
            ExportError::Io(format!(
                "{}: cannot create a temporary directory: {e}",
                dir.display()
            ))
        })?;
    let exchange_path = work.path().join("motion.safetensors");
    std::fs::write(&exchange_path, exchange(motion)?)
        .map_err(|e| ExportError::Io(format!("{}: {e}", exchange_path.display())))?;
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    let staged = work.path().join(format!("motion.{ext}"));
    let output = Command::new(python)
        .args(["-m", "nape.usd"])
        .arg(&exchange_path)
        .arg("--out")
        .arg(&staged)
        .output()
        .map_err(|e| {
            ExportError::Python(format!(
                "cannot run {} ({e}): USD export needs a Python with the nape package and \
                 usd-core (pip install usd-core); name it with {PYTHON_ENV}",
                python.display()
            ))
        })?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let detail = stderr.trim();
        let hint = if detail.contains("No module named 'nape'") {
            format!(
                "\n{} cannot import the nape package: install it (maturin build -m \
                 crates/nape-py/Cargo.toml, then pip install the wheel) or name another Python \
                 with {PYTHON_ENV}",
                python.display()
            )
        } else {
            String::new()
        };
        return Err(ExportError::Python(format!(
            "{} -m nape.usd failed ({}):\n{detail}{hint}",
            python.display(),
            output.status
        )));
    }
    std::fs::rename(&staged, out)
        .map_err(|e| ExportError::Io(format!("{}: {e}", out.display())))?;
    Ok(())
}
