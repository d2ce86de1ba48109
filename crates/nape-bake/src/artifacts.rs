//! The artifacts of a pipeline run that a bake reads, checked against each other:
//!
//! | file (under the pipeline's output directory) | made by | gives |
//! |---|---|---|
//! | `clean/manifest.toml` + its surfaces | `nape-clean` | rigid bodies' surfaces, roles |
//! | `volume/<muscle>.vtu` | `nape-volume` | FE meshes (VTK order) |
//! | `bind/constraints.json` | `nape-bind constraints` | soft constraints |
//! | `fit/skin.obj` | `nape-bind fit` | the skin mesh |
//! | `bind/skin.json` | `nape-bind skin` | the skin binding, the neck region |
//!
//! Every file read is hashed (SHA-256 of its bytes) for the model's provenance.

use std::path::{Path, PathBuf};

use nape_bind::bodies::FrameRecord;
use nape_bind::{CleanAnatomy, Constraint, Region, VertexBinding};
use nape_manifest::RoleKind;
use nape_mesh::{LengthUnit, SurfaceMesh};
use nape_volume::VolumeMesh;
use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::error::BakeError;

/// One FE muscle's volume mesh.
#[derive(Clone, Debug)]
pub struct VolumeBody {
    /// Body name (`sternohyoid-left`).
    pub name: String,
    /// The mesh, metres, VTK node order.
    pub mesh: VolumeMesh,
    /// The file it was read from.
    pub file: PathBuf,
}

/// The soft-constraint file (`nape-bind constraints`).
#[derive(Clone, Debug, Deserialize)]
pub struct ConstraintFile {
    /// `nape-bind-constraints`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Spring stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// The rigid frames the local points are in.
    pub frames: Vec<FrameRecord>,
    /// One record per constrained node.
    pub constraints: Vec<Constraint>,
}

/// The skin-binding file (`nape-bind skin`), the parts a bake needs.
#[derive(Clone, Debug, Deserialize)]
pub struct SkinFile {
    /// `nape-bind-skin`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The binding options; the region is the neck a scene simulates by default.
    pub options: SkinOptionsRecord,
    /// The rigid frames the local points are in.
    pub frames: Vec<FrameRecord>,
    /// One record per skin vertex, in vertex order.
    pub vertices: Vec<VertexBinding>,
}

/// The options record of a skin-binding file.
#[derive(Clone, Debug, Deserialize)]
pub struct SkinOptionsRecord {
    /// The region whose vertices were bound.
    pub region: Region,
}

/// Everything a bake reads from a pipeline's output directory.
#[derive(Clone, Debug)]
pub struct Artifacts {
    /// The output directory.
    pub dir: PathBuf,
    /// The cleaned anatomy.
    pub anatomy: CleanAnatomy,
    /// The FE muscles' volume meshes, in anatomy order.
    pub volumes: Vec<VolumeBody>,
    /// The soft constraints.
    pub constraints: ConstraintFile,
    /// The fitted skin mesh, metres.
    pub skin_mesh: SurfaceMesh,
    /// The skin binding.
    pub skin: SkinFile,
    /// Every file read, relative to `dir`, with the SHA-256 of its bytes, in reading order.
    pub inputs: Vec<nape_format::InputFile>,
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Reads a file, naming it on failure.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, BakeError> {
    std::fs::read(path).map_err(|source| BakeError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl Artifacts {
    /// Reads and cross-checks the artifacts under `dir`.
    pub fn load(dir: &Path) -> Result<Artifacts, BakeError> {
        let mut inputs = Vec::new();
        let mut hash = |path: &Path, bytes: &[u8]| {
            let rel = path.strip_prefix(dir).unwrap_or(path);
            inputs.push(nape_format::InputFile {
                path: rel.to_string_lossy().replace('\\', "/"),
                sha256: sha256_hex(bytes),
            });
        };
        let manifest = dir.join("clean").join("manifest.toml");
        hash(&manifest, &read_bytes(&manifest)?);
        let anatomy = CleanAnatomy::load(&manifest)
            .map_err(|e| BakeError::input(&manifest, e.to_string()))?;
        for b in &anatomy.bodies {
            if b.role.kind() != RoleKind::Unused {
                hash(&b.file, &read_bytes(&b.file)?);
            }
        }
        let mut volumes = Vec::new();
        for b in anatomy.of_kind(RoleKind::Muscle) {
            let file = dir.join("volume").join(format!("{}.vtu", b.name));
            let bytes = read_bytes(&file)?;
            hash(&file, &bytes);
            let (mesh, _) = nape_volume::read_vtu(&bytes)
                .map_err(|e| BakeError::input(&file, e.to_string()))?;
            mesh.check()
                .map_err(|e| BakeError::input(&file, e.to_string()))?;
            volumes.push(VolumeBody {
                name: b.name.clone(),
                mesh,
                file,
            });
        }
        let constraints_path = dir.join("bind").join("constraints.json");
        let bytes = read_bytes(&constraints_path)?;
        hash(&constraints_path, &bytes);
        let constraints: ConstraintFile = json(&constraints_path, &bytes)?;
        expect_format(
            &constraints_path,
            &constraints.format,
            constraints.version,
            "nape-bind-constraints",
        )?;
        let skin_path = dir.join("fit").join("skin.obj");
        let bytes = read_bytes(&skin_path)?;
        hash(&skin_path, &bytes);
        let skin_mesh = nape_meshio::read_mesh_bytes(
            &bytes,
            nape_meshio::MeshFormat::Obj,
            &skin_path,
            &nape_meshio::ReadOptions::new(LengthUnit::Metre),
        )
        .map_err(|e| BakeError::input(&skin_path, e.to_string()))?;
        let binding_path = dir.join("bind").join("skin.json");
        let bytes = read_bytes(&binding_path)?;
        hash(&binding_path, &bytes);
        let skin: SkinFile = json(&binding_path, &bytes)?;
        expect_format(&binding_path, &skin.format, skin.version, "nape-bind-skin")?;
        let artifacts = Artifacts {
            dir: dir.to_path_buf(),
            anatomy,
            volumes,
            constraints,
            skin_mesh,
            skin,
            inputs,
        };
        artifacts.cross_check(&constraints_path, &binding_path)?;
        Ok(artifacts)
    }

    /// The FE body index of muscle `name`.
    pub fn volume_index(&self, name: &str) -> Option<usize> {
        self.volumes.iter().position(|v| v.name == name)
    }

    /// Checks that the bindings were made from these meshes: the same rigid frames, the
    /// same skin vertex count, indices in range.
    fn cross_check(&self, constraints_path: &Path, binding_path: &Path) -> Result<(), BakeError> {
        let frames: Vec<FrameRecord> = self
            .anatomy
            .bodies
            .iter()
            .filter(|b| b.role.kind() == RoleKind::Rigid)
            .map(|b| {
                let c = b.surface.volume_centroid().unwrap_or_default();
                FrameRecord {
                    body: b.name.clone(),
                    origin: [c.x, c.y, c.z],
                }
            })
            .collect();
        for (path, theirs) in [
            (constraints_path, &self.constraints.frames),
            (binding_path, &self.skin.frames),
        ] {
            let same = theirs.len() == frames.len()
                && theirs.iter().zip(&frames).all(|(a, b)| {
                    a.body == b.body
                        && a.origin
                            .iter()
                            .zip(&b.origin)
                            .all(|(x, y)| (x - y).abs() <= 1e-9)
                });
            if !same {
                return Err(BakeError::Stale {
                    path: path.to_path_buf(),
                    message: "its body frames differ from the cleaned anatomy's".into(),
                });
            }
        }
        for c in &self.constraints.constraints {
            let fe = self.volume_index(&c.muscle).map(|i| &self.volumes[i].mesh);
            let ok = fe.is_some_and(|m| (c.node as usize) < m.nodes.len())
                && self.anatomy.body(&c.bone).is_some();
            if !ok {
                return Err(BakeError::Stale {
                    path: constraints_path.to_path_buf(),
                    message: format!(
                        "constraint of {} node {} on {}: no such muscle node or bone",
                        c.muscle, c.node, c.bone
                    ),
                });
            }
        }
        let n = self.skin_mesh.positions.len();
        let stale = |message: String| BakeError::Stale {
            path: binding_path.to_path_buf(),
            message,
        };
        if self.skin.vertices.len() != n {
            return Err(stale(format!(
                "{} vertex bindings for a skin of {n} vertices",
                self.skin.vertices.len()
            )));
        }
        for (i, v) in self.skin.vertices.iter().enumerate() {
            if v.vertex as usize != i {
                return Err(stale(format!("record {i} is for vertex {}", v.vertex)));
            }
            if let Some(e) = v.element {
                let cells = self
                    .volume_index(&v.body)
                    .map_or(0, |f| self.volumes[f].mesh.cells.len());
                if e as usize >= cells {
                    return Err(stale(format!(
                        "vertex {i}: element {e} of {} does not exist",
                        v.body
                    )));
                }
            } else if self.anatomy.body(&v.body).is_none() {
                return Err(stale(format!("vertex {i}: no body {}", v.body)));
            }
        }
        Ok(())
    }
}

fn json<T: serde::de::DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T, BakeError> {
    serde_json::from_slice(bytes).map_err(|e| BakeError::input(path, e.to_string()))
}

fn expect_format(path: &Path, format: &str, version: u32, want: &str) -> Result<(), BakeError> {
    if format != want || version != 1 {
        return Err(BakeError::input(
            path,
            format!("is {format} version {version}, expected {want} version 1"),
        ));
    }
    Ok(())
}
